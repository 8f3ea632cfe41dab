"""A run directory: what ``evoes train`` writes and ``resume``, ``plot``, ``render`` and ``export`` read.

    RUN_DIR/config.yaml        the resolved config (every key, defaults filled in)
    RUN_DIR/history.jsonl      one record per generation (``Trainer.fit(log_dir=)``)
    RUN_DIR/events.out.tfevents.*  TensorBoard
    RUN_DIR/checkpoint.pt      the last checkpoint
    RUN_DIR/bcs/gen_NNNN.npz   each generation's per-sample BCs and mixture components, for plots
                               (``Trainer.fit(log_dir=)`` writes them, so a Python run plots too)

The ``bcs/`` layout is the one the benchmarks write, so ``evoes plot`` reads their runs too.
"""

import json
import os
import zipfile

import numpy as np

from evoes.metrics import BCS, HISTORY  # noqa: F401  (the run directory's names)

CONFIG = "config.yaml"
CHECKPOINT = "checkpoint.pt"


def load_bcs(run_dir: str | os.PathLike) -> tuple[list[int], list[np.ndarray], list[np.ndarray]]:
    """(generations, BCs (N, D) per generation, components (N,) per generation); empty lists when
    the run kept none."""
    directory = os.path.join(run_dir, BCS)
    if not os.path.isdir(directory):
        return [], [], []
    files = sorted(f for f in os.listdir(directory) if f.startswith("gen_") and f.endswith(".npz"))
    generations, bcs, components = [], [], []
    for name in files:
        path = os.path.join(directory, name)
        try:
            with np.load(path, allow_pickle=False) as data:
                bc = data["bc"]
                component = data["component"] if "component" in data else np.zeros(len(bc), dtype=np.int8)
            generation = int(name[4:-4])
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
            raise ValueError(f"{path}: not a BC file of `evoes train` ({type(error).__name__}: {error})") from None
        generations.append(generation)
        bcs.append(bc)
        components.append(component)
    return generations, bcs, components


def load_history(run_dir: str | os.PathLike) -> list[dict]:
    """The records of ``history.jsonl``, one per generation in order (a generation logged twice,
    as after resuming from an older checkpoint, keeps its last record)."""
    path = os.path.join(run_dir, HISTORY)
    if not os.path.exists(path):
        return []
    records, number = {}, 0
    try:
        with open(path, encoding="utf-8") as handle:
            for number, line in enumerate(handle, 1):
                if line.strip():
                    record = json.loads(line)
                    records[record["generation"]] = record
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a history of `evoes train` (not UTF-8 text)") from None
    except (ValueError, KeyError, TypeError, IndexError, RecursionError) as error:
        raise ValueError(f"{path}: line {number} is not a history record of `evoes train` ({type(error).__name__}: {error})") from None
    return [records[g] for g in sorted(records)]
