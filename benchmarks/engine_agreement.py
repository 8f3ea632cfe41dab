"""The gymnasium and mujoco engines on a committed population, sample by sample: a bug check for
figure 1. ``python -m benchmarks run engine-agreement [--run DIR] [--samples N]``.

Both engines roll out the same ``N`` samples of the run's final population, with the same resets
(``Trainer.sample_behaviors`` with the run's default seed); the summary gives the largest
difference of their BCs and each engine's shares beyond ±d and reach.
"""

import argparse
import os

import numpy as np

from benchmarks import suite
from evoes import Trainer
from evoes.run import run_folder


def evaluate(run: str, engine: str, n: int, workers: int | None) -> np.ndarray:
    trainer = Trainer.load(
        run_folder.checkpoint_path(run), engine=engine, **({} if workers is None else {"workers": workers})
    )
    try:
        return trainer.sample_behaviors(n)
    finally:
        trainer.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks run engine-agreement",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--run", default="results/cheetah/maxent/seed0", help="a run folder with a checkpoint")
    parser.add_argument("--samples", type=int, default=300)
    parser.add_argument("--distance", type=float, default=20.0, help="d of the shares beyond ±d")
    parser.add_argument("--workers", type=int)
    parser.add_argument("--out", default="results/why-forward/engine-agreement")
    args = parser.parse_args(argv)
    bcs = {engine: evaluate(args.run, engine, args.samples, args.workers) for engine in ("mujoco", "gymnasium")}
    difference = np.abs(bcs["mujoco"] - bcs["gymnasium"])
    summary = {
        "experiment": "engine-agreement",
        "run": suite.repository_path(args.run),
        "samples": args.samples,
        "max_abs_difference": float(difference.max()),
        "median_abs_difference": float(np.median(difference)),
        "samples_differing_by_more_than_1": int((difference.max(axis=1) > 1.0).sum()),
    }
    for engine, bc in bcs.items():
        summary[engine] = {
            **suite.one_d_shares(bc, args.distance),
            "max_x": float(bc[:, 0].max()),
            "min_x": float(bc[:, 0].min()),
        }
    os.makedirs(args.out, exist_ok=True)
    summary.update(out=os.path.abspath(args.out), command=suite.command_line(), machine=suite.machine())
    return suite.finish(summary)


if __name__ == "__main__":
    raise SystemExit(main())
