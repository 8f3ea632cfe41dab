"""Objects by registered name and constructor arguments: how a checkpoint names a strategy, a
policy or a behaviour, so that loading rebuilds them from the registries instead of unpickling.

A strategy is ``{"name", "hyperparameters"}`` (a nested strategy, GMM's ``base``, is one too), a
policy ``{"name", "arguments"}`` (built with the env's spaces), a behaviour ``{"name"}``.
"""

import functools

import numpy as np
import torch

from evoes.behaviors import BEHAVIORS
from evoes.policies import POLICIES
from evoes.strategies import STRATEGIES, Strategy


class Unregistered(ValueError):
    """An object that cannot be named; the message says how to register it."""


def behavior_name(fn) -> str | None:
    return fn if isinstance(fn, str) else BEHAVIORS.name_of(fn, getattr(fn, "__name__", None))


def _same(a, b) -> bool:
    if isinstance(a, Strategy) or isinstance(b, Strategy):
        return type(a) is type(b) and _same(a.arguments(), b.arguments())
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b)
    if isinstance(a, torch.Tensor) or isinstance(b, torch.Tensor):
        return isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor) and torch.equal(a, b)
    return a is b or a == b


def strategy_spec(strategy) -> dict:
    """``{"name", "hyperparameters"}``: the registered name and the constructor's arguments as the
    strategy holds them (``Strategy.arguments``), a base strategy as a spec of its own."""
    cls = type(strategy)
    name = STRATEGIES.name_of(cls, getattr(cls, "name", None))
    if name is None:
        raise Unregistered(
            f"the strategy {cls.__name__} is not registered: call evoes.register_strategy('my-name', "
            f"{cls.__name__}) before saving and loading, or declare it in the 'evoes.strategies' "
            "entry-point group of your package"
        )
    spec = {
        "name": name,
        "hyperparameters": {
            k: strategy_spec(v) if isinstance(v, Strategy) else v for k, v in strategy.arguments().items()
        },
    }
    try:
        same = _same(build_strategy(spec), strategy)
    except Exception:
        same = False
    if not same:
        raise Unregistered(
            f"the strategy {cls.__name__} is not rebuilt by its constructor from its attributes named as "
            "the constructor's arguments (keep each argument, as given, in an attribute of its name)"
        )
    return spec


def _is_strategy_spec(value) -> bool:
    return isinstance(value, dict) and value.keys() == {"name", "hyperparameters"}


def build_strategy(spec: dict):
    arguments = {k: build_strategy(v) if _is_strategy_spec(v) else v for k, v in spec["hyperparameters"].items()}
    return STRATEGIES.get(spec["name"])(**arguments)


def policy_spec(policy) -> dict:
    cls = type(policy)
    name = POLICIES.name_of(cls)
    if name is None:
        raise Unregistered(
            f"the policy {cls.__name__} is not registered: call evoes.register_policy('my-name', "
            f"{cls.__name__}) before saving and loading, or declare it in the 'evoes.policies' entry-point group"
        )
    arguments = policy.arguments()
    try:
        rebuilt = cls(policy.observation_space, policy.action_space, **arguments)
        same = rebuilt.num_params == policy.num_params and _same(rebuilt.arguments(), arguments)
    except Exception:
        same = False
    if not same:
        raise Unregistered(
            f"the policy {cls.__name__} is not rebuilt from its arguments(): override arguments() to "
            "return what its constructor takes besides the spaces"
        )
    return {"name": name, "arguments": arguments}


def build_policy(spec: dict):
    """A factory of (observation_space, action_space), as ``make_policy`` takes it."""
    return functools.partial(POLICIES.get(spec["name"]), **spec["arguments"])


def behavior_spec(fn, role: str = "behaviour") -> dict:
    name = behavior_name(fn)
    if name is None:
        raise Unregistered(
            f"the {role} {getattr(fn, '__name__', fn)!r} is not registered: call "
            "evoes.register_behavior('my-name', fn) and pass the name"
        )
    return {"name": name}
