"""Per-step records of an episode, kept only for the behaviours that ask for them.

A behaviour that is a function of the whole episode (the farthest x reached, the time spent in a
region, a sequence of contacts) declares what it reads with ``@trajectory(...)``; engines then
record exactly that for every rollout (the declarations of the behaviour and the fitness joined)
and hand it over as ``Episode.trajectory``. A run whose behaviours declare nothing records nothing.
"""

import numbers
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from evoes.util import validation


@dataclass(frozen=True)
class Needs:
    """What to record each step: observation entries (indices of the flat observation), info
    keys, and the reward."""

    observation: tuple[int, ...] = ()
    info: tuple[str, ...] = ()
    reward: bool = False

    def __or__(self, other: "Needs") -> "Needs":
        return Needs(
            tuple(sorted(set(self.observation) | set(other.observation))),
            tuple(sorted(set(self.info) | set(other.info))),
            self.reward or other.reward,
        )

    def __bool__(self) -> bool:
        return bool(self.observation or self.info or self.reward)


@dataclass
class Trajectory:
    """One episode step by step, as ``Episode.trajectory`` holds it.

    Attributes:
        needs: what was recorded (the behaviours' and the fitness's declarations joined).
        observation: (length + 1, k) the entries ``needs.observation`` names, in that order, from
            the reset's observation to the last step's; None where none were declared.
        reward: (length,) each step's reward; None where it was not declared.
        info: ``info[key]`` (length,) from each step's info, for each declared key.
    """

    needs: Needs
    observation: np.ndarray | None = None
    reward: np.ndarray | None = None
    info: dict = field(default_factory=dict)

    def observed(self, index: int) -> np.ndarray:
        """The recorded observation entry ``index`` of the flat observation, at every step.

        Raises:
            KeyError: entry ``index`` was not declared, so not recorded.
        """
        if index not in self.needs.observation:
            raise KeyError(
                f"observation entry {index} was not recorded (recorded: {list(self.needs.observation)}); "
                f"declare it with @trajectory(observation=...)"
            )
        return self.observation[:, self.needs.observation.index(index)]


@validation.keyword_hints
def trajectory(
    *, observation: int | Sequence[int] = (), info: str | Sequence[str] = (), reward: bool = False
) -> Callable[[Callable], Callable]:
    """Declare what a behaviour (or fitness) reads of its episode's steps::

        @trajectory(info=("x_position",))
        def max_x(episode):
            return np.array([episode.trajectory.info["x_position"].max()])

    Args:
        observation: an index, or indices, of the flat observation to record each step.
        info: a key, or keys, of the step's info to record (their values must be real numbers).
        reward: record each step's reward.

    Returns:
        A decorator that marks the function with what it reads and returns it unchanged.

    Raises:
        TypeError: ``observation`` is not an int or a sequence of them, ``info`` not a str or a
            sequence of them, or ``reward`` not a bool.
        ValueError: an observation index is negative or an info key empty.
    """
    if isinstance(info, str):
        info = (info,)
    if isinstance(observation, numbers.Integral) and not isinstance(observation, (bool, np.bool_)):
        observation = (observation,)
    for name, value, what in (
        ("observation", observation, "an observation index (an int)"),
        ("info", info, "an info key (a str)"),
    ):
        if not (isinstance(value, Sequence) or (isinstance(value, np.ndarray) and value.ndim == 1)) or isinstance(
            value, (str, bytes)
        ):
            raise TypeError(
                f"trajectory({name}=...) must be {what} or a list or tuple of them, got {value!r} ({type(value).__name__})"
            )
    needs = Needs(
        validation.sequence("trajectory observation", observation, validation.non_negative_int),
        validation.sequence("trajectory info", info, _info_key),
        validation.boolean("trajectory reward", reward),
    )

    def declare(fn):
        fn.trajectory_needs = needs
        return fn

    return declare


def _info_key(name: str, key) -> str:
    if not validation.text(name, key):
        raise ValueError(f"{name} must be a non-empty info key, got ''")
    return key


def needs_of(*fns) -> Needs:
    """What the callables ``fns`` declared, joined."""
    needs = Needs()
    for fn in fns:
        needs = needs | getattr(fn, "trajectory_needs", Needs())
    return needs


