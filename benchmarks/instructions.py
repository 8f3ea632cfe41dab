"""Instructions per policy-step, counted by valgrind's callgrind: a cost split that other work on
the machine cannot disturb, unlike seconds.

    python -m benchmarks.instructions [--env HalfCheetah|Ant|Ant-fast] [--block-sizes 8 32]

Each case runs in a child process under ``valgrind --tool=callgrind`` twice, at two horizons; the
difference of the two totals divided by the difference of their steps is the cost of one more
policy-step, free of start-up. Cases, all in one process (no workers), the same random actions or
the preset's 2x256 MLP:
- physics: ``mj_step`` x frame_skip on one ``MjData`` (MuJoCo alone);
- ceiling: gymnasium's ``env.step`` (the throughput benchmark's ceiling, without its zero actions);
- the mujoco engine stepping a block of each of ``--block-sizes`` policies in one MaxVar generation,
  and the gymnasium engine at the first of them.
Counts are not time: the policy forward reads its weights from memory, which instructions do not
price. One JSON line, with each case's ratio to the ceiling's count.
"""

import argparse
import shutil
import subprocess
import sys
import tempfile

from benchmarks.common import command_line, emit, machine
from benchmarks import throughput

#: The throughput benchmark's envs and the implicitfast Ant, whose physics is what differs.
ENVS = {**throughput.ENVS, "Ant-fast": "evoes/Ant-fast-v0"}

CASE = r"""
import sys
import numpy as np
import gymnasium as gym
import mujoco
import evoes
from evoes import MaxVar, Trainer

kind, env_id, steps, block = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
rng = np.random.default_rng(0)
if kind in ("physics", "ceiling"):
    env = gym.make(env_id)
    env.reset(seed=0)
    actions = rng.uniform(-1, 1, (steps, *env.action_space.shape)).astype(np.float32)
    model, data, skip = env.unwrapped.model, env.unwrapped.data, env.unwrapped.frame_skip
    for action in actions:
        if kind == "physics":
            data.ctrl[:] = action
            mujoco.mj_step(model, data, nstep=skip)
        else:
            env.step(action)
else:
    with Trainer(MaxVar(population_size=block, sigma=0.02, lr=0.01), env_id, workers=0, block_size=block, seed=0,
                 horizon=steps, engine=kind) as trainer:
        trainer.fit(1, progress=False)
"""


def count(kind: str, env_id: str, steps: int, block: int) -> int:
    with tempfile.TemporaryDirectory() as directory:
        out = f"{directory}/callgrind.out"
        result = subprocess.run(
            [
                "valgrind",
                "--tool=callgrind",
                f"--callgrind-out-file={out}",
                sys.executable,
                "-c",
                CASE,
                kind,
                env_id,
                str(steps),
                str(block),
            ],
            capture_output=True,
            text=True,
            check=True,
        )
    for line in result.stderr.splitlines():
        if "Collected :" in line:
            return int(line.split(":")[-1])
    raise RuntimeError(f"callgrind printed no total for {kind}: {result.stderr[-500:]}")


def per_step(kind: str, env_id: str, block: int, short: int, long: int) -> float:
    """Instructions of one more policy-step: the slope between two horizons."""
    rollouts = 1 if kind in ("physics", "ceiling") else block
    return (count(kind, env_id, long, block) - count(kind, env_id, short, block)) / ((long - short) * rollouts)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks run instructions",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--env", choices=list(ENVS), default="HalfCheetah")
    parser.add_argument("--block-sizes", type=int, nargs="+", default=[8, 32])
    parser.add_argument("--steps", type=int, nargs=2, default=[50, 150], help="the two horizons of each engine case")
    args = parser.parse_args(argv)
    if shutil.which("valgrind") is None:
        raise SystemExit("valgrind is not installed (Debian: apt-get install valgrind)")
    env_id, (short, long) = ENVS[args.env], args.steps
    cases = {
        "physics": per_step("physics", env_id, 1, 4 * short, 4 * long),
        "ceiling": per_step("ceiling", env_id, 1, 4 * short, 4 * long),
    }
    cases[f"gymnasium_block{args.block_sizes[0]}"] = per_step("gymnasium", env_id, args.block_sizes[0], short, long)
    for block in args.block_sizes:
        cases[f"mujoco_block{block}"] = per_step("mujoco", env_id, block, short, long)
    result = {
        "benchmark": "instructions",
        "env": env_id,
        "policy": "mlp 2x256 tanh",
        "instructions_per_policy_step": {k: round(v) for k, v in cases.items()},
        "vs_ceiling": {k: round(cases["ceiling"] / v, 3) for k, v in cases.items()},
        "command": command_line(),
        "machine": machine(),
    }
    emit(result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
