"""Strategies by name: the ``evoes.strategies`` entry-point group and ``register_strategy``.

The package registers ``standard``, ``maxvar``, ``maxent``, ``gmm``, ``gmm-split``, ``novelty``,
``nsr`` and ``quality-evolvability``; a third-party package can add its own.
"""

from typing import Any

from evoes.util.registry import Registry
from evoes.strategies.base import Strategy

STRATEGIES = Registry("evoes.strategies", "strategy")


def get_strategy(name: str, **hyperparameters: Any) -> Strategy:
    """The strategy registered as ``name``, built with ``hyperparameters``.

    Args:
        name: a registered name (``"maxent"``, ``"standard"``, ... or one added by
            ``register_strategy`` or an entry point).
        **hyperparameters: the strategy's keywords; the rest take their defaults.

    Returns:
        The ``Strategy`` instance.

    Raises:
        ValueError: no strategy is registered as ``name`` (the error lists those that are), or a
            hyperparameter's value is refused.
        TypeError: a keyword the strategy does not take, or a value of the wrong type.
    """
    return STRATEGIES.get(name)(**hyperparameters)


def register_strategy(name: str, cls: type, *, overwrite: bool = False) -> type:
    """Register a ``Strategy`` class by name, so that ``Trainer(name, ...)`` and checkpoints can name it.

    Args:
        name: a non-empty string.
        cls: the ``Strategy`` subclass.
        overwrite: replace a class already registered as ``name``.

    Returns:
        ``cls``.

    Raises:
        TypeError: ``cls`` is not a ``Strategy`` subclass, or ``name`` is not a string.
        ValueError: ``name`` is empty, or already registered and ``overwrite`` is False.
    """
    if not (isinstance(cls, type) and issubclass(cls, Strategy)):
        raise TypeError(f"strategy {name!r} must be a Strategy subclass, got {cls!r}")
    return STRATEGIES.register(name, cls, overwrite=overwrite)


def as_strategy(strategy) -> Strategy:
    """A ``Strategy`` instance, or the registered strategy named ``strategy`` with its defaults."""
    if isinstance(strategy, type) and issubclass(strategy, Strategy):
        raise TypeError(
            f"strategy must be a Strategy instance, got the class {strategy.__name__}: pass {strategy.__name__}(...)"
        )
    built = get_strategy(strategy) if isinstance(strategy, str) else strategy
    if not isinstance(built, Strategy):
        raise TypeError(f"strategy must be a Strategy or a registered name, got {strategy!r}")
    return built
