"""Behaviour characteristics (BCs): ``episode → 1-D float array`` of fixed length, by name.

Names resolve through the ``evoes.behaviors`` entry-point group (the package registers its
built-ins there); ``register_behavior`` adds one from code.
"""

from typing import Callable

import numpy as np

from evoes.rollouts.episode import Episode
from evoes.util.registry import Registry

BEHAVIORS = Registry("evoes.behaviors", "behaviour")


def register_behavior(
    name: str, fn: Callable[[Episode], np.ndarray], *, overwrite: bool = False
) -> Callable[[Episode], np.ndarray]:
    """Register a behaviour by name, for ``Trainer(behavior=name)``, ``fitness=name`` and checkpoints.

    Args:
        name: a non-empty string.
        fn: ``fn(episode)`` returns the BC, a 1-D float array of the same length every episode.
        overwrite: replace a behaviour already registered as ``name``.

    Returns:
        ``fn``.

    Raises:
        TypeError: ``fn`` is not callable, or ``name`` is not a string.
        ValueError: ``name`` is empty, or already registered and ``overwrite`` is False.
    """
    if not callable(fn):
        raise TypeError(f"behaviour {name!r} must be callable, got {fn!r}")
    return BEHAVIORS.register(name, fn, overwrite=overwrite)


def get_behavior(name_or_fn: str | Callable) -> Callable[[Episode], np.ndarray]:
    """The extractor for a registered name, or the callable itself."""
    if callable(name_or_fn):
        return name_or_fn
    if isinstance(name_or_fn, str):
        return BEHAVIORS.get(name_or_fn)
    raise TypeError(f"a behaviour is a registered name or a callable of an episode, got {name_or_fn!r}")


def width(fn: Callable, obs_dim: int) -> int | None:
    """How many values the behaviour ``fn`` returns, where that is known before a rollout: the
    observation's size for ``final_obs``, else the ``width`` a function declares (the built-ins do)."""
    from evoes.behaviors.builtin import final_obs

    if fn is final_obs:
        return obs_dim
    declared = getattr(fn, "width", None)
    return declared if isinstance(declared, int) and not isinstance(declared, bool) and declared > 0 else None


__all__ = ["Episode", "BEHAVIORS", "register_behavior", "get_behavior", "width"]
