"""Driver peak memory of one generation's update at the paper's population, without rollouts;
with ``--generation``, of a whole first generation beside the trainer's memory estimate.

    python -m benchmarks run memory [--population 10000] [--bc-dim 1] [--updates 2]
                                    [--strategies standard maxvar maxent gmm-maxent]
    python -m benchmarks run memory --generation [--horizon 1] [--population 10000] [--strategies ...]

The update is what the trainer does after evaluation: ``population.sample``, ``population.log_prob``,
``strategy.loss`` on synthetic BCs and fitness (standard normal), ``backward`` and the Adam step,
with the 72,198-parameter ``mlp`` of ``evoes/HalfCheetah-v5`` and the trainer's own noise table:
one warm-up update, then ``--updates`` timed ones; the peak covers them all.
Each strategy runs in a fresh interpreter so that its peak RSS (VmHWM) is its own. The baseline,
measured in the same run, is MaxEnt with its kernel computed dense (``block_entries = None``, the
N×N form evoes used before), plus each process's RSS just before its update (imports, the noise
table, the env probe). One JSON line per strategy; MB are 10⁶ bytes, the target is 1.5 GB peak.

``--generation`` calibrates ``Trainer.memory_estimate``: in a fresh interpreter with evoes imported,
the peak RSS is reset (``/proc/self/clear_refs``), then the trainer is built (serial backend,
``--horizon`` steps per episode) and runs one generation, rollouts included; the line gives the
peak's increase over the RSS before the trainer, the estimate's parts and their ratio.
"""

import argparse
import json
import os
import subprocess
import sys
import time

ENV = "evoes/HalfCheetah-v5"
TARGET_MB = 1500.0
STRATEGIES = (
    "standard",
    "maxvar",
    "maxent",
    "gmm-maxent",
    "gmm",
    "gmm-split",
    "novelty",
    "nsr",
    "quality-evolvability",
)
BASELINE = "maxent-dense"


def make_strategy(name: str, population: int):
    from evoes import GMM, NSRES, GMMSplit, MaxEnt, MaxVar, NoveltyES, QualityEvolvability, StandardES

    shared = dict(population_size=population, sigma=0.02, lr=0.01, l2=0.05)
    if name == "standard":
        return StandardES(**shared)
    if name == "maxvar":
        return MaxVar(**shared)
    if name in ("maxent", BASELINE):
        strategy = MaxEnt(**shared)
        if name == BASELINE:
            strategy.block_entries = None
        return strategy
    if name == "gmm-maxent":
        return GMM(base="maxent", components=2, **shared)
    if name == "gmm":
        return GMM(components=2, **shared)
    if name == "gmm-split":
        return GMMSplit(components=2, **shared)
    if name == "novelty":
        return NoveltyES(**shared)
    if name == "nsr":
        return NSRES(**shared)
    if name == "quality-evolvability":
        return QualityEvolvability(evolvability="maxent", **shared)
    raise SystemExit(f"unknown strategy {name!r}; choose from {STRATEGIES + (BASELINE,)}")


def update(trainer, outcome) -> None:
    """One generation's update, as ``Trainer.step`` runs it once the BCs are in."""
    samples = trainer.population.sample(trainer.strategy.population_size, trainer.rng)
    log_prob = trainer.population.log_prob(samples)
    loss = trainer.strategy.loss(outcome, log_prob)
    trainer.optimizer.zero_grad()
    loss.backward()
    trainer.optimizer.step()


def measure_update(name: str, population: int, bc_dim: int, updates: int) -> dict:
    """In this process: build the trainer's driver state, then run one warm-up update and time
    ``updates`` more, each on its own synthetic BCs."""
    import numpy as np
    import torch

    from evoes import Trainer
    from evoes.backends.worker_process import memory_status
    from evoes.strategies import Outcome

    trainer = Trainer(make_strategy(name, population), ENV, workers=0, seed=0, **_source(name))
    rng = np.random.default_rng(0)
    outcomes = [
        Outcome(
            torch.from_numpy(rng.standard_normal((population, bc_dim))),
            torch.from_numpy(rng.standard_normal(population)),
        )
        for _ in range(updates + 1)
    ]
    before = memory_status()
    update(trainer, outcomes[0])
    start = time.perf_counter()
    for outcome in outcomes[1:]:
        update(trainer, outcome)
    seconds = (time.perf_counter() - start) / updates
    if not torch.isfinite(trainer.population.mean).all():
        raise RuntimeError(f"{name}: the update gave a non-finite mean")
    return {
        "strategy": name,
        "policy_params": trainer.policy.num_params,
        "noise_table_mb": trainer.noise.size * 4 / 1e6,
        "rss_before_mb": before["rss"] / 1e6,
        "peak_rss_before_mb": before["peak"] / 1e6,
        "peak_rss_mb": memory_status()["peak"] / 1e6,
        "seconds_per_update": seconds,
    }


