"""Calling the user's code: a function, factory or callable named in messages by what it is, and
an exception it raises returned as a ``UserCodeError`` naming it."""

import functools

import gymnasium as gym

from evoes.util.errors import UserCodeError, user_code_error
from evoes.util.validation import quoted


def describe_factory(factory) -> str:
    if isinstance(factory, functools.partial):
        args = [quoted(a) for a in factory.args] + [f"{k}={quoted(v)}" for k, v in factory.keywords.items()]
        return f"{describe_factory(factory.func)}({', '.join(args)})"
    name = getattr(factory, "__qualname__", None) or type(factory).__qualname__
    module = getattr(factory, "__module__", None)
    return f"{module}.{name}" if module and module != "builtins" else name


def describe_callable(fn) -> str:
    """A user's function by its name, in quotes: ``'mybc'``, ``'functools.partial(f, 1)'``."""
    return repr(getattr(fn, "__name__", None) or describe_factory(fn))


def call(what: str, fn, *args, when: str = "", name: str | None = None):
    """``fn(*args)`` for a function the user passed; an exception it raises comes back as a
    ``UserCodeError`` naming it (``"stop 'crit' raised ValueError: ..."``, ``name`` where the
    function's own name would not say it, such as a method's), chained to it. One of
    evoes's own errors (raised by evoes code the function called, already naming its problem,
    or by a factory of evoes's such as a checkpoint's policy) passes unchanged."""
    try:
        return fn(*args)
    except Exception as error:
        if isinstance(error, UserCodeError) or type(error).__module__.split(".")[0] == "evoes":
            raise
        message = f"{what} {name or describe_callable(fn)} raised {type(error).__name__}{when}: {error}"
        raise user_code_error(message, error) from error


def env_from_factory(factory) -> gym.Env:
    """``factory()``, refused unless it is a ``gymnasium.Env`` (a wrapper counts); a factory that
    raises is named (see ``call``)."""
    env = call("env factory", factory)
    if not isinstance(env, gym.Env):
        raise TypeError(
            f"env factory {describe_factory(factory)} returned {quoted(env, 60)} ({type(env).__name__}), not a gymnasium.Env; "
            f"a factory must return a new env each call"
        )
    return env
