"""What a run reports: one record per generation, kept in ``history.jsonl``, ``progress.csv``
and TensorBoard, each a ``Logger``.

The trainer builds the records; ``MetricsWriter`` writes them into a log folder, and any other
``Logger`` passed to ``fit(logger=)`` gets them too (``evoes.outputs.loggers``: the console table of
``fit(verbose=1)``, Weights & Biases, MLflow). After a resume the log holds each
generation once: ``history.jsonl`` and ``progress.csv`` are rewritten from the trainer's history
(the checkpoint's) and TensorBoard purges the events of generations the resumed run will redo, so
its steps never go back. TensorBoard's main run is stepped by generation; its ``by_env_steps`` run
holds the same scalars stepped by the cumulative env steps, stable-baselines3's axis.
"""

import csv
import io
import json
import os
import time

import numpy as np

from evoes.run.run_folder import BY_ENV_STEPS, HISTORY, PROGRESS, check_layout, save_bcs

#: Scalars TensorBoard shows for each generation, besides the per-dimension BC mean and std and
#: the namespaced keys callbacks add (``eval/...``).
SCALARS = ("objective", "fitness_max", "fitness_mean", "loss", "env_steps", "total_env_steps", "seconds")

#: The keys of every generation's record of a ``Trainer`` (a mixture's also has ``components``;
#: the last record of a ``fit``, ``stopped_by``); callbacks add namespaced keys (``eval/...``).
RECORD_KEYS = (
    "generation",
    "bc_mean",
    "bc_std",
    "bc_min",
    "bc_max",
    "fitness_max",
    "fitness_mean",
    "objective",
    "loss",
    "episode_length_mean",
    "env_steps",
    "seconds",
    "total_env_steps",
    "workers_lost",
)
#: The record's keys that hold one value per BC dimension.
BC_KEYS = ("bc_mean", "bc_std", "bc_min", "bc_max")
#: The scalars TensorBoard's HParams tab compares runs by.
HPARAM_METRICS = ("objective", "fitness_max", "fitness_mean")

EVENTS_PREFIX = "events.out.tfevents."


