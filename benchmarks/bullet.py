"""The paper's simulator beside MuJoCo: env steps per second, and how far a random-init population spreads.

    python -m benchmarks run bullet [--envs HalfCheetahBullet AntBullet HalfCheetah] [--seconds 10]
        [--population 200] [--horizon 1000] [--workers 2] [--seeds 0 1 2] [--engine gymnasium]

Two kinds of JSON line:
- ``"kind": "env_steps"``, one per env: ``env.step`` of the preset with uniform random actions on
  one core for ``--seconds`` (resetting when an episode ends), the envs taking turns of 0.5 s so
  that each sees the same load, in steps per second of wall time and CPU µs per step;
- ``"kind": "initial_population"``, one per (env, seed): the first generation of a trainer from
  the policy's random init (population ``--population``, σ = 0.02, horizon ``--horizon``, on
  ``--workers`` processes, every preset on ``--engine``): its seconds and policy-steps per second, and
  the spread of the samples' final x (and y on Ant): min, max, standard deviation, 5th and 95th
  percentiles.
Each line carries the machine's load average when it was measured: on a machine that other work
shares, compare the CPU µs of lines measured together rather than their wall-clock rates.
"""

import argparse
import os
import time

import numpy as np

from benchmarks.common import command_line, emit, machine

ENVS = {
    "HalfCheetahBullet": "evoes/HalfCheetahBullet-v0",
    "AntBullet": "evoes/AntBullet-v0",
    "HalfCheetah": "evoes/HalfCheetah-v5",
    "Ant": "evoes/Ant-v5",
}
SIGMA = 0.02


class Stepper:
    """One preset's env stepped with uniform random actions, resetting when an episode ends, with
    the wall and CPU seconds its steps took."""

    def __init__(self, env_id: str, seed: int = 0):
        import evoes.envs

        self.env, self.seed = evoes.envs.make_env(env_id), seed
        self.env.action_space.seed(seed)
        self.env.reset(seed=seed)
        self.time_step = float(self.env.unwrapped.dt)
        self.steps, self.episodes, self.wall, self.cpu = 0, 0, 0.0, 0.0

    def run(self, seconds: float) -> None:
        env = self.env
        start, cpu = time.perf_counter(), time.process_time()
        while time.perf_counter() - start < seconds:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            self.steps += 1
            if terminated or truncated:
                self.episodes += 1
                env.reset(seed=self.seed + self.episodes)
        self.wall += time.perf_counter() - start
        self.cpu += time.process_time() - cpu

    def result(self) -> dict:
        return {
            "steps": self.steps,
            "steps_per_s": self.steps / self.wall,
            "cpu_us_per_step": self.cpu / self.steps * 1e6,
            "time_step_s": self.time_step,
        }


def env_steps(env_ids: list[str], seconds: float, burst: float = 0.5) -> dict:
    """``seconds`` of ``env.step`` for each env on this core, in turns of ``burst`` seconds, so that
    every env sees the same share of whatever else the machine runs."""
    steppers = {env_id: Stepper(env_id) for env_id in env_ids}
    for _ in range(max(1, round(seconds / burst))):
        for stepper in steppers.values():
            stepper.run(burst)
    for stepper in steppers.values():
        stepper.env.close()
    return {env_id: stepper.result() for env_id, stepper in steppers.items()}


def spread(values: np.ndarray) -> dict:
    return {
        "min": float(values.min()),
        "max": float(values.max()),
        "std": float(values.std()),
        "p5": float(np.percentile(values, 5)),
        "p95": float(np.percentile(values, 95)),
    }


def initial_population(env_id: str, population: int, horizon: int, workers: int, seed: int, engine: str) -> dict:
    """One generation from the random init: its time and its samples' final positions."""
    from evoes import MaxEnt, Trainer

    with Trainer(
        MaxEnt(population_size=population, sigma=SIGMA),
        env_id,
        horizon=horizon,
        workers=workers,
        seed=seed,
        engine=engine,
    ) as trainer:
        trainer.backend  # workers started before the clock
        start = time.perf_counter()
        record = trainer.fit(1, progress=False)[-1]
        seconds = time.perf_counter() - start
        bc, used = trainer.last_result.bc, trainer.engine
    result = {
        "seconds": seconds,
        "steps_per_s": record["env_steps"] / seconds,
        "engine": used,
        "episode_length_mean": record["episode_length_mean"],
        "final_x": spread(bc[:, 0]),
    }
    if bc.shape[1] > 1:
        result["final_y"] = spread(bc[:, 1])
        result["final_radius"] = spread(np.linalg.norm(bc, axis=1))
    return result


def _rounded(value):
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return round(value, 4) if isinstance(value, float) else value


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks run bullet",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--envs", nargs="+", default=["HalfCheetahBullet", "AntBullet", "HalfCheetah"], choices=list(ENVS)
    )
    parser.add_argument("--seconds", type=float, default=10.0, help="seconds of env.step per env (0: skip)")
    parser.add_argument("--population", type=int, default=200)
    parser.add_argument("--horizon", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--seeds", type=int, nargs="*", default=[0, 1, 2], help="seeds of the initial populations (none: skip)"
    )
    parser.add_argument(
        "--engine",
        choices=["gymnasium", "auto"],
        default="gymnasium",
        help="the trainer's engine (auto: mujoco for the MuJoCo presets)",
    )
    args = parser.parse_args(argv)
    common = {"benchmark": "bullet", "command": command_line(), "machine": machine()}
    if args.seconds > 0:
        for env_id, result in env_steps([ENVS[name] for name in args.envs], args.seconds).items():
            emit(
                _rounded(
                    {
                        "kind": "env_steps",
                        "env": env_id,
                        "seconds": args.seconds,
                        **result,
                        "load_average": os.getloadavg(),
                        **common,
                    }
                )
            )
    for name in args.envs:
        for seed in args.seeds:
            result = initial_population(ENVS[name], args.population, args.horizon, args.workers, seed, args.engine)
            emit(
                _rounded(
                    {
                        "kind": "initial_population",
                        "env": ENVS[name],
                        "seed": seed,
                        "population": args.population,
                        "sigma": SIGMA,
                        "horizon": args.horizon,
                        "workers": args.workers,
                        **result,
                        "load_average": os.getloadavg(),
                        **common,
                    }
                )
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
