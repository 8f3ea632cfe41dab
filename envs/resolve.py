"""From what the user passes as ``env`` to what the trainer runs: an instance or a factory, and an id."""

import functools
from dataclasses import dataclass
from typing import Callable

import gymnasium as gym

from evoes import result_checks, validation
from evoes.envs import make_env
from evoes.envs.presets import Preset, preset_for


@dataclass
class ResolvedEnv:
    """``instance`` (evaluated in the driver's process) or ``factory`` (one env per worker);
    ``env_id`` when the env has one, and its evoes ``preset`` if any."""

    instance: gym.Env | None
    factory: Callable[[], gym.Env] | None
    env_id: str | None
    preset: Preset | None

    def probe(self) -> gym.Env:
        """An env to read the spaces from; close it unless it is ``instance``."""
        return self.instance if self.instance is not None else result_checks.env_from_factory(self.factory)

    def name(self, probe: gym.Env) -> str:
        return self.env_id or type(probe.unwrapped).__name__


def resolve_env(env, env_kwargs: dict | None = None) -> ResolvedEnv:
    """A Gymnasium id (evoes presets included), an env instance or a factory of envs."""
    if isinstance(env, str):
        if env not in gym.registry:
            raise ValueError(f"unknown env id {env!r}{validation.suggestion(env, gym.registry)}; "
                             f"an id must be registered with gymnasium (gymnasium.register) first")
        return ResolvedEnv(None, functools.partial(make_env, env, **dict(env_kwargs or {})), env, preset_for(env))
    if isinstance(env, gym.Env):
        env_id = env.spec.id if env.spec is not None else None
        return ResolvedEnv(env, None, env_id, preset_for(env_id))
    if callable(env):
        return ResolvedEnv(None, env, None, None)
    raise TypeError(f"env must be a Gymnasium id, an env instance or a factory, got {env!r}")
