"""Objects by registered name and constructor arguments: how a checkpoint names a strategy, a
policy or a behaviour, so that loading rebuilds them from the registries instead of unpickling.

A strategy is ``{"name", "hyperparameters"}`` (a nested strategy, GMM's ``base``, is one too), a
policy ``{"name", "arguments"}`` (built with the env's spaces), a behaviour ``{"name"}``.
"""

import functools
import inspect

import numpy as np
import torch


class Unregistered(ValueError):
    """An object that cannot be named; the message says how to register it."""


def registered_name(registry, obj, preferred: str | None = None) -> str | None:
    """The name ``obj`` is registered under (by code or by entry point), if any."""
    if preferred and preferred in registry._items and registry._items[preferred] is obj:
        return preferred
    for name, item in registry._items.items():
        if item is obj:
            return name
    target = f"{getattr(obj, '__module__', '')}:{getattr(obj, '__qualname__', '')}"
    for name, entry in registry._discover().items():
        if entry.value == target and registry.get(name) is obj:
            return name
    return None


def behavior_name(fn) -> str | None:
    from evoes.behaviors import BEHAVIORS

    return fn if isinstance(fn, str) else registered_name(BEHAVIORS, fn, getattr(fn, "__name__", None))


def constructor_arguments(obj, skip=()) -> dict:
    """The values of ``obj``'s constructor arguments, read from its attributes of the same names
    (following ``**kwargs`` to the base classes); a nested strategy carries the forwarded ones."""
    from evoes.strategies import Strategy

    own_names, forwarded_names = [], []
    target = own_names
    for cls in type(obj).__mro__:
        init = cls.__dict__.get("__init__")
        if init is None or cls is object:
            continue
        params = list(inspect.signature(init).parameters.values())[1:]
        target += [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name not in skip]
        if not any(p.kind is p.VAR_KEYWORD for p in params):
            break
        target = forwarded_names
    own = {n: getattr(obj, n) for n in dict.fromkeys(own_names) if hasattr(obj, n)}
    if any(isinstance(v, Strategy) for v in own.values()):
        return own
    return {**own, **{n: getattr(obj, n) for n in dict.fromkeys(forwarded_names) if hasattr(obj, n) and n not in own}}


def _same(a, b) -> bool:
    from evoes.strategies import Strategy

    if isinstance(a, Strategy) or isinstance(b, Strategy):
        return type(a) is type(b) and _same(constructor_arguments(a), constructor_arguments(b))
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
    from evoes.strategies import STRATEGIES, Strategy

    cls = type(strategy)
    name = registered_name(STRATEGIES, cls, getattr(cls, "name", None))
    if name is None:
        raise Unregistered(f"the strategy {cls.__name__} is not registered: call evoes.register_strategy('my-name', "
                           f"{cls.__name__}) before saving and loading, or declare it in the 'evoes.strategies' "
                           "entry-point group of your package")
    spec = {"name": name, "hyperparameters": {k: strategy_spec(v) if isinstance(v, Strategy) else v
                                              for k, v in constructor_arguments(strategy).items()}}
    try:
        same = _same(build_strategy(spec), strategy)
    except Exception:
        same = False
    if not same:
        raise Unregistered(f"the strategy {cls.__name__} is not rebuilt by its constructor from its attributes named as "
                           "the constructor's arguments (keep each argument, as given, in an attribute of its name)")
    return spec


def _is_strategy_spec(value) -> bool:
    return isinstance(value, dict) and value.keys() == {"name", "hyperparameters"}


def build_strategy(spec: dict):
    from evoes.strategies import STRATEGIES

    arguments = {k: build_strategy(v) if _is_strategy_spec(v) else v for k, v in spec["hyperparameters"].items()}
    return STRATEGIES.get(spec["name"])(**arguments)


def policy_spec(policy) -> dict:
    from evoes.policies import POLICIES

    cls = type(policy)
    name = registered_name(POLICIES, cls)
    if name is None:
        raise Unregistered(f"the policy {cls.__name__} is not registered: call evoes.register_policy('my-name', "
                           f"{cls.__name__}) before saving and loading, or declare it in the 'evoes.policies' entry-point group")
    arguments = policy.arguments()
    try:
        rebuilt = cls(policy.observation_space, policy.action_space, **arguments)
        same = rebuilt.num_params == policy.num_params and _same(rebuilt.arguments(), arguments)
    except Exception:
        same = False
    if not same:
        raise Unregistered(f"the policy {cls.__name__} is not rebuilt from its arguments(): override arguments() to "
                           "return what its constructor takes besides the spaces")
    return {"name": name, "arguments": arguments}


def build_policy(spec: dict):
    """A factory of (observation_space, action_space), as ``make_policy`` takes it."""
    from evoes.policies import POLICIES

    return functools.partial(POLICIES.get(spec["name"]), **spec["arguments"])


def behavior_spec(fn, role: str = "behaviour") -> dict:
    name = behavior_name(fn)
    if name is None:
        raise Unregistered(f"the {role} {getattr(fn, '__name__', fn)!r} is not registered: call "
                           "evoes.register_behavior('my-name', fn) and pass the name")
    return {"name": name}
