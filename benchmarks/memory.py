"""Driver peak memory of one generation's update at the paper's population, without rollouts.

    python -m benchmarks run memory [--population 10000] [--bc-dim 1] [--updates 2]
                                    [--strategies standard maxvar maxent gmm-maxent]

The update is what the trainer does after evaluation: ``population.sample``, ``population.log_prob``,
``strategy.loss`` on synthetic BCs and fitness (standard normal), ``backward`` and the Adam step,
with the 72,198-parameter ``mlp`` of ``evoes/HalfCheetah-v5`` and the trainer's own noise table:
one warm-up update, then ``--updates`` timed ones; the peak covers them all.
Each strategy runs in a fresh interpreter so that its peak RSS (VmHWM) is its own. The baseline,
measured in the same run, is MaxEnt with its kernel computed dense (``block_entries = None``, the
N×N form evoes used before), plus each process's RSS just before its update (imports, the noise
table, the env probe). One JSON line per strategy; MB are 10⁶ bytes, the target is 1.5 GB peak.
"""

import argparse
import json
import os
import subprocess
import sys
import time

ENV = "evoes/HalfCheetah-v5"
TARGET_MB = 1500.0
STRATEGIES = ("standard", "maxvar", "maxent", "gmm-maxent")
BASELINE = "maxent-dense"


def make_strategy(name: str, population: int):
    from evoes import GMM, MaxEnt, MaxVar, StandardES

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
    from evoes.backends.worker import memory_status
    from evoes.strategies import Outcome

    trainer = Trainer(make_strategy(name, population), ENV, workers=0, seed=0)
    rng = np.random.default_rng(0)
    outcomes = [Outcome(torch.from_numpy(rng.standard_normal((population, bc_dim))), torch.from_numpy(rng.standard_normal(population)))
                for _ in range(updates + 1)]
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


def in_fresh_process(name: str, args) -> dict:
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    command = [sys.executable, "-m", "benchmarks.memory", "--child", name, "--population", str(args.population),
               "--bc-dim", str(args.bc_dim), "--updates", str(args.updates)]
    done = subprocess.run(command, cwd=root, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"memory benchmark of {name} failed (exit code {done.returncode}):\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks run memory", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--population", type=int, default=10_000)
    parser.add_argument("--bc-dim", type=int, default=1, help="BC dimensions (HalfCheetah's final x: 1)")
    parser.add_argument("--updates", type=int, default=2, help="updates timed in each process, after one warm-up")
    parser.add_argument("--strategies", nargs="+", default=list(STRATEGIES), choices=STRATEGIES)
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.population < 2 or args.population % 2:
        raise SystemExit(f"--population must be an even number of at least 2, got {args.population}")
    if args.bc_dim < 1 or args.updates < 1:
        raise SystemExit("--bc-dim and --updates must be positive")
    if args.child:
        print(json.dumps(measure_update(args.child, args.population, args.bc_dim, args.updates)), flush=True)
        return 0

    from benchmarks.common import command_line, emit, machine

    baseline = in_fresh_process(BASELINE, args)
    for name in args.strategies:
        result = in_fresh_process(name, args)
        record = {"benchmark": "memory", "env": ENV, "population": args.population, "bc_dim": args.bc_dim,
                  "updates": args.updates, **result,
                  "update_mb": result["peak_rss_mb"] - result["rss_before_mb"],
                  "baseline_dense_maxent": {k: baseline[k] for k in ("peak_rss_mb", "rss_before_mb", "seconds_per_update")},
                  "ratio_vs_dense_maxent": result["peak_rss_mb"] / baseline["peak_rss_mb"],
                  "target_mb": TARGET_MB, "meets_target": result["peak_rss_mb"] < TARGET_MB,
                  "command": command_line(), "machine": machine()}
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
