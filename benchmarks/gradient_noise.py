"""Is one mean's slow spread a matter of gradient noise? Independent gradients of a committed run's
loss at its final mean, and how far they agree. ``python -m benchmarks run gradient-noise [--runs DIR ...] [--draws K]``.

Each run is loaded from its checkpoint and takes ``K`` generations from the same state: the same
mean, optimizer state and observation statistics, but fresh perturbations and resets each time (the
search state is restored after every generation except its random generator). Of the ``K``
gradients of the strategy's loss (before Adam and the L2 term), the summary gives the cosine of
every pair and the share of coordinates whose signs agree (Adam's early steps follow the signs).

Two independent estimates ``g1, g2`` of a gradient ``g`` from ``n`` samples each, with noise of
total variance ``v``, have ``E[g1·g2] = |g|²`` and ``E|g1|² = |g|² + v/n``, so their cosine is
about ``1 / (1 + n½ / n)`` with ``n½ = v / |g|²``: the population at which two estimates' cosine
is one half. From it the summary predicts the cosine at the paper's population of 10,000. A
strategy whose ``n½`` is far above the run's population steps mostly on noise there.
"""

import argparse
import copy
import os

import numpy as np

from benchmarks import suite
from evoes import Trainer
from evoes.run import run_folder

RUNS = (
    "results/cheetah/standard/seed0",
    "results/cheetah/maxent/seed0",
    "results/cheetah/maxvar/seed0",
)
PAPER_POPULATION = 10_000


def gradients(run: str, draws: int, workers: int | None) -> tuple[np.ndarray, dict]:
    """``draws`` gradients of the run's loss at its final mean, one generation each from the same
    state; and what the run is (strategy, generation, population)."""
    trainer = Trainer.load(run_folder.checkpoint_path(run), **({} if workers is None else {"workers": workers}))
    try:
        start, observations = trainer.search.snapshot(), copy.deepcopy(trainer.obs_stats.state_dict())
        found = []
        for _ in range(draws):
            trainer.step()
            found.append(
                np.concatenate([p.grad.detach().double().flatten().numpy() for p in trainer.population.parameters()])
            )
            drawn = trainer.rng.bit_generator.state
            trainer.search.restore(start)
            trainer.obs_stats.load_state_dict(observations)
            trainer.rng.bit_generator.state = drawn
        about = {
            "strategy": trainer.strategy.name,
            "generation": trainer.generation,
            "population": trainer.strategy.population_size,
            "parameters": int(found[0].size),
            "mean_after": trainer.population.mean.detach().double().numpy(),
        }
        return np.stack(found), about
    finally:
        trainer.close()


def agreement(grads: np.ndarray, population: int) -> dict:
    """Pairwise agreement of independent gradient estimates from ``population`` samples each."""
    norms = np.linalg.norm(grads, axis=1)
    unit = grads / norms[:, None]
    pairs = np.triu_indices(len(grads), 1)
    cosines = (unit @ unit.T)[pairs]
    signs = np.sign(grads)
    same_sign = np.array([np.mean(signs[i] == signs[j]) for i, j in zip(*pairs)])
    cosine = float(np.mean(cosines))
    half = population * (1 / cosine - 1) if cosine > 0 else None
    return {
        "draws": len(grads),
        "cosine_mean": cosine,
        "cosine_standard_error": float(cosines.std(ddof=1) / np.sqrt(len(cosines))),
        "cosine_of_random_directions_sd": float(1 / np.sqrt(grads.shape[1])),
        "cosine_min": float(cosines.min()),
        "cosine_max": float(cosines.max()),
        "same_sign_median": float(np.median(same_sign)),
        "gradient_norm_median": float(np.median(norms)),
        "population_for_cosine_one_half": half,
        "cosine_predicted_at_paper_population": None if half is None else 1 / (1 + half / PAPER_POPULATION),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks run gradient-noise",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--runs", nargs="+", default=list(RUNS), help="run folders with a checkpoint")
    parser.add_argument("--draws", type=int, default=4, help="independent gradients per run (at least 2)")
    parser.add_argument("--workers", type=int)
    parser.add_argument("--out", default="results/why-forward/gradient-noise")
    args = parser.parse_args(argv)
    if args.draws < 2:
        parser.error(f"--draws must be at least 2 to compare gradients, got {args.draws}")
    missing = [run for run in args.runs if not os.path.exists(run_folder.checkpoint_path(run))]
    if missing:
        parser.error(f"--runs: no checkpoint in {', '.join(missing)}")
    runs = {}
    for run in args.runs:
        grads, about = gradients(run, args.draws, args.workers)
        about.pop("mean_after")
        runs[suite.repository_path(run)] = {**about, **agreement(grads, about["population"])}
    os.makedirs(args.out, exist_ok=True)
    return suite.finish(
        {
            "experiment": "gradient-noise",
            "runs": runs,
            "paper_population": PAPER_POPULATION,
            "out": os.path.abspath(args.out),
            "command": suite.command_line(),
            "machine": suite.machine(),
        }
    )


if __name__ == "__main__":
    raise SystemExit(main())
