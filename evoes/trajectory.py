"""Per-step records of an episode, kept only for the behaviours that ask for them.

A behaviour that is a function of the whole episode (the farthest x reached, the time spent in a
region, a sequence of contacts) declares what it reads with ``@trajectory(...)``; engines then
record exactly that for every rollout (the declarations of the behaviour and the fitness joined)
and hand it over as ``Episode.trajectory``. A run whose behaviours declare nothing records nothing.
"""

from dataclasses import dataclass, field

import numpy as np

from evoes import validation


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
    """One episode step by step: ``observation`` (length + 1, k), from the reset's to the last
    step's, of the entries ``needs.observation`` names, in that order; ``reward`` (length,);
    ``info[key]`` (length,) from each step's info."""

    needs: Needs
    observation: np.ndarray | None = None
    reward: np.ndarray | None = None
    info: dict = field(default_factory=dict)

    def observed(self, index: int) -> np.ndarray:
        """The recorded observation entry ``index`` of the flat observation, at every step."""
        if index not in self.needs.observation:
            raise KeyError(f"observation entry {index} was not recorded (recorded: {list(self.needs.observation)}); "
                           f"declare it with @trajectory(observation=...)")
        return self.observation[:, self.needs.observation.index(index)]


@validation.keyword_hints
def trajectory(*, observation=(), info=(), reward: bool = False):
    """Declare what a behaviour (or fitness) reads of its episode's steps::

        @trajectory(info=("x_position",))
        def max_x(episode):
            return np.array([episode.trajectory.info["x_position"].max()])
    """
    if isinstance(info, str):
        info = (info,)
    needs = Needs(
        tuple(validation.non_negative_int("observation index", i) for i in observation),
        tuple(validation.text("info key", key) for key in info),
        validation.boolean("reward", reward),
    )

    def declare(fn):
        fn.trajectory_needs = needs
        return fn

    return declare


def needs_of(*fns) -> Needs:
    """What the callables ``fns`` declared, joined."""
    needs = Needs()
    for fn in fns:
        needs = needs | getattr(fn, "trajectory_needs", Needs())
    return needs


class MissingInfo(KeyError):
    """Row ``row``'s step info lacks a key a behaviour asked for."""

    def __init__(self, row: int, key: str, info: dict):
        super().__init__(f"a behaviour asks for info key {key!r}, which the env's info lacks (it has {sorted(info)})")
        self.row, self.key = row, key

    def __str__(self) -> str:
        return self.args[0]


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
            {key: np.asarray(values, dtype=np.float64) for key, values in self.infos[k].items()},
        )
