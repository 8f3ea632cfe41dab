"""How much of a HalfCheetah sample's final x is its reset's: the same perturbations of a committed
population rolled out from two different start states (a test of the
deterministic-resets explanation). ``python -m benchmarks run reset-sensitivity [--run DIR] [--samples N]``.

The run is loaded twice with ``deterministic_resets=True`` and a different ``seed`` each time, so
every episode of one evaluation starts from the state of one seed's reset; ``sample_behaviors``
with the same sample seed draws the same perturbations both times. The summary gives how far apart
the two BCs of each sample end, and the shares beyond ±d and reach of each.
"""

import argparse
import os

import numpy as np

from benchmarks import suite
from evoes import Trainer
from evoes.run import run_folder


def evaluate(run: str, reset_seed: int, n: int, workers: int | None) -> np.ndarray:
    trainer = Trainer.load(
        run_folder.checkpoint_path(run),
        deterministic_resets=True,
        seed=reset_seed,
        **({} if workers is None else {"workers": workers}),
    )
    try:
        return trainer.sample_behaviors(n, seed=0)
    finally:
        trainer.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks run reset-sensitivity",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--run", default="results/cheetah/maxent/seed0", help="a run folder with a checkpoint")
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--reset-seeds", type=int, nargs=2, default=[1, 2])
    parser.add_argument("--distance", type=float, default=20.0, help="d of the shares beyond ±d")
    parser.add_argument("--workers", type=int)
    parser.add_argument("--out", default="results/why-forward/reset-sensitivity")
    args = parser.parse_args(argv)
    first, second = (evaluate(args.run, s, args.samples, args.workers) for s in args.reset_seeds)
    apart = np.abs(first - second)[:, 0]
    summary = {
        "experiment": "reset-sensitivity",
        "run": suite.repository_path(args.run),
        "samples": args.samples,
        "reset_seeds": args.reset_seeds,
        "median_abs_difference": float(np.median(apart)),
        "max_abs_difference": float(apart.max()),
        "share_apart_by_more_than_d": float(np.mean(apart > args.distance)),
        "share_changing_side": float(np.mean(np.sign(first[:, 0]) != np.sign(second[:, 0]))),
        "correlation": float(np.corrcoef(first[:, 0], second[:, 0])[0, 1]),
    }
    for seed, bc in zip(args.reset_seeds, (first, second)):
        summary[f"reset_seed_{seed}"] = {
            **suite.one_d_shares(bc, args.distance),
            "max_x": float(bc[:, 0].max()),
            "min_x": float(bc[:, 0].min()),
        }
    os.makedirs(args.out, exist_ok=True)
    summary.update(out=os.path.abspath(args.out), command=suite.command_line(), machine=suite.machine())
    return suite.finish(summary)


if __name__ == "__main__":
    raise SystemExit(main())
