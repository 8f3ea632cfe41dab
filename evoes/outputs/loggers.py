"""Loggers for ``fit(logger=...)`` besides the log folder's files: the console table that
``fit(verbose=1)`` prints, Weights & Biases and MLflow.

Each is an ``evoes.outputs.metrics.Logger`` (``start(run, history)``, ``write(record)``, ``close()``);
write your own the same way. W&B and MLflow are optional (``pip install evoes[wandb]``,
``evoes[mlflow]``): a logger whose package is missing says so when it is made, before training.
Both get the run's config once (W&B's ``config``, MLflow's params) and, each generation, the
scalars TensorBoard gets, stepped by generation.
"""

import importlib
import time
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from evoes.util import validation
from evoes.outputs.metrics import Logger, flat, scalars

__all__ = ["Logger", "ConsoleTable", "WandbLogger", "MLflowLogger", "as_loggers"]


def _require(module: str, extra: str):
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ImportError(f"{module} is not installed: pip install 'evoes[{extra}]' (or pip install {extra})") from None


def as_loggers(logger) -> list[Logger]:
    """``fit``'s ``logger`` argument as a list: ``None``, a ``Logger`` or a list of them."""
    if logger is None:
        return []
    items = list(logger) if isinstance(logger, (list, tuple)) else [logger]
    for i, item in enumerate(items):
        if not isinstance(item, Logger):
            where = "logger" if not isinstance(logger, (list, tuple)) else f"logger[{i}]"
            raise TypeError(
                f"{where} must be an evoes.outputs.metrics.Logger (such as evoes.outputs.loggers.WandbLogger), "
                f"got {item!r} ({type(item).__name__})"
            )
    return items


def table_values(record: dict) -> dict:
    """What the console table shows of a record: its numbers and strings, a list of at most 4
    numbers spread over ``key/j`` and a longer one (a BC of many dimensions) as ``key/mean``."""
    values = {}
    for key, value in record.items():
        if isinstance(value, bool) or value is None:
            continue
        if isinstance(value, (int, float, str)):
            values[key] = value
        elif (
            isinstance(value, list)
            and value
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        ):
            if len(value) <= 4:
                values.update({f"{key}/{j}": v for j, v in enumerate(value)})
            else:
                values[f"{key}/mean"] = float(np.mean(value))
    return values


def table(record: dict) -> str:
    """The record as stable-baselines3 prints its logs: a boxed key | value table, the keys of a
    namespace (``eval/...``) indented under it."""
    values = table_values(record)
    groups: dict[str, list] = {}
    for key, value in values.items():
        tag, _, name = key.partition("/") if "/" in key else ("", "", key)
        groups.setdefault(tag, []).append((name, value))
    lines = []
    for tag in sorted(groups, key=lambda t: (t != "", t)):
        if tag:
            lines.append((f"{tag}/", ""))
        lines += [(f"    {name}" if tag else name, _number(value)) for name, value in groups[tag]]
    width_key = max(len(k) for k, _ in lines)
    width_value = max(len(v) for _, v in lines)
    rule = "-" * (width_key + width_value + 7)
    return "\n".join([rule, *(f"| {k:<{width_key}} | {v:<{width_value}} |" for k, v in lines), rule])


def _number(value) -> str:
    if isinstance(value, float):
        return f"{value:<8.3g}".rstrip()
    return str(value)


class ConsoleTable(Logger):
    """``fit(verbose=1)``: each generation's record as a table (``table``), printed above the
    progress bar."""

    def __init__(self, write=tqdm.write):
        self.print = write

    def write(self, record: dict) -> None:
        self.print(table(record))


class WandbLogger(Logger):
    """Each generation's scalars to a Weights & Biases run, stepped by generation, the run's
    config as the run's ``config``. ``run``: a run already started (``wandb.init()``), left open
    at the end; otherwise one is started with ``project`` and ``init`` (``wandb.init``'s
    arguments: ``mode="offline"``, ``dir``, ``name``, ``tags``...) and finished at the end.

    Args:
        project: the W&B project of a run this logger starts.
        run: a run already started, which the logger logs to and leaves open.
        **init: further ``wandb.init`` keywords for a run this logger starts.

    Raises:
        ImportError: wandb is not installed (``pip install 'evoes[wandb]'``).
    """

    def __init__(self, project: str | None = None, *, run: Any = None, **init: Any):
        self.wandb = _require("wandb", "wandb")
        self.project, self.given, self.init = project, run, init
        self.run = None

    def start(self, run: dict, history: list[dict]) -> None:
        if self.given is not None:
            self.run = self.given
            self.run.config.update(run, allow_val_change=True)
        else:
            self.run = self.wandb.init(project=self.project, config=run, **self.init)

    def write(self, record: dict) -> None:
        self.run.log(scalars(record), step=record["generation"])

    def close(self) -> None:
        if self.run is not None and self.given is None:
            self.run.finish()
        self.run = None


class MLflowLogger(Logger):
    """Each generation's scalars as the metrics of an MLflow run in ``experiment`` (created if
    new), stepped by generation; the run's config, flattened (``strategy/sigma``), as its params.
    ``tracking_uri``: where MLflow keeps runs (``sqlite:///mlflow.db``, a server; by default
    MLflow's own), opened when the logger is made, so a store that cannot be used fails before
    training.

    Args:
        experiment: the MLflow experiment's name, a non-empty str.
        tracking_uri: where MLflow keeps runs; None for MLflow's default.
        run_name: the MLflow run's name; None for one MLflow picks.
        tags: tags set on the run, a dict.

    Raises:
        ImportError: mlflow is not installed (``pip install 'evoes[mlflow]'``).
        TypeError: ``experiment`` is not a non-empty str, or ``tags`` not a dict.
    """

    #: MLflow takes at most this many params and metrics in one call.
    BATCH = 100

    def __init__(
        self,
        experiment: str = "evoes",
        *,
        tracking_uri: str | None = None,
        run_name: str | None = None,
        tags: dict | None = None,
    ):
        self.mlflow = _require("mlflow", "mlflow")
        if not isinstance(experiment, str) or not experiment:
            raise TypeError(f"experiment must be a non-empty str, got {experiment!r}")
        self.experiment, self.tracking_uri, self.run_name = experiment, tracking_uri, run_name
        self.tags = validation.optional(validation.mapping, "tags", tags) or {}
        self.client = self.mlflow.tracking.MlflowClient(tracking_uri=tracking_uri)
        self.run_id = None

    def start(self, run: dict, history: list[dict]) -> None:
        from mlflow.entities import Param

        found = self.client.get_experiment_by_name(self.experiment)
        experiment = found.experiment_id if found is not None else self.client.create_experiment(self.experiment)
        self.run_id = self.client.create_run(experiment, run_name=self.run_name, tags=self.tags).info.run_id
        params = [Param(key, str(value)) for key, value in flat(run).items()]
        for i in range(0, len(params), self.BATCH):
            self.client.log_batch(self.run_id, params=params[i : i + self.BATCH])

    def write(self, record: dict) -> None:
        from mlflow.entities import Metric

        stamp = int(time.time() * 1000)
        metrics = [Metric(key, float(value), stamp, record["generation"]) for key, value in scalars(record).items()]
        for i in range(0, len(metrics), self.BATCH):
            self.client.log_batch(self.run_id, metrics=metrics[i : i + self.BATCH])

    def close(self) -> None:
        if self.run_id is not None:
            self.client.set_terminated(self.run_id)
        self.run_id = None
