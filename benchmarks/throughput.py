"""Policy-steps per second of evoes's engines against the gym physics ceiling and a naive loop.

    python -m benchmarks run throughput [--envs HalfCheetah Ant] [--populations 64 1024 10000]
        [--workers N] [--block-size B] [--engines gymnasium mujoco] [--threads 2] [--generations G]
        [--horizon H]
        [--backend process ray]

For each env and population, all of these run in the same invocation, on the same cores:
- evoes, each engine: full ``fit`` generations (evaluation and the driver's update) on ``workers``
  processes, at least 256 episodes' worth, with the engine's own split of the time per
  policy-step into physics, policy forward (input normalisation included) and the loop's own
  work, and what remains of the wall time (driver update, transport, idle workers);
- evoes, mujoco engine with one process of ``--threads`` Batch threads instead of one process
  per core (skipped with ``--threads 0``);
- ceiling: the same number of env steps through gymnasium's ``env.step`` with zero actions and
  no policy, at most 8 envs per process stepped in turn;
- naive: each policy its own episode, a batch-1 torch forward per step.
Populations of 10,000 or more run at horizon 100 (a full horizon takes too long here); others
at the preset's 1,000. One JSON line per (env, population).

Rates are wall-clock ``steps_per_s`` and their ratios (``*_vs_ceiling``); on a machine that other
work shares, the ``*_cpu`` ratios compare CPU µs per policy-step (workers' and driver's CPU time
against the baselines' workers'), which descheduling does not inflate.
With ``--backend process ray``, the last engine is also measured on Ray actors (one per worker)
in the same run, and ``ray_vs_process`` is its rate over the process backend's (target >= 0.9).
"""

import argparse
import multiprocessing as mp
import os
import time

import numpy as np

from benchmarks.common import command_line, emit, machine
from evoes.rollouts.messages import default_block_size

ENVS = {"HalfCheetah": "evoes/HalfCheetah-v5", "Ant": "evoes/Ant-v5"}
HORIZON, LONG_POPULATION_HORIZON = 1000, 100
TARGETS = {
    "HalfCheetah": {"mujoco_vs_ceiling": 1.2, "mujoco_vs_naive": 2.7},
    "Ant": {"mujoco_vs_ceiling": 1.1},
}


def horizon_for(population: int) -> int:
    return LONG_POPULATION_HORIZON if population >= 10_000 else HORIZON


def _single_thread():
    import torch

    torch.set_num_threads(1)


# -- baselines, one function a process -----------------------------------------------------------
def ceiling_worker(args) -> float:
    """Step ``episodes`` episodes with zero actions, ≤8 envs at a time in turn; return seconds."""
    _single_thread()
    import evoes.envs

    env_id, horizon, episodes, seed = args
    envs = [evoes.envs.make_env(env_id) for _ in range(min(8, episodes))]
    action = np.zeros(envs[0].action_space.shape, dtype=np.float32)
    start, cpu = time.perf_counter(), time.process_time()
    for first in range(0, episodes, len(envs)):
        group = envs[: min(len(envs), episodes - first)]
        for k, env in enumerate(group):
            env.reset(seed=seed + first + k)
        for _ in range(horizon):
            for env in group:
                env.step(action)
    return time.perf_counter() - start, time.process_time() - cpu, episodes * horizon


