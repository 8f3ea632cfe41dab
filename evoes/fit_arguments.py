"""``Trainer.fit``'s arguments, checked before its first generation.

The budget, logging, checkpointing and callbacks of a ``fit`` call, each checked so that a bad one
fails before anything is trained (``Trainer.check_fit`` lets the CLI check a config so before it
writes a run folder), and the user's ``stop`` criterion, which must answer a real ``bool``.
"""

from dataclasses import dataclass
from typing import Callable

import numpy as np

from evoes import checkpoint, checks, validation
from evoes.budget import Budget
from evoes.callbacks import CallbackList, as_callbacks


@dataclass
class FitArguments:
    budget: Budget
    progress: bool
    log_dir: object
    checkpoint_path: object
    checkpoint_every: int
    allow_pickle: bool
    callbacks: CallbackList
    function: Callable | None
    stop: Callable | None


def checked(trainer, generations, env_steps, seconds, stop, progress, log_dir, checkpoint_path, checkpoint_every,
            callback, allow_pickle) -> FitArguments:
    """``fit``'s arguments for ``trainer``, checked; a checkpoint path is probed and the trainer
    encoded once, so a path that cannot be written or a trainer that cannot be saved fails now."""
    budget = _budget(trainer, generations, env_steps, seconds)
    if stop is not None and not callable(stop):
        raise TypeError(f"stop must be a callable of a history record, got {stop!r}")
    checkpoint_every = validation.positive_int("checkpoint_every", checkpoint_every)
    progress = validation.boolean("progress", progress)
    allow_pickle = validation.boolean("allow_pickle", allow_pickle)
    log_dir = validation.optional(validation.path, "log_dir", log_dir)
    checkpoint_path = validation.optional(validation.path, "checkpoint_path", checkpoint_path)
    callbacks, function = as_callbacks(callback)
    if checkpoint_path is not None:
        checkpoint.check_path(checkpoint_path)
        checkpoint.encode(trainer.state_dict(), allow_pickle=allow_pickle)
    return FitArguments(budget, progress, log_dir, checkpoint_path, checkpoint_every, allow_pickle, callbacks, function, stop)


def _budget(trainer, generations, env_steps, seconds) -> Budget:
    """The budget asked for; with none, what is left of an interrupted ``fit``'s, else the default."""
    if generations is None and env_steps is None and seconds is None:
        if trainer.budget is not None and not trainer.budget.finished:
            return trainer.budget
        generations = trainer.default_generations()
    return Budget.of(generations, env_steps, seconds)


def stopped(stop, record: dict) -> bool:
    """``stop(record)``, refused unless it is a real ``bool`` (a numpy one included)."""
    when = f" after generation {record['generation']}"
    answer = checks.call("stop", stop, record, when=when)
    if not isinstance(answer, (bool, np.bool_)):
        raise TypeError(f"stop {checks.describe_callable(stop)} must return True or False, got {answer!r} "
                        f"({type(answer).__name__}){when}")
    return bool(answer)
