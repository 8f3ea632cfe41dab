"""From what the user passes as ``env`` to what the trainer runs: an instance or a factory, and an id."""

import functools
from dataclasses import dataclass, field
from typing import Callable

import gymnasium as gym

from evoes.util import user_code
from evoes.util import validation
from evoes.envs import make_env
from evoes.envs.presets import Preset, preset_for


@dataclass
class ResolvedEnv:
    """``instance`` (evaluated in the driver's process) or ``factory`` (one env per worker);
    ``env_id`` when the env has one, the ``env_kwargs`` the factory passes to it, and its evoes
    ``preset`` if any."""

    instance: gym.Env | None
    factory: Callable[[], gym.Env] | None
    env_id: str | None
    preset: Preset | None
    env_kwargs: dict = field(default_factory=dict)

    def probe(self) -> gym.Env:
        """An env to read the spaces from; close it unless it is ``instance``."""
        return self.instance if self.instance is not None else user_code.env_from_factory(self.factory)

    def name(self, probe: gym.Env) -> str:
        return self.env_id or type(probe.unwrapped).__name__


def resolve_env(env, env_kwargs: dict | None = None) -> ResolvedEnv:
    """A Gymnasium id (evoes presets included), an env instance, a factory of envs, or a vector
    env (``one_env_of``)."""
    if isinstance(env, gym.vector.VectorEnv):
        return one_env_of(env)
    if isinstance(env, str):
        if env not in gym.registry:
            raise ValueError(
                f"unknown env id {env!r}{validation.suggestion(env, gym.registry)}; "
                f"an id must be registered with gymnasium (gymnasium.register) first"
            )
        if gym.registry[env].entry_point is None:
            raise ValueError(
                f"{env} is registered only as a vector env (vector_entry_point, for gymnasium.make_vec); "
                f"evoes steps one env per episode, its workers being the vectorisation: register an "
                f"entry_point of one env for {env}, or pass a factory of one env"
            )
        kwargs = dict(env_kwargs or {})
        return ResolvedEnv(None, functools.partial(make_env, env, **kwargs), env, preset_for(env), kwargs)
    if isinstance(env, gym.Env):
        env_id = env.spec.id if env.spec is not None else None
        return ResolvedEnv(env, None, env_id, preset_for(env_id))
    if callable(env):
        return ResolvedEnv(None, env, None, None)
    raise TypeError(f"env must be a Gymnasium id, an env instance or a factory, got {env!r}")


#: What ``gymnasium.make_vec`` adds to a vector env's spec kwargs besides the env's own.
VECTOR_KWARGS = ("num_envs", "vectorization_mode")


def one_env_of(vector: gym.vector.VectorEnv) -> ResolvedEnv:
    """The one env a vector env is a batch of: evoes runs its own envs, one per episode, on its
    workers, so of a ``gymnasium.make_vec`` env it takes the id and kwargs (the env the id string
    gives, and its engine), of a ``SyncVectorEnv`` or ``AsyncVectorEnv`` built by hand the
    factory of its first env. Refused, saying what to pass: a vector wrapper (it acts on batches,
    which evoes never steps) and a vector env with neither."""
    name = type(vector).__name__
    if isinstance(vector, gym.vector.VectorWrapper):
        raise ValueError(
            f"{name} is a vector wrapper: it acts on batches of envs, and evoes steps one env per episode "
            f"(its workers are the vectorisation), so it would not apply; pass the env id, or a factory "
            f"of one env with the single-env wrapper (gymnasium.wrappers)"
        )
    spec = vector.spec
    registered = gym.registry.get(spec.id) if spec is not None else None
    if (
        registered is not None
        and registered.entry_point is not None
        and not {"wrappers", "vector_kwargs"} & spec.kwargs.keys()
    ):
        own = {**registered.kwargs, "max_episode_steps": registered.max_episode_steps}
        kwargs = {k: v for k, v in spec.kwargs.items() if k not in VECTOR_KWARGS and (k not in own or own[k] != v)}
        return resolve_env(spec.id, kwargs)
    factories = getattr(vector, "env_fns", None)
    if factories:
        return ResolvedEnv(None, factories[0], None, None)
    raise ValueError(
        f"{name} is a vector env that evoes cannot take one env from (it has no registered id and no env_fns): "
        f"evoes steps one env per episode, its workers being the vectorisation; pass the env id, an env "
        f"instance or a factory of one env"
    )
