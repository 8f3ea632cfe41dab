"""A run folder: what ``Trainer.fit(log_dir=)``, ``evoes train`` and the benchmarks write, and
what ``resume``, ``plot``, ``render``, ``export`` and the experiments' figures read.

    RUN_DIR/config.yaml          the resolved config (``evoes train``: every key, defaults filled in)
    RUN_DIR/history.jsonl        one record per generation
    RUN_DIR/progress.csv         the same, one column per value
    RUN_DIR/events.out.tfevents.*  TensorBoard (and RUN_DIR/by_env_steps/)
    RUN_DIR/checkpoint.evoes     the last checkpoint (read from ``checkpoint.pt`` where only that
                                 exists: the name earlier versions of evoes gave it, torch's pickles')
    RUN_DIR/bcs/gen_NNNN.npz     each generation's per-sample BCs and mixture components
"""

import json
import os
import zipfile

import numpy as np
import yaml

from evoes.util import bounded_reads

CONFIG = "config.yaml"
CHECKPOINT = "checkpoint.evoes"
LEGACY_CHECKPOINT = "checkpoint.pt"
HISTORY = "history.jsonl"
PROGRESS = "progress.csv"
BCS = "bcs"
#: The TensorBoard run (a subdirectory of the log) whose step axis is ``total_env_steps``.
BY_ENV_STEPS = "by_env_steps"
#: What a run folder holds, and the kind of each: what ``check_layout`` finds in its place must be that.
FILES = (CONFIG, HISTORY, PROGRESS, CHECKPOINT, f"{HISTORY}.tmp", f"{PROGRESS}.tmp")
DIRECTORIES = (BCS, BY_ENV_STEPS)
#: The most one generation's BC file may unpack to (float32 BCs: 10⁶ samples of 64 values).
BCS_BYTES = 256 * 2**20


def write_config(path, config: dict, comment: str = "") -> None:
    """A run's config as YAML (``comment`` as leading ``#`` lines), in the order given."""
    with open(path, "w") as handle:
        handle.writelines(f"# {line}\n" for line in comment.splitlines())
        yaml.safe_dump(config, handle, sort_keys=False, default_flow_style=False)


def check_layout(log_dir) -> None:
    """Refuse a run folder whose entries are not of the kind evoes writes there (``history.jsonl``
    a directory, ``bcs`` a file, the folder itself a file): checked before the first generation,
    not found after one."""
    log_dir = os.fspath(log_dir)
    if os.path.exists(log_dir) and not os.path.isdir(log_dir):
        raise ValueError(f"log_dir {log_dir} is a file, not a directory")
    for name in FILES:
        path = os.path.join(log_dir, name)
        if os.path.lexists(path) and not os.path.isfile(path):
            raise ValueError(f"{path} is not a file (a directory?), but the run writes its {name} there: move it away")
    for name in DIRECTORIES:
        path = os.path.join(log_dir, name)
        if os.path.lexists(path) and not os.path.isdir(path):
            raise ValueError(f"{path} is not a directory, but the run keeps its {name}/ there: move it away")


def checkpoint_path(run_dir: str | os.PathLike) -> str:
    """The run folder's checkpoint: ``checkpoint.evoes``, or ``checkpoint.pt`` where only that
    one exists (a run of an earlier evoes); the new name for a run that has none yet."""
    current, legacy = os.path.join(run_dir, CHECKPOINT), os.path.join(run_dir, LEGACY_CHECKPOINT)
    return legacy if os.path.exists(legacy) and not os.path.exists(current) else current


def save_bcs(log_dir, generation: int, bc: np.ndarray, component: np.ndarray | None = None) -> str:
    """Keep one generation's per-sample BCs (float32) and mixture components (int8) in
    ``log_dir/bcs/gen_NNNN.npz``; returns the path."""
    directory = os.path.join(log_dir, BCS)
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(directory, f"gen_{generation:04d}.npz")
    component = np.zeros(len(bc), dtype=np.int8) if component is None else component
    np.savez_compressed(path, bc=np.asarray(bc).astype(np.float32), component=np.asarray(component).astype(np.int8))
    return path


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
            bounded_reads.check_archive(path, BCS_BYTES)
            with np.load(path, allow_pickle=False) as data:
                bc = data["bc"]
                component = data["component"] if "component" in data else np.zeros(len(bc), dtype=np.int8)
            generation = int(name[4:-4])
        except bounded_reads.TooLarge:
            raise
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
            raise ValueError(f"{path}: not a BC file of an evoes run ({type(error).__name__}: {error})") from None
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
            for number, line in bounded_reads.lines(handle, bounded_reads.LINE_BYTES, path):
                if line.strip():
                    record = json.loads(line)
                    records[record["generation"]] = record
    except bounded_reads.TooLarge:
        raise
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a history of an evoes run (not UTF-8 text)") from None
    except (ValueError, KeyError, TypeError, IndexError, RecursionError) as error:
        raise ValueError(
            f"{path}: line {number} is not a history record of an evoes run ({type(error).__name__}: {error})"
        ) from None
    return [records[g] for g in sorted(records)]
