"""How evoes scales with workers: policy-steps/s and seconds per generation at each worker count,
beside the physics ceiling at the largest count, in one run.

    python -m benchmarks.scaling [--workers 1 2 4 8 16] [--population 1024] [--horizon 1000]
        [--backend process ray] [--env HalfCheetah]

Efficiency at N workers = steps/s at N ÷ (N × steps/s at the first count, scaled to one worker).
One JSON line per (backend, worker count), then one summary line.
"""

import argparse

from benchmarks.common import command_line, emit, machine
from benchmarks.throughput import ENVS, _rounded, ceiling_worker, evoes_generations, spread
from evoes.rollouts.messages import default_block_size


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks run scaling",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2, 4, 8, 16])
    parser.add_argument("--population", type=int, default=1024)
    parser.add_argument("--horizon", type=int, default=1000)
    parser.add_argument("--generations", type=int, default=1)
    parser.add_argument("--block-size", type=int, help="samples per block (default: the trainer's, by population)")
    parser.add_argument("--backend", nargs="+", choices=["process", "ray"], default=["process"])
    parser.add_argument("--env", choices=list(ENVS), default="HalfCheetah")
    args = parser.parse_args(argv)
    env_id, counts = ENVS[args.env], sorted(args.workers)
    args.block_size = args.block_size or default_block_size(args.population)
    base = {
        "benchmark": "scaling",
        "env": env_id,
        "population": args.population,
        "horizon": args.horizon,
        "generations_timed": args.generations,
        "block_size": args.block_size,
    }
    summary = dict(base, efficiency={})
    for backend in args.backend:
        first = None
        for n in counts:
            run = evoes_generations(
                env_id, args.population, args.horizon, args.generations, n, args.block_size, "auto", backend=backend
            )
            first = first or (n, run["steps_per_s"])
            efficiency = run["steps_per_s"] / (n / first[0] * first[1])
            summary["efficiency"][f"{backend}_{n}"] = efficiency
            emit(
                _rounded(
                    dict(
                        base,
                        backend=backend,
                        workers=n,
                        efficiency=efficiency,
                        **run,
                        command=command_line(),
                        machine=machine(),
                    )
                )
            )
    steps_per_s, cpu_us = spread(ceiling_worker, env_id, args.horizon, args.population * args.generations, counts[-1])
    summary.update(
        ceiling_workers=counts[-1],
        ceiling_steps_per_s=steps_per_s,
        ceiling_cpu_us_per_step=cpu_us,
        command=command_line(),
        machine=machine(),
    )
    emit(_rounded(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
