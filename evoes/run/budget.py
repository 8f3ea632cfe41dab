"""How long ``Trainer.fit`` trains: generations, env steps, wall time, a user's criterion.

A budget counts from the ``fit`` call that sets it and is saved with the checkpoint along with
what has been spent, so a trainer loaded from a checkpoint written during that call finishes it
with ``fit()``. It is checked after each generation: a run can pass its env-step or time budget
by up to one generation.
"""

import time
from dataclasses import asdict, dataclass, field

from evoes.util import validation

#: Wall time, in seconds (a module attribute so tests can drive it).
clock = time.perf_counter

LIMITS = ("generations", "env_steps", "seconds")


def _env_steps(value) -> int:
    """A positive whole number of env steps; a float such as ``1e6`` is accepted if whole."""
    steps = validation.finite_positive("env_steps", value)
    if steps != int(steps):
        raise ValueError(f"env_steps must be a whole number, got {value!r}")
    return int(steps)


@dataclass
class Budget:
    """Limits (``None``: no limit) and what has been spent against them."""

    generations: int | None = None
    env_steps: int | None = None
    seconds: float | None = None
    spent_generations: int = 0
    spent_env_steps: int = 0
    spent_seconds: float = 0.0
    stopped_by: str | None = None
    _origin: float | None = field(default=None, repr=False, compare=False)

    @classmethod
    def of(cls, generations=None, env_steps=None, seconds=None) -> "Budget":
        """A checked budget; ``generations`` must be an int, ``env_steps`` a whole number."""
        return cls(
            generations=validation.optional(validation.positive_int, "generations", generations),
            env_steps=None if env_steps is None else _env_steps(env_steps),
            seconds=validation.optional(validation.finite_positive, "seconds", seconds),
        )

    @property
    def finished(self) -> bool:
        return self.stopped_by is not None

    def start(self) -> None:
        """Start (or go on) counting wall time: seconds already spent stay spent."""
        self._origin = clock() - self.spent_seconds

    def charge(self, env_steps: int) -> None:
        """One more generation of ``env_steps``; the wall time since ``start`` (saves, logs and
        callbacks included)."""
        self.spent_generations += 1
        self.spent_env_steps += int(env_steps)
        if self._origin is not None:
            self.spent_seconds = clock() - self._origin

    def spent(self) -> dict:
        """What has been spent against each limit, by the limit's name."""
        return {"generations": self.spent_generations, "env_steps": self.spent_env_steps, "seconds": self.spent_seconds}

    def exhausted(self) -> str | None:
        """The first limit reached, if any."""
        spent = self.spent()
        return next(
            (name for name in LIMITS if getattr(self, name) is not None and spent[name] >= getattr(self, name)), None
        )

    def nearest(self) -> str | None:
        """The limit with the largest share spent (the first of equals): the one likely to end the run."""
        spent, limits = self.spent(), [name for name in LIMITS if getattr(self, name) is not None]
        return max(limits, key=lambda name: spent[name] / getattr(self, name), default=None)

    def remaining_generations(self) -> int | None:
        return None if self.generations is None else max(self.generations - self.spent_generations, 0)

    def state_dict(self) -> dict:
        return {k: v for k, v in asdict(self).items() if not k.startswith("_")}

    @classmethod
    def from_state(cls, state: dict) -> "Budget":
        unknown = set(state) - {f for f in cls.__dataclass_fields__ if not f.startswith("_")}
        if unknown:
            raise ValueError(f"unknown budget fields {sorted(unknown)}")
        return cls(**state)
