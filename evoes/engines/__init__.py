"""Engines: how one block of episodes is stepped. Backends decide where blocks run.

``gymnasium`` steps any env through its own ``env.step``; ``mujoco`` steps gymnasium's MuJoCo
locomotion envs (HalfCheetah, Ant, Hopper, Walker2d v5, so the evoes presets too) as one
``mujoco.batch.Batch``, with the same observations, rewards and terminations. ``"auto"`` picks
``mujoco`` for an env id it supports and ``gymnasium`` for everything else. ``execution_plan``
decides, once per resolved env, its engine, its block size and whether it runs in the driver's
process (an env instance).

Both run the one loop of ``Engine.run`` (``base``) over a batch of envs (``batch``): a
``GymnasiumBatch`` of env instances, or a ``MujocoBatchEnv`` of simulations (``mujoco_batch_env``,
with the tasks' observations and rewards in ``locomotion``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import gymnasium as gym

from evoes import validation
from evoes.engines.base import Engine, StateMoments
from evoes.engines.batch import GymnasiumBatch, RowError
from evoes.engines.gymnasium_engine import GymnasiumEngine
from evoes.engines.locomotion import LocomotionTask, task_for, unsupported_reason
from evoes.engines.mujoco_batch_env import MujocoBatchEnv, SimulationView
from evoes.engines.mujoco_engine import MujocoEngine
from evoes.evaluation import ExecutionPlan, WorkerSpec, default_block_size

if TYPE_CHECKING:
    from evoes.envs.resolve import ResolvedEnv

ENGINES = {"gymnasium": GymnasiumEngine, "mujoco": MujocoEngine}
CHOICES = ("auto", *ENGINES)


def make_engine(spec: WorkerSpec, envs: list | None = None) -> Engine:
    """The engine ``spec.engine`` names; env instances are only for the gymnasium engine."""
    if spec.engine not in ENGINES:
        raise ValueError(f"unknown engine {spec.engine!r}; choose from {sorted(ENGINES)}")
    if spec.engine == "gymnasium":
        return GymnasiumEngine(spec, envs)
    if envs:
        raise ValueError("the mujoco engine builds its own simulations: pass an env id or factory, not env instances")
    return MujocoEngine(spec, nthread=spec.engine_threads)


def check_engine(name: str, value) -> str:
    """One of ``CHOICES``: ``TypeError`` for a value that is not a string, ``ValueError`` for an unknown name."""
    return validation.one_of(name, value, CHOICES)


def execution_plan(resolved: ResolvedEnv, probe: gym.Env, engine: str = "auto", block_size: int | None = None,
                   population_size: int | None = None) -> ExecutionPlan:
    """How ``resolved``'s env (``probe`` is one of it) is executed: on ``choose_engine``'s engine,
    in blocks of ``block_size`` (None: ``default_block_size(population_size)``). An env instance
    is one object in the driver's process: it runs there, in blocks of one, on the gymnasium engine."""
    instance = resolved.instance is not None
    engine = choose_engine(engine, probe, resolved.env_id, instance=instance)
    if instance:
        return ExecutionPlan(engine, 1, [resolved.instance])
    return ExecutionPlan(engine, block_size or default_block_size(population_size))


def choose_engine(engine: str, probe: gym.Env, env_id: str | None, instance: bool = False) -> str:
    """The engine of ``execution_plan``: ``engine`` itself, or for ``"auto"`` mujoco where the env
    comes from an id the mujoco engine supports; gymnasium for an env ``instance``. ``ValueError``
    if ``"mujoco"`` cannot reproduce the env, saying why; ``TypeError``/``ValueError`` naming an
    env argument (such as ``forward_reward_weight``) that mujoco's task of the env cannot compute with."""
    engine = check_engine("engine", engine)
    if engine == "gymnasium":
        return engine
    if instance:
        if engine == "mujoco":
            raise ValueError("engine='mujoco' builds its own simulations from an env id or factory; "
                             "an env instance is evaluated with engine='gymnasium'")
        return "gymnasium"
    if engine == "auto" and env_id is None:
        return "gymnasium"
    reason = unsupported_reason(probe)
    if reason is None:
        task_for(probe)  # refuses, naming it, an env argument the task cannot compute with
        return "mujoco"
    if engine == "mujoco":
        raise ValueError(f"engine='mujoco' cannot run {env_id or 'this env'}: {reason}; use engine='gymnasium'")
    return "gymnasium"


__all__ = [
    "Engine",
    "GymnasiumBatch",
    "GymnasiumEngine",
    "MujocoEngine",
    "MujocoBatchEnv",
    "RowError",
    "SimulationView",
    "LocomotionTask",
    "StateMoments",
    "ENGINES",
    "CHOICES",
    "make_engine",
    "check_engine",
    "choose_engine",
    "execution_plan",
    "task_for",
    "unsupported_reason",
]
