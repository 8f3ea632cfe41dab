"""Evolvability Search (Mengistu, Lehman & Clune, 2016) against Evolvability ES on the interference
pattern: env evaluations until within 0.25 of x = 5π/2, from the same start, median over seeds.

    python -m benchmarks run evolvability-search [--seeds 5] [--out results/evolvability-search]

Evolvability Search measures each candidate's evolvability directly: it samples ``offspring``
perturbations x + σε of the candidate (σ = 0.5, the ES populations' σ), evaluates every one in the
env and takes the variance (``maxvar``) or the kernel-density entropy (``maxent``, MaxEnt's kernel
on the raw BCs) of their BCs. A simple genetic algorithm (elitism, tournament selection, Gaussian
mutation) searches over candidates; the search has reached the target when the candidate it
rates most evolvable is within the tolerance. MaxVar and MaxEnt run with the paper's Tables S1
and S2; they have reached it when the population mean is. Every method's count is of episodes.
"""

import argparse
import functools
import os
import time
from dataclasses import asdict, dataclass

import numpy as np
import torch

from benchmarks import suite
from benchmarks.common import command_line, emit, machine
from benchmarks.interference import ENV, TOLERANCE, variants
from evoes import MaxEnt, NoiseTable, Samples, Trainer, get_behavior
from evoes.backends.rollout_worker import RolloutWorker
from evoes.envs import MOST_SENSITIVE_X, make_env
from evoes.rollouts.messages import EvaluationRequest, ObservationNormalization, WorkerSpec
from evoes.policies import make_policy

START = 1.0