def replace_with(path: str, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file beside it, removed if the rename fails."""
    tmp = f"{path}.tmp"
    try:
        with open(tmp, "w", newline="") as handle:
            handle.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.isfile(tmp):
            os.unlink(tmp)
        raise


def wait_for_a_later_event_file_name(directory) -> None:
    """Wait, if needed, until a new TensorBoard event file in ``directory`` will sort after those
    already there. TensorBoard reads a run's files in name order and applies a resumed writer's
    purge only to the events it read before that writer's file. Names are
    ``events.out.tfevents.{seconds}.{host}.{pid}.{counter}``; within one second pid and counter
    compare as text (``.10`` sorts before ``.9``), so a writer opened in the second of the newest
    file waits for the next one. A file stamped more than two seconds ahead (another machine's
    clock) is not waited for."""
    if not os.path.isdir(directory):
        return
    stamps = [
        name[len(EVENTS_PREFIX) :].split(".", 1)[0] for name in os.listdir(directory) if name.startswith(EVENTS_PREFIX)
    ]
    newest = max((int(stamp) for stamp in stamps if stamp.isdigit()), default=None)
    gap = 0 if newest is None else newest + 1 - time.time()
    if 0 < gap <= 2:
        time.sleep(gap)


def generation_record(
    generation: int, result, samples, components: int, loss: float, objective: float, seconds: float
) -> dict:
    """The history record of one generation: BC spread, fitness, the strategy's objective, cost."""
    record = {
        "generation": generation,
        "bc_mean": result.bc.mean(axis=0).tolist(),
        "bc_std": result.bc.std(axis=0).tolist(),
        "bc_min": result.bc.min(axis=0).tolist(),
        "bc_max": result.bc.max(axis=0).tolist(),
        "fitness_max": float(result.fitness.max()),
        "fitness_mean": float(result.fitness.mean()),
        "objective": float(objective),
        "loss": float(loss),
        "episode_length_mean": float(result.length.mean()),
        "env_steps": int(result.length.sum()),
        "seconds": seconds,
    }
    if components > 1:
        record["components"] = [
            {
                "component": k,
                "count": int(mask.sum()),
                "bc_mean": result.bc[mask].mean(axis=0).tolist() if mask.any() else None,
                "bc_std": result.bc[mask].std(axis=0).tolist() if mask.any() else None,
                "fitness_max": float(result.fitness[mask].max()) if mask.any() else None,
            }
            for k in range(components)
            for mask in [np.asarray(samples.component) == k]
        ]
    return record


def total_env_steps(history: list[dict]) -> int:
    """The env steps of all the generations in ``history`` (records of older runs may lack the total)."""
    if not history:
        return 0
    last = history[-1]
    return last["total_env_steps"] if "total_env_steps" in last else sum(r["env_steps"] for r in history)


def with_totals(history: list[dict]) -> list[dict]:
    """``history`` with ``total_env_steps`` in every record: records of checkpoints written before
    evoes kept the total get the running sum, so a resumed run's records are a fresh run's."""
    total, out = 0, []
    for record in history:
        total = record.get("total_env_steps", total + record["env_steps"])
        out.append(record if "total_env_steps" in record else {**record, "total_env_steps": total})
    return out


def scalars(record: dict) -> dict:
    """The record's TensorBoard scalars: ``SCALARS``, the BC mean and std per dimension, the
    cumulative seconds and the numbers (or lists of them) under namespaced keys such as ``eval/``."""
    values = {key: record[key] for key in SCALARS if key in record}
    for key in ("bc_mean", "bc_std"):
        values.update({f"{key}/{j}": v for j, v in enumerate(record[key])})
    if "total_seconds" in record:
        values["time/total_seconds"] = record["total_seconds"]
    for key, value in record.items():
        if "/" in key and isinstance(value, (int, float)) and not isinstance(value, bool):
            values[key] = value
        elif "/" in key and isinstance(value, list):
            values.update({f"{key}/{j}": v for j, v in enumerate(value) if isinstance(v, (int, float))})
    return values


def flat(record: dict, prefix: str = "") -> dict:
    """The record as one row: lists and nested records spread over ``key/j`` columns."""
    row = {}
    for key, value in record.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            row.update(flat(value, f"{name}/"))
        elif isinstance(value, list):
            row.update(flat({str(j): v for j, v in enumerate(value)}, f"{name}/"))
        else:
            row[name] = "" if value is None else value
    return row


class Logger:
    """Where a run's records go. ``fit`` calls ``start(run, history)`` before its first
    generation (``run``: the run as its config, what ``config.yaml`` holds; ``history``: the
    generations already run, for a resumed run), ``write(record)`` after each generation, once
    the callbacks have added their keys, and ``close()`` when it ends, whether or not it raised."""

    def start(self, run: dict, history: list[dict]) -> None:
        """Open the destination, before the first generation; nothing by default.

        Args:
            run: the run as its config, what ``config.yaml`` holds.
            history: the records of the generations already run (a resumed run's), else empty.
        """

    def write(self, record: dict) -> None:
        """Send one generation's record (a dict: ``generation``, ``fitness_mean``, ``bc_mean``,
        ..., the callbacks' keys included)."""
        raise NotImplementedError

    def close(self) -> None:
        """Flush and close, when the run ends, whether or not it raised; nothing by default."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class HistoryJSONL(Logger):
    """``history.jsonl``: each record as one JSON line, rewritten at the start to hold exactly the
    history (a resumed run's, once each)."""

    def __init__(self, path: str):
        self.path = path
        self.file = None

    def start(self, run: dict, history: list[dict]) -> None:
        replace_with(self.path, "".join(json.dumps(record) + "\n" for record in history))
        self.file = open(self.path, "a", buffering=1)

    def write(self, record: dict) -> None:
        self.file.write(json.dumps(record) + "\n")

    def close(self) -> None:
        if self.file is not None:
            self.file.close()


class ProgressCSV(Logger):
    """``progress.csv``: one row a generation, as stable-baselines3's CSV logger writes it; the
    file is rewritten with a wider header when a record brings new columns (a first evaluation)."""

    def __init__(self, path: str):
        self.path = path
        self.rows, self.columns = [], []

    def start(self, run: dict, history: list[dict]) -> None:
        self.rows = [flat(record) for record in history]
        self.columns = list(dict.fromkeys(key for row in self.rows for key in row))
        self._rewrite()

    def _rewrite(self) -> None:
        text = io.StringIO()
        writer = csv.DictWriter(text, self.columns, restval="", lineterminator="\n")
        writer.writeheader()
        writer.writerows(self.rows)
        replace_with(self.path, text.getvalue())

    def write(self, record: dict) -> None:
        row = flat(record)
        self.rows.append(row)
        new = [key for key in row if key not in self.columns]
        if new:
            self.columns += new
            self._rewrite()
            return
        with open(self.path, "a", newline="") as handle:
            csv.DictWriter(handle, self.columns, restval="", lineterminator="\n").writerow(row)


class TensorBoardLog(Logger):
    """TensorBoard events in ``log_dir``, stepped by generation, and in its ``by_env_steps`` run
    by cumulative env steps; the events of generations a resumed run redoes are purged. A fresh
    run's config goes to the HParams tab (``hparams``)."""

    def __init__(self, log_dir):
        self.log_dir = os.fspath(log_dir)
        self.writer = self.by_env_steps = None

    def start(self, run: dict, history: list[dict]) -> None:
        from torch.utils.tensorboard import SummaryWriter

        by_env_steps = os.path.join(self.log_dir, BY_ENV_STEPS)
        for directory in (self.log_dir, by_env_steps):
            wait_for_a_later_event_file_name(directory)
        self.writer = SummaryWriter(self.log_dir, purge_step=history[-1]["generation"] + 1 if history else 0)
        purge = total_env_steps(history) + 1 if history else 0
        self.by_env_steps = SummaryWriter(by_env_steps, purge_step=purge)
        if run and not history:
            self.hparams(run)

    def hparams(self, run: dict) -> None:
        """The run's config, flattened (``strategy/sigma``, ``policy/hidden/0``), as TensorBoard
        hyperparameters, against the ``HPARAM_METRICS`` scalars the generations write."""
        from torch.utils.tensorboard.summary import hparams

        values = {
            key: value if isinstance(value, (bool, int, float, str)) else str(value) for key, value in flat(run).items()
        }
        for summary in hparams(values, {key: 0.0 for key in HPARAM_METRICS}):
            self.writer.file_writer.add_summary(summary)

    def write(self, record: dict) -> None:
        steps = record.get("total_env_steps")
        for key, value in scalars(record).items():
            self.writer.add_scalar(key, value, record["generation"])
            if steps is not None:
                self.by_env_steps.add_scalar(f"{BY_ENV_STEPS}/{key}", value, steps)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.by_env_steps.close()


class MetricsWriter(Logger):
    """A run's log folder: ``log_dir/history.jsonl``, ``progress.csv`` and TensorBoard events
    (TensorBoard where installed), starting from ``history`` (the generations already run): the
    files are rewritten to hold exactly those first, and TensorBoard events past them are purged.
    ``run`` (the run as its config) becomes TensorBoard's hyperparameters."""

    def __init__(self, log_dir, history: list[dict], run: dict | None = None):
        if not isinstance(log_dir, (str, os.PathLike)):
            raise TypeError(f"log_dir must be a path, got {log_dir!r}")
        check_layout(log_dir)
        os.makedirs(log_dir, exist_ok=True)
        self.log_dir = log_dir
        self.history = HistoryJSONL(os.path.join(log_dir, HISTORY))
        self.total_seconds = 0.0
        self.csv = ProgressCSV(os.path.join(log_dir, PROGRESS))
        try:
            import torch.utils.tensorboard  # noqa: F401
        except ImportError:
            self.tensorboard = None
        else:
            self.tensorboard = TensorBoardLog(log_dir)
        self.history.start(run or {}, history)
        timed = [self._timed(record) for record in history]
        self.csv.start(run or {}, timed)
        if self.tensorboard is not None:
            self.tensorboard.start(run or {}, timed)

    def write(self, record: dict, bc: np.ndarray | None = None, component: np.ndarray | None = None) -> None:
        """Log one record, and the generation's per-sample BCs (and mixture components) in
        ``bcs/gen_NNNN.npz`` where ``evoes plot`` reads them; its cumulative ``total_seconds``
        (the generations' own seconds) goes to the CSV and TensorBoard only, so records stay
        equal between identical runs."""
        self.history.write(record)
        if bc is not None:
            save_bcs(self.log_dir, record["generation"], bc, component)
        timed = self._timed(record)
        self.csv.write(timed)
        if self.tensorboard is not None:
            self.tensorboard.write(timed)

    def _timed(self, record: dict) -> dict:
        self.total_seconds += record["seconds"]
        return {**record, "total_seconds": self.total_seconds}

    def close(self) -> None:
        self.history.close()
        if self.tensorboard is not None:
            self.tensorboard.close()