def naive_worker(args) -> float:
    """Each policy its own episode with a batch-1 torch MLP forward per step; return seconds."""
    _single_thread()
    import torch

    import evoes.envs

    env_id, horizon, episodes, seed, sigma = args
    env = evoes.envs.make_env(env_id)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    net = torch.nn.Sequential(
        torch.nn.Linear(obs_dim, 256),
        torch.nn.Tanh(),
        torch.nn.Linear(256, 256),
        torch.nn.Tanh(),
        torch.nn.Linear(256, act_dim),
    )
    mean = torch.nn.utils.parameters_to_vector(net.parameters()).detach()
    rng = torch.Generator().manual_seed(seed)
    obs_mean, obs_std = np.zeros(obs_dim, np.float32), np.ones(obs_dim, np.float32)
    low, high = env.action_space.low, env.action_space.high
    steps = 0
    start, cpu = time.perf_counter(), time.process_time()
    with torch.no_grad():
        for e in range(episodes):
            torch.nn.utils.vector_to_parameters(mean + sigma * torch.randn(mean.shape, generator=rng), net.parameters())
            obs, _ = env.reset(seed=seed + e)
            for _ in range(horizon):
                x = torch.as_tensor(np.clip((obs - obs_mean) / obs_std, -5, 5), dtype=torch.float32)
                action = np.clip(net(x).numpy(), low, high)
                obs, _, terminated, truncated, _ = env.step(action)
                steps += 1
                if terminated or truncated:
                    break
    return time.perf_counter() - start, time.process_time() - cpu, steps


def spread(worker, env_id: str, horizon: int, episodes: int, workers: int, extra=()) -> tuple[float, float]:
    """Run ``worker`` on ``workers`` spawned processes sharing ``episodes`` episodes: (steps
    per second of wall time, CPU µs per step)."""
    shares = [len(s) for s in np.array_split(np.arange(episodes), workers)]
    with mp.get_context("spawn").Pool(workers) as pool:
        results = pool.map(worker, [(env_id, horizon, n, 1000 * i, *extra) for i, n in enumerate(shares) if n])
    steps = sum(n for _, _, n in results)
    return steps / max(seconds for seconds, _, _ in results), sum(cpu for _, cpu, _ in results) / steps * 1e6


# -- evoes ---------------------------------------------------------------------------------------
def evoes_generations(
    env_id: str,
    population: int,
    horizon: int,
    generations: int,
    workers: int,
    block_size: int,
    engine: str,
    threads: int = 1,
    backend: str = "process",
) -> dict:
    """Time ``generations`` full generations (after a warm-up one where it is cheap); the rate,
    and the engine's µs per policy-step split into physics, policy, loop and the rest."""
    from evoes import MaxVar, Trainer
    from evoes.backends.worker_process import peak_rss

    strategy = MaxVar(population_size=population, sigma=0.02, lr=0.01)
    with Trainer(
        strategy,
        env_id,
        workers=workers,
        block_size=block_size,
        seed=0,
        horizon=horizon,
        engine=engine,
        engine_threads=threads,
        backend=backend,
    ) as trainer:
        trainer.backend  # workers started and ready before the clock
        if population * horizon <= 16_000:
            trainer.fit(1, progress=False)
        timings = {"physics": 0.0, "policy": 0.0, "total": 0.0, "cpu": 0.0}

        def add(t, record):
            for name in timings:
                timings[name] += t.last_result.timings.get(name, 0.0)

        start, driver_cpu = time.perf_counter(), time.process_time()
        records = trainer.fit(generations, progress=False, callback=add)[-generations:]
        seconds, driver_cpu = time.perf_counter() - start, time.process_time() - driver_cpu
        worker_rss = max(getattr(trainer.backend, "peak_rss", lambda: [0])())
    steps = sum(r["env_steps"] for r in records)
    wall_us = seconds / steps * 1e6
    cpus = workers * threads
    return {
        "steps_per_s": steps / seconds,
        "seconds_per_generation": seconds / generations,
        "us_per_step": {
            "wall": wall_us,
            "cpu": wall_us * cpus,
            "physics": timings["physics"] / steps * 1e6,
            "policy": timings["policy"] / steps * 1e6,
            "loop": (timings["total"] - timings["physics"] - timings["policy"]) / steps * 1e6,
            "driver_transport_idle": wall_us * cpus - timings["total"] / steps * 1e6,
            "cpu_workers": timings["cpu"] / steps * 1e6,
            "cpu_driver": driver_cpu / steps * 1e6,
        },
        "episode_length_mean": float(np.mean([r["episode_length_mean"] for r in records])),
        "driver_peak_rss_mb": peak_rss() / 2**20,
        "worker_peak_rss_mb": worker_rss / 2**20,
    }


