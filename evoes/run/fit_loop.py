"""``Trainer.fit``: its arguments checked before the first generation, then generations until a budget ends.

The budget, logging, checkpointing and callbacks of a ``fit`` call are each checked so that a bad
one fails before anything is trained (``prepare`` lets the CLI check a config so before it writes
a run folder, then ``run`` what it checked). The loop runs ``Trainer.step`` and, after each generation, charges the
budget, asks the callbacks (a plain function among them, as a ``FunctionCallback``) and the user's
``stop`` (a real ``bool``), logs, saves and reports. Checkpoints fall on the run's generations that
are multiples of ``checkpoint_every`` (a resumed run saves where an uninterrupted one does) and on
the last generation of the call.
"""

import inspect
import os
import sys
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from evoes.util import user_code
from evoes import checkpoint
from evoes.run import config_file, run_folder
from evoes.util import validation
from evoes.run.budget import Budget
from evoes.run.callbacks import CallbackList, as_callbacks
from evoes.outputs.loggers import ConsoleTable, as_loggers
from evoes.outputs.metrics import MetricsWriter
from evoes.run.progress import Progress
from evoes.version import __version__


@dataclass
class FitArguments:
    """A ``fit`` call's arguments, checked; ``fit_keys``: those its config keeps beside the budget."""

    budget: Budget
    progress: bool
    log_dir: object
    checkpoint_path: object
    checkpoint_every: int
    allow_pickle: bool
    callbacks: CallbackList
    stop: Callable | None
    loggers: list
    fit_keys: dict[str, Any]


def checked(
    trainer,
    generations,
    env_steps,
    seconds,
    stop,
    progress,
    log_dir,
    checkpoint_path,
    checkpoint_every,
    callback,
    allow_pickle,
    logger=None,
    verbose=0,
) -> FitArguments:
    """``fit``'s arguments for ``trainer``, checked; a checkpoint path is probed and the trainer
    encoded once, so a path that cannot be written or a trainer that cannot be saved fails now."""
    budget = _budget(trainer, generations, env_steps, seconds)
    if stop is not None and not callable(stop):
        raise TypeError(f"stop must be a callable of a history record, got {stop!r}")
    checkpoint_every = validation.positive_int("checkpoint_every", checkpoint_every)
    progress = validation.boolean("progress", progress)
    allow_pickle = validation.boolean("allow_pickle", allow_pickle)
    log_dir = validation.optional(validation.path, "log_dir", log_dir)
    if log_dir is not None:
        run_folder.check_layout(log_dir)
    checkpoint_path = validation.optional(validation.path, "checkpoint_path", checkpoint_path)
    callbacks = as_callbacks(callback)
    callbacks.check_keys(trainer)
    loggers = as_loggers(logger)
    if isinstance(verbose, bool) or not isinstance(verbose, int) or verbose not in (0, 1):
        raise ValueError(f"verbose must be 0 (quiet) or 1 (each generation's record as a table), got {verbose!r}")
    if verbose:
        loggers.append(ConsoleTable())
    if checkpoint_path is not None:
        checkpoint.check_path(checkpoint_path)
        checkpoint.encode(trainer.state_dict(), allow_pickle=allow_pickle)
    fit_keys = {
        "checkpoint_every": checkpoint_every,
        "allow_pickle": allow_pickle,
        "logger": logger,
        "verbose": verbose,
    }
    return FitArguments(
        budget, progress, log_dir, checkpoint_path, checkpoint_every, allow_pickle, callbacks, stop, loggers, fit_keys
    )


def prepare(trainer, **arguments) -> FitArguments:
    """``checked`` for ``Trainer.fit``'s keyword ``arguments`` (its defaults for the rest): what
    ``Trainer.check_fit`` checks, kept so that ``run`` goes on with it (the CLI checks a config
    before it writes a run folder, then runs what it checked, encoding the trainer once)."""
    bound = inspect.signature(trainer.fit).bind(**arguments)
    bound.apply_defaults()
    return checked(trainer, **bound.arguments)


def run(trainer, args: FitArguments) -> list[dict]:
    """Generations of ``trainer`` until ``args.budget`` runs out; the whole history."""
    args.callbacks.on_run_start(trainer)
    if args.progress:
        trainer.announce()
    trainer.budget = budget = args.budget
    run_config = config_file.fit_config(trainer, budget, args.fit_keys) if args.log_dir or args.loggers else {}
    logger = MetricsWriter(args.log_dir, trainer.history, run_config) if args.log_dir is not None else None
    config = os.path.join(args.log_dir, run_folder.CONFIG) if logger else None
    if config is not None and not os.path.exists(config):
        run_folder.write_config(
            config,
            run_config,
            f"written by Trainer.fit (evoes {__version__}): the run as a config; `evoes resume` goes on with it\n"
            f"engine {trainer.engine}: {trainer.engine_reason}",
        )
    bar = Progress(budget, args.progress)
    budget.start()
    try:
        for extra in args.loggers:
            extra.start(run_config, trainer.history)
        while budget.exhausted() is None:
            record = trainer.step()
            budget.charge(record["env_steps"])
            go_on = args.callbacks.on_generation_end(trainer, record)
            reason = (
                "callback"
                if not go_on
                else "stop"
                if args.stop is not None and stopped(args.stop, record)
                else budget.exhausted()
            )
            if reason is not None:
                budget.stopped_by = record["stopped_by"] = reason
            if logger:
                logger.write(record, trainer.last_result.bc, trainer.last_samples.component)
            for extra in args.loggers:
                extra.write(record)
            bar.advance(record)
            if args.checkpoint_path is not None and (
                trainer.generation % args.checkpoint_every == 0 or reason is not None
            ):
                trainer.save(args.checkpoint_path, allow_pickle=args.allow_pickle)
            if reason is not None:
                break
    except KeyboardInterrupt:
        trainer.close()
        bar.close()
        _interrupted(trainer, args)
        return trainer.history
    except BaseException:
        trainer.close()
        raise
    finally:
        bar.close()
        if logger:
            logger.close()
        for extra in args.loggers:
            extra.close()
    args.callbacks.on_run_end(trainer)
    return trainer.history


def _interrupted(trainer, args: FitArguments) -> None:
    """Ctrl-C: the trainer is at its last whole generation (a generation cut short is undone) and
    its budget unfinished; save it where the run checkpoints and say in one line how to go on."""
    if args.checkpoint_path is not None:
        trainer.save(args.checkpoint_path, allow_pickle=args.allow_pickle)
        path = os.fspath(args.checkpoint_path)
        how = (
            f"`evoes resume {os.fspath(args.log_dir)}`" if args.log_dir is not None else f"Trainer.load({path!r}).fit()"
        ) + f" goes on (checkpoint {path})"
    else:
        how = "trainer.fit() goes on with the rest of the budget, trainer.save(path) keeps it"
    print(f"evoes: interrupted after generation {trainer.generation}: {how}", file=sys.stderr, flush=True)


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
    answer = user_code.call("stop", stop, record, when=when)
    if not isinstance(answer, (bool, np.bool_)):
        raise TypeError(
            f"stop {user_code.describe_callable(stop)} must return True or False, got {answer!r} "
            f"({type(answer).__name__}){when}"
        )
    return bool(answer)
