"""Policy-steps per second of evoes on HalfCheetah-v5 against the physics ceiling and a naive loop.

    python -m benchmarks.throughput [--populations 128 1024] [--workers N] [--block-size 8] [--backend process ray]

All three are measured in the same run, on the same number of processes:
- evoes: full ``fit`` generations (evaluation and update) after a warm-up generation, at least
  256 episodes' worth, so that small populations are not timed on one short generation;
- ceiling: the same number of HalfCheetah-v5 steps with constant actions and no policy, at most
  8 envs per process stepped in turn;
- naive: each policy its own episode, a batch-1 torch forward per step.
One JSON line per population and backend; with several ``--backend``s, each line after the
first of a population carries ``ratio_vs_process`` (the Ray backend's overhead, target ≥ 0.9).
"""

import argparse
import multiprocessing as mp
import os
import time

import numpy as np

from benchmarks.common import command_line, emit, machine

ENV = "evoes/HalfCheetah-v5"
HORIZON = 1000
TARGETS = {"vs_ceiling": 0.6, "vs_naive": 1.8}


def _single_thread():
    import torch

    torch.set_num_threads(1)


def ceiling_worker(args) -> float:
    """Step ``episodes`` episodes with zero actions, ≤8 envs at a time in turn; return seconds."""
    _single_thread()
    import evoes.envs

    episodes, seed = args
    envs = [evoes.envs.make_env(ENV) for _ in range(min(8, episodes))]
    action = np.zeros(envs[0].action_space.shape, dtype=np.float32)
    start = time.perf_counter()
    for first in range(0, episodes, len(envs)):
        group = envs[: min(len(envs), episodes - first)]
        for k, env in enumerate(group):
            env.reset(seed=seed + first + k)
        for _ in range(HORIZON):
            for env in group:
                env.step(action)
    return time.perf_counter() - start


def naive_worker(args) -> float:
    """Each policy its own episode with a batch-1 torch MLP forward per step; return seconds."""
    _single_thread()
    import torch

    import evoes.envs

    episodes, seed, sigma = args
    env = evoes.envs.make_env(ENV)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    net = torch.nn.Sequential(
        torch.nn.Linear(obs_dim, 256), torch.nn.Tanh(), torch.nn.Linear(256, 256), torch.nn.Tanh(), torch.nn.Linear(256, act_dim)
    )
    mean = torch.nn.utils.parameters_to_vector(net.parameters()).detach()
    rng = torch.Generator().manual_seed(seed)
    obs_mean, obs_std = np.zeros(obs_dim, np.float32), np.ones(obs_dim, np.float32)
    low, high = env.action_space.low, env.action_space.high
    start = time.perf_counter()
    with torch.no_grad():
        for e in range(episodes):
            torch.nn.utils.vector_to_parameters(mean + sigma * torch.randn(mean.shape, generator=rng), net.parameters())
            obs, _ = env.reset(seed=seed + e)
            for _ in range(HORIZON):
                x = torch.as_tensor(np.clip((obs - obs_mean) / obs_std, -5, 5), dtype=torch.float32)
                action = np.clip(net(x).numpy(), low, high)
                obs, _, terminated, truncated, _ = env.step(action)
                if terminated or truncated:
                    break
    return time.perf_counter() - start


def spread(worker, population: int, workers: int, extra=()) -> float:
    """Run ``worker`` on ``workers`` spawned processes sharing ``population`` episodes; policy-steps/s."""
    shares = [len(s) for s in np.array_split(np.arange(population), workers)]
    with mp.get_context("spawn").Pool(workers) as pool:
        seconds = pool.map(worker, [(n, 1000 * i, *extra) for i, n in enumerate(shares)])
    return population * HORIZON / max(seconds)


def evoes_generations(population: int, generations: int, workers: int, block_size: int, backend: str = "process") -> dict:
    from evoes import MaxVar, Trainer
    from evoes.backends.process import peak_rss

    strategy = MaxVar(population_size=population, sigma=0.02, lr=0.01)
    with Trainer(strategy, ENV, workers=workers, block_size=block_size, seed=0, backend=backend) as trainer:
        trainer.fit(1, progress=False)
        start = time.perf_counter()
        records = trainer.fit(generations, progress=False)[-generations:]
        seconds = time.perf_counter() - start
        worker_rss = max(trainer.backend.peak_rss())
        params = trainer.policy.num_params
    return {
        "generations_timed": generations,
        "evoes_steps_per_s": sum(r["env_steps"] for r in records) / seconds,
        "seconds_per_generation": seconds / generations,
        "policy_params": params,
        "driver_peak_rss_mb": peak_rss() / 2**20,
        "worker_peak_rss_mb": worker_rss / 2**20,
    }


def measure(population: int, workers: int, block_size: int, backend: str = "process") -> dict:
    """Each of the three runs the same number of steps: at least 256 episodes of 1,000 steps."""
    generations = max(1, 256 // population)
    result = {"benchmark": "throughput", "env": "HalfCheetah-v5", "policy": "mlp 2x256 tanh", "horizon": HORIZON,
              "population": population, "workers": workers, "block_size": block_size, "backend": backend}
    result.update(evoes_generations(population, generations, workers, block_size, backend))
    result["ceiling_steps_per_s"] = spread(ceiling_worker, population * generations, workers)
    result["naive_steps_per_s"] = spread(naive_worker, population * generations, workers, (0.02,))
    result["ratio_vs_ceiling"] = result["evoes_steps_per_s"] / result["ceiling_steps_per_s"]
    result["ratio_vs_naive"] = result["evoes_steps_per_s"] / result["naive_steps_per_s"]
    result["targets"] = TARGETS
    result["meets_targets"] = result["ratio_vs_ceiling"] >= TARGETS["vs_ceiling"] and result["ratio_vs_naive"] >= TARGETS["vs_naive"]
    result.update(command=command_line(), machine=machine())
    return {k: round(v, 3) if isinstance(v, float) else v for k, v in result.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--populations", type=int, nargs="+", default=[128, 1024])
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--block-size", type=int, default=8)
    parser.add_argument("--backend", nargs="+", choices=["process", "ray"], default=["process"],
                        help="backends to measure, each beside the others in the same run (ray: one actor per worker)")
    args = parser.parse_args(argv)
    for population in args.populations:
        first = None
        for backend in args.backend:
            result = measure(population, args.workers, args.block_size, backend)
            if first is None:
                first = result
            elif first["backend"] == "process":
                result["ratio_vs_process"] = round(result["evoes_steps_per_s"] / first["evoes_steps_per_s"], 3)
            emit(result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