@dataclass(frozen=True)
class Search:
    """The genetic algorithm's settings; ``sigma`` is the offspring's perturbation, as the ES's σ."""

    candidates: int = 20
    offspring: int = 100
    sigma: float = 0.5
    mutation: float = 0.5
    elite: int = 2
    tournament: int = 3
    max_evaluations: int = 2_000_000

    def __post_init__(self):
        for name in ("candidates", "offspring", "tournament", "max_evaluations"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if not 0 <= self.elite < self.candidates:
            raise ValueError(f"elite must be in [0, candidates), got {self.elite} with {self.candidates} candidates")
        if self.offspring < 2:
            raise ValueError(f"offspring must be at least 2 to measure a spread, got {self.offspring}")
        if not (self.sigma > 0 and self.mutation > 0):
            raise ValueError(f"sigma and mutation must be positive, got {self.sigma} and {self.mutation}")


class OffspringEvaluator:
    """Evaluates the offspring of many candidates in one request, through evoes' own rollouts."""

    def __init__(self, env: str = ENV, noise_size: int = 2**20, noise_seed: int = 0):
        probe = make_env(env)
        self.policy = make_policy("constant", probe.observation_space, probe.action_space)
        probe.close()
        self.noise = NoiseTable(noise_size, noise_seed)
        spec = WorkerSpec(
            env_factory=functools.partial(make_env, env),
            env_name=env,
            policy=self.policy,
            behavior=get_behavior("final_obs"),
            behavior_name="final_obs",
            fitness=get_behavior("episode_return"),
            fitness_name="episode_return",
            noise_size=noise_size,
            noise_seed=noise_seed,
            horizon=1,
            block_size=256,
        )
        self.worker = RolloutWorker(spec)
        self.evaluations = 0

    def offspring_bcs(
        self, candidates: np.ndarray, count: int, sigma: float, rng: np.random.Generator, generation: int
    ) -> np.ndarray:
        """BCs of ``count`` offspring of each candidate: shape (candidates, count, BC dim)."""
        k, n = len(candidates), len(candidates) * count
        samples = Samples(
            rng.integers(0, self.noise.max_index(candidates.shape[1]), n).astype(np.int64),
            np.ones(n, dtype=np.float32),
            np.repeat(np.arange(k), count),
        )
        request = EvaluationRequest(
            generation,
            candidates.astype(np.float32),
            sigma,
            samples,
            rng.integers(0, 2**31 - 1, n),
            np.zeros(n, dtype=bool),
            ObservationNormalization(
                np.zeros(self.policy.obs_dim, np.float32), np.ones(self.policy.obs_dim, np.float32), 5.0
            ),
        )
        rows = [np.arange(start, min(start + 256, n)) for start in range(0, n, 256)]
        result = self.worker.evaluate(request, rows)
        self.evaluations += n
        return result.bc.reshape(k, count, -1)

    def close(self) -> None:
        self.worker.close()


def evolvability(bcs: np.ndarray, measure: str) -> np.ndarray:
    """Per candidate: the summed variance of its offspring's BCs, or their kernel-density entropy
    -E_i[log E_j[φ(B_j - B_i)]] with MaxEnt's Gaussian kernel (std 1.0) on the raw BCs."""
    if measure == "maxvar":
        return bcs.var(axis=1).sum(axis=1)
    kernel = MaxEnt(kernel_std=1.0)
    return np.array(
        [-float(torch.log(kernel.kernel_matrix(torch.from_numpy(b.astype(np.float64))).mean(1)).mean()) for b in bcs]
    )


def evolvability_search(measure: str, seed: int, settings: Search = Search(), target: float = MOST_SENSITIVE_X) -> dict:
    """Run the GA from x = START until its most evolvable candidate is within TOLERANCE of ``target``."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(11,)))
    evaluator = OffspringEvaluator(noise_seed=seed)
    population = START + settings.mutation * rng.standard_normal((settings.candidates, 1))
    began, generation, reached, best = time.perf_counter(), 0, None, START
    try:
        while evaluator.evaluations + settings.candidates * settings.offspring <= settings.max_evaluations:
            scores = evolvability(
                evaluator.offspring_bcs(population, settings.offspring, settings.sigma, rng, generation), measure
            )
            best = population[np.argmax(scores), 0]
            if abs(best - target) <= TOLERANCE:
                reached = evaluator.evaluations
                break
            order = np.argsort(-scores, kind="stable")
            elite = population[order[: settings.elite]]
            contests = rng.integers(0, settings.candidates, (settings.candidates - settings.elite, settings.tournament))
            winners = contests[np.arange(len(contests)), np.argmax(scores[contests], axis=1)]
            children = population[winners] + settings.mutation * rng.standard_normal((len(winners), 1))
            population = np.concatenate([elite, children])
            generation += 1
    finally:
        evaluator.close()
    return {
        "method": f"evolvability-search-{measure}",
        "seed": seed,
        "evaluations": reached,
        "reached": reached is not None,
        "generations": evaluator.evaluations // (settings.candidates * settings.offspring),
        "final_x": float(best),
        "seconds": round(time.perf_counter() - began, 2),
    }


def evolvability_es(
    name: str,
    seed: int,
    max_generations: int | None = None,
    population: int | None = None,
    target: float = MOST_SENSITIVE_X,
) -> dict:
    """MaxVar or MaxEnt (Tables S1, S2; ``population`` replaces their 500) from x = START until the
    population mean is within TOLERANCE."""
    strategy, generations = variants()[name]
    generations = max_generations or generations
    if population is not None:
        strategy = type(strategy)(**{**strategy.hyperparameters(), "population_size": population})
        name = f"{name}-population{population}"
    trainer = Trainer(strategy, ENV, init_params=[START], seed=seed, workers=0, block_size=strategy.population_size)
    began, evaluations, reached = time.perf_counter(), 0, None
    try:
        for _ in range(generations):
            evaluations += trainer.step()["env_steps"]
            mean = float(trainer.population.mean.detach()[0])
            if abs(mean - target) <= TOLERANCE:
                reached = evaluations
                break
    finally:
        trainer.close()
    return {
        "method": name,
        "seed": seed,
        "evaluations": reached,
        "reached": reached is not None,
        "generations": trainer.generation,
        "final_x": mean,
        "seconds": round(time.perf_counter() - began, 2),
    }


def median(runs: list[dict]) -> dict:
    counts = [r["evaluations"] for r in runs if r["reached"]]
    middle = float(np.median([r["evaluations"] if r["reached"] else np.inf for r in runs]))
    return {
        "median_evaluations": middle if np.isfinite(middle) else None,
        "reached": f"{len(counts)}/{len(runs)}",
        "min_evaluations": min(counts) if counts else None,
        "max_evaluations": max(counts) if counts else None,
        "median_seconds": float(np.median([r["seconds"] for r in runs])),
    }


def run(
    out: str, seeds: int, settings: Search, max_generations: int | None = None, populations: tuple = (None,)
) -> dict:
    os.makedirs(out, exist_ok=True)
    runs: dict[str, list[dict]] = {}
    for seed in range(seeds):
        for method in ("maxvar", "maxent"):
            for population in populations:
                record = evolvability_es(method, seed, max_generations, population)
                runs.setdefault(record["method"], []).append(record)
                emit(record)
        for measure in ("maxvar", "maxent"):
            record = evolvability_search(measure, seed, settings)
            runs.setdefault(record["method"], []).append(record)
            emit(record)
    summary = {method: median(records) for method, records in runs.items()}
    finite = lambda methods: [
        summary[m]["median_evaluations"] for m in methods if summary[m]["median_evaluations"] is not None
    ]
    es_best = min(finite(m for m in summary if not m.startswith("evolvability-search")), default=None)
    search_best = min(finite(m for m in summary if m.startswith("evolvability-search")), default=None)
    return {
        "experiment": "evolvability-search",
        "target": MOST_SENSITIVE_X,
        "tolerance": TOLERANCE,
        "start": START,
        "seeds": seeds,
        "search": asdict(settings),
        "methods": summary,
        "search_over_es_evaluations": search_best / es_best if es_best and search_best else None,
        "out": os.path.abspath(out),
        "command": command_line(),
        "machine": machine(),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks run evolvability-search",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", default="results/evolvability-search")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--candidates", type=int, default=Search.candidates)
    parser.add_argument("--offspring", type=int, default=Search.offspring, help="offspring evaluated per candidate")
    parser.add_argument(
        "--max-evaluations", type=int, default=Search.max_evaluations, help="the search's budget per run"
    )
    parser.add_argument(
        "--max-generations", type=int, help="cap on MaxVar's and MaxEnt's generations (default: 1,000 and 3,000)"
    )
    parser.add_argument(
        "--es-populations",
        type=int,
        nargs="*",
        default=[],
        help="also run MaxVar and MaxEnt with these population sizes beside the paper's 500",
    )
    args = parser.parse_args(argv)
    settings = Search(candidates=args.candidates, offspring=args.offspring, max_evaluations=args.max_evaluations)
    return suite.finish(run(args.out, args.seeds, settings, args.max_generations, (None, *args.es_populations)))


if __name__ == "__main__":
    raise SystemExit(main())
