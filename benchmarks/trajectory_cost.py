"""What recording trajectories costs: one block of HalfCheetah episodes on each engine with a BC of
the last step (``final_x``, the baseline: nothing recorded) and with BCs of the whole episode.

    python -m benchmarks run trajectory-cost [--block 32] [--horizon 1000] [--repeats 3]

``max_x`` records one info key per step; ``all`` records two observation entries, the reward and
an info key. The variants run interleaved in one process, ``repeats`` times each, so a busy
machine slows them alike; the best time of each is reported in µs per policy-step, with its ratio
to the baseline and the peak of Python allocations (tracemalloc) during one block. One JSON line
per engine and behaviour.
"""

import argparse
import time
import tracemalloc

import numpy as np

from benchmarks.common import command_line, emit, machine
from evoes import trajectory
from evoes.behaviors import get_behavior

ENV = "evoes/HalfCheetah-v5"


@trajectory(observation=(0, 1), info=("x_position",), reward=True)
def everything(episode):
    return np.array([episode.trajectory.reward.sum()])


BEHAVIORS = {"final_x": get_behavior("final_x"), "max_x": get_behavior("max_x"), "all": everything}


def engine_for(engine: str, behavior, block: int, horizon: int):
    import evoes.envs
    from evoes.engines import make_engine
    from evoes.policies import make_policy
    from evoes.rollouts.messages import WorkerSpec

    probe = evoes.envs.make_env(ENV)
    policy = make_policy("mlp", probe.observation_space, probe.action_space)
    spec = WorkerSpec(
        env_factory=lambda: evoes.envs.make_env(ENV),
        env_name=ENV,
        policy=policy,
        behavior=behavior,
        behavior_name="bc",
        fitness=get_behavior("episode_return"),
        fitness_name="episode_return",
        noise_size=1,
        noise_seed=0,
        horizon=horizon,
        block_size=block,
        engine=engine,
    )
    return make_engine(spec), policy


def a_block(policy, block: int):
    from evoes.rollouts.messages import Block, ObservationNormalization

    rng = np.random.default_rng(0)
    center = policy.initial_params(rng)
    params = center + np.float32(0.02) * rng.standard_normal((block, center.size), dtype=np.float32)
    dim = policy.obs_dim
    return Block(
        generation=0,
        index=np.arange(block),
        params=params.astype(np.float32),
        env_seeds=np.arange(block),
        record=np.zeros(block, bool),
        normalization=ObservationNormalization(np.zeros(dim, np.float32), np.ones(dim, np.float32), 5.0),
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks run trajectory-cost",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--block", type=int, default=32)
    parser.add_argument("--horizon", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--engines", nargs="+", default=["mujoco", "gymnasium"], choices=["mujoco", "gymnasium"])
    args = parser.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    for engine_name in args.engines:
        engines = {name: engine_for(engine_name, fn, args.block, args.horizon) for name, fn in BEHAVIORS.items()}
        block = a_block(next(iter(engines.values()))[1], args.block)
        best, peaks, steps = {name: np.inf for name in engines}, {}, {}
        for name, (engine, _) in engines.items():
            tracemalloc.start()
            steps[name] = int(engine.run(block).length.sum())
            peaks[name] = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
        for _ in range(args.repeats):
            for name, (engine, _) in engines.items():
                start = time.perf_counter()
                engine.run(block)
                best[name] = min(best[name], time.perf_counter() - start)
        for name in engines:
            emit(
                {
                    "benchmark": "trajectory-cost",
                    "engine": engine_name,
                    "behavior": name,
                    "block": args.block,
                    "horizon": args.horizon,
                    "us_per_policy_step": round(1e6 * best[name] / steps[name], 2),
                    "vs_final_x": round(best[name] / best["final_x"], 3),
                    "python_peak_bytes": peaks[name],
                    "python_peak_vs_final_x": round(peaks[name] / peaks["final_x"], 2),
                    "command": command_line(),
                    "machine": machine(),
                }
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
