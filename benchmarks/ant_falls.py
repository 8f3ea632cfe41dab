"""Figure 2's missing hole, looked into: the committed Ant populations'
samples re-evaluated with their episode lengths, falls told from slow walkers, and the share of
samples per ring of radius. ``python -m benchmarks run ant-falls [--runs DIR] [--samples N]``.

Ant-v5 ends an episode when the torso's height leaves [0.2, 1.0] m. Of ``N`` fresh samples of each
final population: the share that ended early, split by the torso's height at the end (below 0.2
m: fell; above 1.0 m: rose past the upper bound, which PyBullet's Ant does not have), and the
share that ran the whole horizon but ended within r/2 of the origin (slow walkers). The radial
profile is of the ``final_samples.npz`` the run kept (2,000 samples), in rings of ``--ring`` m.

``--no-upper-height-bound`` evaluates the same ``N`` samples a second time on Ant-v5 without its
upper bound (episodes end only below 0.2 m, as PyBullet's Ant's do), and gives the radial profile
of both evaluations: whether the samples cut short at 1.0 m would have left the middle.
"""

import argparse
import os

import numpy as np

from benchmarks import suite
from benchmarks.locomotion import ANT_HEALTHY_Z as HEALTHY_Z
from benchmarks.locomotion import ANT_NO_UPPER_BOUND
from evoes import Trainer, checkpoint
from evoes.run import run_folder
from evoes.rollouts.episode import Episode


def xy_length_and_height(episode: Episode) -> np.ndarray:
    """Final (x, y), episode length, 1 if it ended early, and the torso's final height (the
    observation's third value where the preset keeps the position in it)."""
    x, y, z = episode.observation[:3]
    return np.array(
        [
            episode.info.get("x_position", x),
            episode.info.get("y_position", y),
            episode.length,
            float(episode.terminated),
            z,
        ]
    )


def ending(rows: np.ndarray, horizon: int, r: float) -> dict:
    radius = np.linalg.norm(rows[:, :2], axis=1)
    early = rows[:, 3] > 0
    return {
        "samples": len(rows),
        "ended_early": float(early.mean()),
        "fell_below_0.2": float((early & (rows[:, 4] < HEALTHY_Z[0] + 1e-3)).mean()),
        "rose_above_1.0": float((early & (rows[:, 4] > HEALTHY_Z[1] - 1e-3)).mean()),
        "episode_length_median": float(np.median(rows[:, 2])),
        "episode_length_of_early_endings_median": float(np.median(rows[early, 2])) if early.any() else None,
        "slow_walkers_within_r_half": float((~early & (radius < r / 2)).mean()),
        "inside_r_half_that_ended_early": float(early[radius < r / 2].mean()) if (radius < r / 2).any() else None,
        "full_horizon": horizon,
    }


def radial_profile(bc: np.ndarray, ring: float) -> dict:
    radius = np.linalg.norm(bc[:, :2], axis=1)
    edges = np.arange(0.0, radius.max() + ring, ring)
    counts, _ = np.histogram(radius, edges)
    return {"ring_m": ring, "edges": edges.tolist(), "share": (counts / len(bc)).round(4).tolist()}


def evaluate(directory: str, samples: int, workers: int | None, env_kwargs: dict | None = None):
    """``samples`` fresh samples of a run's final population (the same ones each call: the trainer is
    loaded afresh), with their episode endings; ``env_kwargs`` update the run's."""
    overrides = {} if workers is None else {"workers": workers}
    path = run_folder.checkpoint_path(directory)
    if env_kwargs is not None:
        overrides["env_kwargs"] = {**checkpoint.load(path)["env_kwargs"], **env_kwargs}
    trainer = Trainer.load(path, behavior=xy_length_and_height, **overrides)
    try:
        return trainer.sample_behaviors(samples), trainer.generation, trainer.horizon
    finally:
        trainer.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks run ant-falls",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--runs", default="results/ant-fig2-60", help="an ant experiment's output (STRATEGY/seed0 folders)"
    )
    parser.add_argument("--strategies", nargs="+", default=["standard", "maxvar", "maxent"])
    parser.add_argument("--samples", type=int, default=400)
    parser.add_argument("--r", type=float, default=4.0, help="the experiment's r (slow walkers end within r/2)")
    parser.add_argument("--ring", type=float, default=5.0)
    parser.add_argument("--workers", type=int)
    parser.add_argument(
        "--no-upper-height-bound",
        action="store_true",
        help="also evaluate the same samples with episodes ending only below 0.2 m",
    )
    parser.add_argument("--out", default="results/why-forward/ant-falls")
    args = parser.parse_args(argv)
    summary = {"experiment": "ant-falls", "runs": suite.repository_path(args.runs), "strategies": {}}
    for name in args.strategies:
        directory = os.path.join(args.runs, name, "seed0")
        rows, generation, horizon = evaluate(directory, args.samples, args.workers)
        kept, _ = suite.load_final_samples(directory)
        entry = {
            "generation": generation,
            **ending(rows, horizon, args.r),
            "radial_profile": radial_profile(kept, args.ring),
        }
        if args.no_upper_height_bound:
            unbounded, _, _ = evaluate(directory, args.samples, args.workers, {"healthy_z_range": ANT_NO_UPPER_BOUND})
            entry["radial_profile_of_these_samples"] = radial_profile(rows, args.ring)
            entry["without_upper_bound"] = {
                **ending(unbounded, horizon, args.r),
                "radial_profile": radial_profile(unbounded, args.ring),
                "moved_m_median": float(np.median(np.linalg.norm(unbounded[:, :2] - rows[:, :2], axis=1))),
            }
        summary["strategies"][name] = entry
    os.makedirs(args.out, exist_ok=True)
    summary.update(out=os.path.abspath(args.out), command=suite.command_line(), machine=suite.machine())
    return suite.finish(summary)


if __name__ == "__main__":
    raise SystemExit(main())