def measure(
    name: str,
    population: int,
    workers: int,
    block_size: int,
    engines,
    threads: int,
    generations=None,
    horizon=None,
    backends=("process",),
) -> dict:
    env_id = ENVS[name]
    block_size = block_size or default_block_size(population)
    horizon = horizon or horizon_for(population)
    generations = generations or max(1, 256 // population)
    result = {
        "benchmark": "throughput",
        "env": env_id,
        "policy": "mlp 2x256 tanh",
        "horizon": horizon,
        "population": population,
        "generations_timed": generations,
        "workers": workers,
        "block_size": block_size,
    }
    for engine in engines:
        result[engine] = evoes_generations(env_id, population, horizon, generations, workers, block_size, engine)
    for backend in backends:
        if backend != "process":
            label = f"{engines[-1]}_{backend}"
            result[label] = evoes_generations(
                env_id, population, horizon, generations, workers, block_size, engines[-1], backend=backend
            )
            result[f"{backend}_vs_process"] = result[label]["steps_per_s"] / result[engines[-1]]["steps_per_s"]
    if threads and "mujoco" in engines:
        label = f"mujoco_1x{threads}_threads"
        result[label] = evoes_generations(env_id, population, horizon, generations, 1, block_size, "mujoco", threads)
        result["faster_layout"] = (
            label if result[label]["steps_per_s"] > result["mujoco"]["steps_per_s"] else f"mujoco_{workers}x1"
        )
    episodes = population * generations
    result["ceiling_steps_per_s"], result["ceiling_cpu_us_per_step"] = spread(
        ceiling_worker, env_id, horizon, episodes, workers
    )
    result["naive_steps_per_s"], result["naive_cpu_us_per_step"] = spread(
        naive_worker, env_id, horizon, episodes, workers, (0.02,)
    )
    for engine in engines:
        result[f"{engine}_vs_ceiling"] = result[engine]["steps_per_s"] / result["ceiling_steps_per_s"]
        result[f"{engine}_vs_naive"] = result[engine]["steps_per_s"] / result["naive_steps_per_s"]
        cpu = result[engine]["us_per_step"]["cpu_workers"] + result[engine]["us_per_step"]["cpu_driver"]
        result[f"{engine}_vs_ceiling_cpu"] = result["ceiling_cpu_us_per_step"] / cpu
        result[f"{engine}_vs_naive_cpu"] = result["naive_cpu_us_per_step"] / cpu
    targets = TARGETS.get(name, {})
    result["targets"] = targets
    if all(key in result for key in targets):
        result["meets_targets"] = all(result[key] >= value for key, value in targets.items())
    result.update(command=command_line(), machine=machine())
    return _rounded(result)


def _rounded(value):
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return round(value, 3) if isinstance(value, float) else value


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks run throughput",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--envs", nargs="+", default=list(ENVS), choices=list(ENVS))
    parser.add_argument("--populations", type=int, nargs="+", default=[64, 1024, 10_000])
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--block-size", type=int, help="samples per block (default: the trainer's, by population)")
    parser.add_argument("--engines", nargs="+", default=["gymnasium", "mujoco"], choices=["gymnasium", "mujoco"])
    parser.add_argument(
        "--threads",
        type=int,
        default=os.cpu_count(),
        help="Batch threads of the one-process mujoco layout measured beside one process per core (0: skip)",
    )
    parser.add_argument("--generations", type=int, help="generations to time (default: at least 256 episodes' worth)")
    parser.add_argument(
        "--horizon", type=int, help="episode length for every population (default: 1,000, 100 from 10,000)"
    )
    parser.add_argument(
        "--backend",
        nargs="+",
        choices=["process", "ray"],
        default=["process"],
        help="backends to measure the last engine on, beside the process backend in the same run",
    )
    args = parser.parse_args(argv)
    for name in args.envs:
        for population in args.populations:
            emit(
                measure(
                    name,
                    population,
                    args.workers,
                    args.block_size,
                    args.engines,
                    args.threads,
                    args.generations,
                    args.horizon,
                    args.backend,
                )
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
