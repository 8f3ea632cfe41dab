"""The driver's update (draw, log-prob, loss, backward, Adam) at 1 and 2 torch intra-op threads.

    python -m benchmarks run threads [--sizes 500x1 200x75000 1000x75000] [--repeats 20] [--load 0]

One JSON line a (strategy, population, parameters, threads): milliseconds per update (median of
``--repeats``) and the ratio against 1 thread measured in the same run. ``--load N`` starts N
busy processes for the duration, as other jobs on a shared machine would. This is the
measurement behind ``evoes.util.threads``' rule for the driver's threads.
"""

import argparse
import multiprocessing
import statistics
import time

import numpy as np
import torch

from benchmarks.common import command_line, emit, machine
from evoes import AskTell, MaxEnt, MaxVar, StandardES

STRATEGIES = {"maxent": MaxEnt, "maxvar": MaxVar, "standard": StandardES}


def _spin() -> None:
    while True:
        pass


def update_ms(cls, population: int, params: int, threads: int, repeats: int) -> float:
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        es = AskTell(
            cls(population_size=population, sigma=0.02, lr=0.01),
            init_params=np.zeros(params, np.float32),
            noise_table_size=max(1 << 20, 2 * params),
        )
        rng = np.random.default_rng(0)
        times = []
        for _ in range(repeats + 2):
            es.ask(dense=False)
            bcs, fitness = rng.normal(size=(population, 1)), rng.normal(size=population)
            began = time.perf_counter()
            es.tell(bcs=bcs, fitness=fitness)
            times.append(time.perf_counter() - began)
        return 1000 * statistics.median(times[2:])
    finally:
        torch.set_num_threads(previous)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks run threads",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--sizes", nargs="+", default=["500x1", "200x75000", "1000x75000", "10000x75000"], help="POPULATIONxPARAMETERS"
    )
    parser.add_argument("--strategies", nargs="+", default=["maxent", "maxvar", "standard"], choices=sorted(STRATEGIES))
    parser.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--load", type=int, default=0, help="busy processes to run beside the measurement")
    args = parser.parse_args(argv)
    spinners = [multiprocessing.Process(target=_spin, daemon=True) for _ in range(args.load)]
    for spinner in spinners:
        spinner.start()
    try:
        for size in args.sizes:
            population, params = (int(v) for v in size.split("x"))
            for name in args.strategies:
                baseline = None
                for threads in args.threads:
                    ms = update_ms(STRATEGIES[name], population, params, threads, args.repeats)
                    baseline = ms if baseline is None else baseline
                    emit(
                        {
                            "benchmark": "threads",
                            "strategy": name,
                            "population": population,
                            "parameters": params,
                            "threads": threads,
                            "update_ms": round(ms, 2),
                            "ratio_to_first": round(ms / baseline, 3),
                            "load_processes": args.load,
                            "command": command_line(),
                            "machine": machine(),
                        }
                    )
    finally:
        for spinner in spinners:
            spinner.terminate()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
