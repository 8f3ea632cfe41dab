"""What a run reports: one record per generation, kept in ``history.jsonl`` and TensorBoard.

The trainer builds the records; ``MetricsWriter`` writes them. After a resume the log holds each
generation once: ``history.jsonl`` is rewritten from the trainer's history (the checkpoint's) and
TensorBoard purges the events of generations the resumed run will redo, so its steps never go back.
"""

import json
import os

import numpy as np

#: Scalars TensorBoard shows for each generation, besides the per-dimension BC mean and std.
SCALARS = ("objective", "fitness_max", "fitness_mean", "loss", "env_steps", "seconds")
HISTORY = "history.jsonl"


def generation_record(generation: int, result, samples, components: int, loss: float, objective: float, seconds: float) -> dict:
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


def read_history(log_dir) -> list[dict]:
    """The records of ``log_dir/history.jsonl`` (an empty list if there is none)."""
    path = os.path.join(log_dir, HISTORY)
    if not os.path.exists(path):
        return []
    with open(path) as handle:
        return [json.loads(line) for line in handle if line.strip()]


class MetricsWriter:
    """Appends records to ``log_dir/history.jsonl`` and TensorBoard events, starting from ``history``
    (the generations already run): the file is rewritten to hold exactly those first."""

    def __init__(self, log_dir, history: list[dict]):
        if not isinstance(log_dir, (str, os.PathLike)):
            raise TypeError(f"log_dir must be a path, got {log_dir!r}")
        if os.path.exists(log_dir) and not os.path.isdir(log_dir):
            raise ValueError(f"log_dir {os.fspath(log_dir)} is a file, not a directory")
        os.makedirs(log_dir, exist_ok=True)
        path = os.path.join(log_dir, HISTORY)
        tmp = f"{path}.tmp"
        with open(tmp, "w") as handle:
            handle.writelines(json.dumps(record) + "\n" for record in history)
        os.replace(tmp, path)
        self.file = open(path, "a", buffering=1)
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            self.writer = None
        else:
            self.writer = SummaryWriter(os.fspath(log_dir), purge_step=history[-1]["generation"] + 1 if history else 0)

    def write(self, record: dict) -> None:
        self.file.write(json.dumps(record) + "\n")
        if self.writer is not None:
            g = record["generation"]
            for key in SCALARS:
                if key in record:
                    self.writer.add_scalar(key, record[key], g)
            for j, (m, s) in enumerate(zip(record["bc_mean"], record["bc_std"])):
                self.writer.add_scalar(f"bc_mean/{j}", m, g)
                self.writer.add_scalar(f"bc_std/{j}", s, g)

    def close(self) -> None:
        self.file.close()
        if self.writer is not None:
            self.writer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
