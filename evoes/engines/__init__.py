"""Engines: how one block of episodes is stepped. Backends decide where blocks run.

``gymnasium`` steps any env through its own ``env.step``; ``mujoco`` steps gymnasium's MuJoCo
locomotion envs (HalfCheetah, Ant, Hopper, Walker2d v5, so the evoes presets too) as one
``mujoco.batch.Batch``, with the same observations, rewards and terminations. ``"auto"`` picks
``mujoco`` for an env id it supports and ``gymnasium`` for everything else. ``execution_plan``
decides, once per resolved env, its engine, its block size and whether it runs in the driver's
process (an env instance).

Both run the one loop of ``Engine.run`` (``base``) over a batch of envs (``batch``): a
``GymnasiumBatchEnv`` of env instances, or a ``MujocoBatchEnv`` of simulations (``mujoco_batch_env``,
with the tasks' observations and rewards in ``locomotion``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import gymnasium as gym

from evoes.util import validation
from evoes.engines.base import Engine, StateMoments
from evoes.engines.batch import GymnasiumBatchEnv, RowError
from evoes.engines.gymnasium_engine import GymnasiumEngine
from evoes.engines.locomotion import LocomotionTask, same_model, supported_class, task_for, unsupported_reason
from evoes.engines.mujoco_batch_env import MujocoBatchEnv, SimulationView
from evoes.engines.mujoco_engine import MujocoEngine
from evoes.rollouts.messages import ExecutionPlan, WorkerSpec, default_block_size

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


def execution_plan(
    resolved: ResolvedEnv,
    probe: gym.Env,
    engine: str = "auto",
    block_size: int | None = None,
    population_size: int | None = None,
) -> ExecutionPlan:
    """How ``resolved``'s env (``probe`` is one of it) is executed: on ``choose_engine``'s engine,
    in blocks of ``block_size`` (None: ``default_block_size(population_size)``), with the reason
    for the engine. An env instance is one object in the driver's process: it runs there, in
    blocks of one, on the gymnasium engine (``rebuilt`` first turns one that ``gymnasium.make``
    makes again into its id)."""
    instance = resolved.instance is not None
    engine = check_engine("engine", engine)
    chosen, reason, hint = _choice(engine, probe, resolved.env_id, instance)
    if instance:
        return ExecutionPlan(chosen, 1, [resolved.instance], reason + hint, bool(hint))
    return ExecutionPlan(chosen, block_size or default_block_size(population_size), None, reason + hint, bool(hint))


@dataclass(frozen=True)
class PlannedEnv:
    """What evaluating ``resolved``'s env on its own needs: its ``name``, its ``plan`` and a
    ``factory`` of its envs (an instance's: the one env it is)."""

    name: str
    plan: ExecutionPlan
    factory: Callable[[], gym.Env]


def planned(
    resolved: ResolvedEnv,
    engine: str = "auto",
    block_size: int | None = None,
    population_size: int | None = None,
    check: Callable[[gym.Env, str], None] | None = None,
) -> PlannedEnv:
    """``resolved``'s env probed once (``check(probe, name)`` first refuses one the caller cannot
    use) and planned as ``execution_plan`` plans it; the probe is closed unless it is the instance."""
    probe = resolved.probe()
    try:
        name = resolved.name(probe)
        if check is not None:
            check(probe, name)
        plan = execution_plan(resolved, probe, engine, block_size, population_size)
    finally:
        if resolved.instance is None:
            probe.close()
    factory = resolved.factory
    if factory is None:
        instance = resolved.instance
        factory = lambda: instance  # noqa: E731 - the only env an instance gives
    return PlannedEnv(name, plan, factory)


def choose_engine(engine: str, probe: gym.Env, env_id: str | None, instance: bool = False, why: bool = False):
    """The engine of ``execution_plan``: ``engine`` itself, or for ``"auto"`` mujoco where the
    mujoco engine reproduces the env (an id's or a factory's), else gymnasium; with ``why``, also
    the reason. ``ValueError`` if ``"mujoco"`` cannot reproduce the env, saying why;
    ``TypeError``/``ValueError`` naming an env argument (such as ``forward_reward_weight``) that
    mujoco's task of the env cannot compute with."""
    engine = check_engine("engine", engine)
    chosen, reason, hint = _choice(engine, probe, env_id, instance)
    return (chosen, reason + hint) if why else chosen


def _choice(engine: str, probe: gym.Env, env_id: str | None, instance: bool) -> tuple[str, str, str]:
    """(engine, why, what to pass for the faster mujoco engine where it is one of its envs, or "")."""
    if engine == "gymnasium":
        return engine, "engine='gymnasium' was asked for", ""
    if instance:
        if engine == "mujoco":
            raise ValueError(
                "engine='mujoco' builds its own simulations from an env id or factory; "
                "an env instance is evaluated with engine='gymnasium'"
            )
        if not supported_class(probe):
            return "gymnasium", "an env instance runs in this process on the gymnasium engine", ""
        why = not_rebuilt(probe) or "it has no id"
        hint = (
            _faster(probe, env_id)
            if unsupported_reason(probe) is not None
            else "; a factory that makes it gets the mujoco engine"
        )
        return "gymnasium", f"an env instance that the mujoco engine cannot rebuild ({why}) runs in this process", hint
    reason = unsupported_reason(probe)
    if reason is None:
        task_for(probe)  # refuses, naming it, an env argument the task cannot compute with
        what = env_id or "the factory's env"
        return (
            "mujoco",
            "engine='mujoco' was asked for" if engine == "mujoco" else f"the mujoco engine reproduces {what} exactly",
            "",
        )
    if engine == "mujoco":
        raise ValueError(f"engine='mujoco' cannot run {env_id or 'this env'}: {reason}; use engine='gymnasium'")
    return "gymnasium", f"the mujoco engine cannot run it: {reason}", _faster(probe, env_id)


def _faster(probe: gym.Env, env_id: str | None) -> str:
    """What to pass for the mujoco engine, where the env is one of its tasks' classes."""
    spec = probe.unwrapped.spec
    name = env_id or (spec.id if spec is not None else None)
    if not supported_class(probe) or name is None:
        return ""
    kept = {k: v for k, v in (spec.kwargs if spec is not None else {}).items() if k != "render_mode"}
    kwargs = f" with env_kwargs={kept!r}" if kept else ""
    return (
        f"; the mujoco engine runs {type(probe.unwrapped).__name__} 1.3-1.9x faster: "
        f"pass the id {name!r}{kwargs}, unwrapped, instead"
    )


def not_rebuilt(env: gym.Env) -> str | None:
    """Why ``gymnasium.make(spec.id, **spec.kwargs)`` does not make ``env`` again for the mujoco
    engine, or None where it does."""
    if env.spec is None:
        return "it has no id"
    reason = unsupported_reason(env)
    if reason is not None:
        return reason
    try:
        fresh = gym.make(env.spec.id, **env.spec.kwargs)
    except Exception as error:
        return f"gymnasium.make({env.spec.id!r}) fails: {error}"
    try:
        if unsupported_reason(fresh) is not None or not same_model(env.unwrapped.model, fresh.unwrapped.model):
            return f"its model differs from the one gymnasium.make({env.spec.id!r}) builds"
        if fresh.spec.max_episode_steps != env.spec.max_episode_steps:
            return (
                f"its max_episode_steps {env.spec.max_episode_steps} is not its id's {fresh.spec.max_episode_steps}: "
                f"pass horizon= instead"
            )
    finally:
        fresh.close()
    return None


def rebuilt(resolved: ResolvedEnv, engine: str) -> ResolvedEnv:
    """An env instance that ``gymnasium.make(spec.id, **spec.kwargs)`` makes again, as that id's
    factory, so that it runs as the id would (the mujoco engine, on workers); others as they are."""
    env = resolved.instance
    if env is None or engine == "gymnasium" or not supported_class(env) or not_rebuilt(env) is not None:
        return resolved
    kwargs = dict(env.spec.kwargs)
    return type(resolved)(
        None, functools.partial(gym.make, env.spec.id, **kwargs), env.spec.id, resolved.preset, kwargs
    )


__all__ = [
    "Engine",
    "GymnasiumBatchEnv",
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
    "PlannedEnv",
    "planned",
    "task_for",
    "unsupported_reason",
]