def _source(name: str) -> dict:
    """``init_from`` for a strategy that starts from a trained population (GMMSplit): a fresh
    Standard ES trainer, whose mean is as good a start as any for measuring memory."""
    from evoes import StandardES, Trainer

    return {"init_from": Trainer(StandardES(population_size=2), ENV, workers=0)} if name == "gmm-split" else {}


def reset_peak() -> None:
    """Set this process's peak RSS (VmHWM) to its RSS now, so that a later peak is a later allocation's."""
    with open("/proc/self/clear_refs", "w") as file:
        file.write("5")


def measure_generation(name: str, population: int, horizon: int) -> dict:
    """In this process: build the trainer, run its first generation, and compare the peak RSS
    increase with ``Trainer.memory_estimate``."""
    from evoes import Trainer
    from evoes.backends.worker_process import memory_status

    source = _source(name)
    reset_peak()
    before = memory_status()
    start = time.perf_counter()
    with Trainer(make_strategy(name, population), ENV, workers=0, seed=0, horizon=horizon, **source) as trainer:
        estimate = trainer.memory_estimate()
        trainer.step()
    measured = memory_status()["peak"] - before["rss"]
    return {
        "strategy": name,
        "policy_params": trainer.policy.num_params,
        "rss_before_mb": before["rss"] / 1e6,
        "measured_mb": measured / 1e6,
        "estimate_mb": estimate.total / 1e6,
        "estimate_parts_mb": {part: size / 1e6 for part, size in estimate.parts.items()},
        "estimate_over_measured": estimate.total / measured,
        "seconds": time.perf_counter() - start,
    }


def in_fresh_process(name: str, args) -> dict:
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    command = [
        sys.executable,
        "-m",
        "benchmarks.memory",
        "--child",
        name,
        "--population",
        str(args.population),
        "--bc-dim",
        str(args.bc_dim),
        "--updates",
        str(args.updates),
        "--horizon",
        str(args.horizon),
    ]
    if args.generation:
        command.append("--generation")
    done = subprocess.run(command, cwd=root, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"memory benchmark of {name} failed (exit code {done.returncode}):\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks run memory",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--population", type=int, default=10_000)
    parser.add_argument("--bc-dim", type=int, default=1, help="BC dimensions (HalfCheetah's final x: 1)")
    parser.add_argument("--updates", type=int, default=2, help="updates timed in each process, after one warm-up")
    parser.add_argument("--strategies", nargs="+", default=list(STRATEGIES), choices=STRATEGIES)
    parser.add_argument(
        "--generation",
        action="store_true",
        help="measure a whole first generation against Trainer.memory_estimate, not the update alone",
    )
    parser.add_argument("--horizon", type=int, default=1, help="steps per episode with --generation")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.population < 2 or args.population % 2:
        raise SystemExit(f"--population must be an even number of at least 2, got {args.population}")
    if args.bc_dim < 1 or args.updates < 1 or args.horizon < 1:
        raise SystemExit("--bc-dim, --updates and --horizon must be positive")
    if args.child:
        if args.generation:
            result = measure_generation(args.child, args.population, args.horizon)
        else:
            result = measure_update(args.child, args.population, args.bc_dim, args.updates)
        print(json.dumps(result), flush=True)
        return 0

    from benchmarks.common import command_line, emit, machine

    if args.generation:
        for name in args.strategies:
            emit(
                _rounded(
                    {
                        "benchmark": "memory-generation",
                        "env": ENV,
                        "population": args.population,
                        "horizon": args.horizon,
                        **in_fresh_process(name, args),
                        "command": command_line(),
                        "machine": machine(),
                    }
                )
            )
        return 0

    baseline = in_fresh_process(BASELINE, args)
    for name in args.strategies:
        result = in_fresh_process(name, args)
        record = {
            "benchmark": "memory",
            "env": ENV,
            "population": args.population,
            "bc_dim": args.bc_dim,
            "updates": args.updates,
            **result,
            "update_mb": result["peak_rss_mb"] - result["rss_before_mb"],
            "baseline_dense_maxent": {k: baseline[k] for k in ("peak_rss_mb", "rss_before_mb", "seconds_per_update")},
            "ratio_vs_dense_maxent": result["peak_rss_mb"] / baseline["peak_rss_mb"],
            "target_mb": TARGET_MB,
            "meets_target": result["peak_rss_mb"] < TARGET_MB,
            "command": command_line(),
            "machine": machine(),
        }
        emit(_rounded(record))
    return 0


def _rounded(value):
    if isinstance(value, float):
        return round(value, 3)
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return value


if __name__ == "__main__":
    raise SystemExit(main())
