"""A trainer's run as the config that would make it again: what ``config.yaml`` in a run folder holds.

Every key is filled in as the run resolved it: the strategy with all its hyperparameters, the env
and its kwargs, the policy with its constructor arguments, each ``evoes.run.run_config`` setting
(presets applied) and how it was executed. ``fit_config`` is the one writer of ``config.yaml``:
``evoes train`` writes it with the ``fit`` keys of its config, ``Trainer.fit(log_dir=)`` with those
of the call, so a run started from Python plots, resumes and reads like one started from the
command line.
"""

import dataclasses
import inspect

from evoes.run import run_config
from evoes.behaviors import BEHAVIORS
from evoes.policies import POLICIES
from evoes.strategies import STRATEGIES

#: Settings that a config spells as sections of their own (the first two), or that start a run and are not part of it.
SECTIONS = ("policy", "env_kwargs", "init_params", "init_from")
#: ``Trainer.fit``'s arguments that say where a run logs and checkpoints, or are code: a config holds the others.
COMMAND_ARGUMENTS = ("progress", "log_dir", "checkpoint_path", "callback", "stop")


def describe(trainer) -> dict:
    """``trainer``'s run as a plain config mapping (strategy, env, policy, then every setting)."""
    strategy = type(trainer.strategy)
    out = {
        "strategy": {
            "name": STRATEGIES.name_of(strategy, getattr(strategy, "name", None)) or strategy.__name__,
            **plain(trainer.strategy.hyperparameters()),
        },
        "env": {"id": trainer.env_id, "kwargs": plain(trainer.env_kwargs)},
        "policy": _policy(trainer.policy),
    }
    for field in dataclasses.fields(run_config.RunConfig):
        if field.name not in SECTIONS:
            value = getattr(trainer.config, field.name)
            named = field.name == "behavior" and not isinstance(value, str) and BEHAVIORS.name_of(value)
            out[field.name] = named or plain(value)
    resolved = {"workers": trainer.workers, "backend": trainer.backend_name, "engine": trainer.engine}
    for field in dataclasses.fields(run_config.Execution):
        value = resolved.get(field.name, getattr(trainer.execution, field.name))
        out[field.name] = plain(value) if is_plain(value) else None
    return out


def fit_config(trainer, budget, fit: dict, given: dict | None = None) -> dict:
    """The run's config, as ``config.yaml`` holds it (``evoes train`` and ``fit(log_dir=)`` both
    write this): ``describe(trainer)``, the settings that start a run (``init_params``,
    ``init_from``), then the ``fit`` keys of a run with ``budget``, its generations as the total the
    run goes to (as ``evoes resume`` reads them), and ``fit``'s others (``checkpoint_every``,
    ``allow_pickle``, ``logger``, ``verbose``; one that is not YAML data as ``None``). A top-level
    key that ``given`` (the user's config) gives keeps its value there."""
    out = describe(trainer)
    for name in run_config.parameters():
        if name not in out and name not in SECTIONS[:2]:
            out[name] = None
    out["generations"] = None if budget.generations is None else trainer.generation + budget.generations
    out["env_steps"], out["seconds"] = budget.env_steps, budget.seconds
    for key, value in fit.items():
        out[key] = plain(value) if is_plain(value) else None
    for key, value in (given or {}).items():
        if key in out and key not in ("strategy", "env", "policy"):
            out[key] = plain(value)
    return out


def _policy(policy):
    """The policy's registered name, with its constructor arguments where they are not its defaults."""
    name = POLICIES.name_of(type(policy)) or type(policy).__name__
    arguments = plain(policy.arguments())
    parameters = inspect.signature(type(policy)).parameters
    defaults = {k: plain(parameters[k].default) for k in arguments if k in parameters}
    return name if arguments == defaults else {"name": name, **arguments}


def is_plain(value) -> bool:
    """Whether ``value`` is YAML data as it is: numbers, strings, booleans, None, lists and str-keyed dicts of them."""
    if isinstance(value, (list, tuple)):
        return all(is_plain(v) for v in value)
    if isinstance(value, dict):
        return all(isinstance(k, str) and is_plain(v) for k, v in value.items())
    return value is None or isinstance(value, (bool, int, float, str))


def plain(value):
    """``value`` as YAML data: tuples as lists, numpy scalars as numbers, a callable by its name."""
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if hasattr(value, "item") and callable(value.item):
        return value.item()
    if callable(value):
        return getattr(value, "__name__", repr(value))
    return value