def check_declarations(fns: dict, obs_dim: int, env: str) -> None:
    """Refuse, before any rollout, a behaviour (or fitness) of ``fns`` (kind and name → function)
    whose declared observation entries lie past the ``obs_dim`` entries of ``env``'s observations."""
    for (kind, name), fn in fns.items():
        needs = getattr(fn, "trajectory_needs", Needs())
        bad = [i for i in needs.observation if i >= obs_dim]
        if bad:
            raise ValueError(
                f"{kind} {name!r} declares observation entries {bad}, but env {env}'s observations have "
                f"{obs_dim} entries (0 to {obs_dim - 1}): fix its @trajectory(observation=...)"
            )


class MissingInfo(KeyError):
    """Row ``row``'s step info lacks a key a behaviour asked for."""

    def __init__(self, row: int, key: str, info: dict):
        super().__init__(f"a behaviour asks for info key {key!r}, which the env's info lacks (it has {sorted(info)})")
        self.row, self.key = row, key

    def __str__(self) -> str:
        return self.args[0]


class BadInfo(ValueError):
    """Row ``row``'s info held, under a key a behaviour asked for, what is not a real number
    (or an array of them, of one shape at every step)."""

    def __init__(self, row: int, key: str, step: int, value, reason: str):
        text = repr(value) if len(repr(value)) <= 60 else repr(value)[:57] + "..."
        super().__init__(
            f"returned info[{key!r}] = {text} ({type(value).__name__}) in step {step}, {reason}; a behaviour "
            f"declared it with @trajectory(info=...), which records numbers"
        )
        self.row = row

    def __str__(self) -> str:
        return self.args[0]


def _numbers(values: list, key: str, row: int) -> np.ndarray:
    """A recorded info key's values, one per step, as a float64 array; ``BadInfo`` at the first
    step whose value is not a real number or not of the first step's shape."""
    try:
        array = np.asarray(values)
    except (TypeError, ValueError):
        array = None
    if array is not None and array.dtype.kind in "biuf":
        return array.astype(np.float64, copy=False)
    shape = None
    for step, value in enumerate(values):
        try:
            item = np.asarray(value)
        except (TypeError, ValueError):
            raise BadInfo(row, key, step, value, "not a number") from None
        if item.dtype.kind not in "biuf":
            raise BadInfo(row, key, step, value, "not a real number")
        if shape is not None and item.shape != shape:
            raise BadInfo(row, key, step, value, f"of shape {item.shape}, where earlier steps' were {shape}")
        shape = item.shape
    raise BadInfo(row, key, 0, values[0] if values else None, "not a real number")


class Recorder:
    """Records a block's rollouts per step for ``needs``; a no-op when nothing is needed."""

    def __init__(self, needs: Needs, rows: int, obs_dim: int):
        self.needs = needs
        bad = [i for i in needs.observation if i >= obs_dim]
        if bad:
            raise ValueError(f"a behaviour asks for observation entries {bad}, but observations have {obs_dim} entries")
        self.index = np.asarray(needs.observation, dtype=np.int64)
        self.observations = [[] for _ in range(rows)]
        self.rewards = [[] for _ in range(rows)]
        self.infos = [{key: [] for key in needs.info} for _ in range(rows)]

    def start(self, obs: np.ndarray) -> None:
        """The reset observations of every row."""
        if len(self.index):
            for k in range(len(obs)):
                self.observations[k].append(obs[k, self.index])

    def step(self, rows, obs: np.ndarray, reward, info_of) -> None:
        """One step of ``rows``: their observations ``obs[rows]``, rewards ``reward[j]`` (one per
        row, in order) and ``info_of(j)``, the j-th row's info (called only if info is needed)."""
        needs = self.needs
        for j, k in enumerate(rows):
            if len(self.index):
                self.observations[k].append(obs[k, self.index])
            if needs.reward:
                self.rewards[k].append(float(reward[j]))
            if needs.info:
                info = info_of(j)
                for key in needs.info:
                    if key not in info:
                        raise MissingInfo(int(k), key, info)
                    self.infos[k][key].append(info[key])

    def trajectory(self, k: int) -> Trajectory | None:
        if not self.needs:
            return None
        needs = self.needs
        return Trajectory(
            needs,
            np.array(self.observations[k], dtype=np.float32).reshape(-1, len(self.index)) if len(self.index) else None,
            np.array(self.rewards[k], dtype=np.float64) if needs.reward else None,
            {key: _numbers(values, key, k) for key, values in self.infos[k].items()},
        )
