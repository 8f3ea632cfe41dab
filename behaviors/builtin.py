"""Built-in behaviour characteristics: functions of a finished episode."""

from collections.abc import Callable

import numpy as np

from evoes.rollouts.episode import Episode
from evoes.rollouts.trajectory import trajectory


def _width(n: int):
    """Declare that a behaviour returns ``n`` values, so that a record key such as ``bc_max/2`` can
    be checked before the first rollout (``evoes.behaviors.width``)."""

    def declare(fn):
        fn.width = n
        return fn

    return declare


def _position(episode: Episode, axis: int, key: str) -> float:
    if key in episode.info:
        return float(episode.info[key])
    data = getattr(episode.env, "data", None)
    if data is None:
        raise ValueError(f"cannot read {key}: the env's info has no {key!r} and the env has no MuJoCo data")
    return float(data.qpos[axis])


def final_obs(episode: Episode) -> np.ndarray:
    """The last observation, flattened."""
    return np.asarray(episode.observation, dtype=np.float64).ravel()


@_width(1)
def final_x(episode: Episode) -> np.ndarray:
    """The final x position (info ``x_position``, else MuJoCo ``qpos[0]``): HalfCheetah's BC."""
    return np.array([_position(episode, 0, "x_position")])


@_width(1)
def backward_x(episode: Episode) -> np.ndarray:
    """Minus the final x: the fitness of running backwards (HalfCheetah's -x adaptation task)."""
    return -final_x(episode)


@_width(2)
def final_xy(episode: Episode) -> np.ndarray:
    """The final (x, y) position: Ant's and the mazes' BC."""
    return np.array([_position(episode, 0, "x_position"), _position(episode, 1, "y_position")])


@trajectory(info=("x_position",))
@_width(1)
def max_x(episode: Episode) -> np.ndarray:
    """The farthest x reached at any step (info ``x_position``): a BC of the whole episode."""
    return np.array([episode.trajectory.info["x_position"].max()])


@trajectory(info=("x_position", "y_position"))
@_width(2)
def mean_xy(episode: Episode) -> np.ndarray:
    """The (x, y) position averaged over the episode's steps: where it spent its time."""
    info = episode.trajectory.info
    return np.array([info["x_position"].mean(), info["y_position"].mean()])


@_width(1)
def episode_return(episode: Episode) -> np.ndarray:
    """The undiscounted sum of rewards."""
    return np.array([episode.total_return], dtype=np.float64)


#: What each dimension of a built-in behaviour is, for plots' axes and legends; a behaviour of your
#: own may carry the same as a ``dimensions`` attribute (a tuple of names).
DIMENSIONS = {
    "final_x": ("final x",),
    "backward_x": ("-final x",),
    "final_xy": ("final x", "final y"),
    "max_x": ("max x",),
    "mean_xy": ("mean x", "mean y"),
    "episode_return": ("return",),
}


def dimension_names(behavior: str | Callable, width: int) -> list[str]:
    """Names of the ``width`` dimensions of ``behavior`` (a registered name or a function): its
    declared ``dimensions``, the built-ins' above, ``obs[j]`` for ``final_obs`` (observation
    indices, not positions), else ``NAME[j]``.

    Args:
        behavior: a registered behaviour name or a behaviour function.
        width: how many values the behaviour returns.

    Returns:
        One name per dimension, ``width`` of them.
    """
    name = behavior if isinstance(behavior, str) else getattr(behavior, "__name__", None) or "BC"
    declared = getattr(behavior, "dimensions", None) if not isinstance(behavior, str) else None
    if declared is None and isinstance(behavior, str):
        from evoes.behaviors import BEHAVIORS

        function = BEHAVIORS.get(behavior) if behavior in BEHAVIORS else None
        declared = getattr(function, "dimensions", None)
    names = (
        declared
        or DIMENSIONS.get(name)
        or (
            tuple(f"obs[{j}]" for j in range(width))
            if name == "final_obs"
            else tuple(f"{name}[{j}]" for j in range(width))
        )
    )
    names = list(names)[:width]
    return names + [f"{name}[{j}]" for j in range(len(names), width)]
