"""Strategies by name: the ``evoes.strategies`` entry-point group and ``register_strategy``.

The package registers ``standard``, ``maxvar``, ``maxent``, ``gmm``, ``gmm-split``, ``novelty``,
``nsr`` and ``quality-evolvability``; a third-party package can add its own.
"""

from evoes.util.registry import Registry
from evoes.strategies.base import Strategy

STRATEGIES = Registry("evoes.strategies", "strategy")


def get_strategy(name: str, **hyperparameters) -> Strategy:
    """The strategy registered as ``name``, built with ``hyperparameters``."""
    return STRATEGIES.get(name)(**hyperparameters)


def register_strategy(name: str, cls: type, *, overwrite: bool = False) -> type:
    """Register a ``Strategy`` class by name, so that ``Trainer(name, ...)`` and checkpoints can name it."""
    if not (isinstance(cls, type) and issubclass(cls, Strategy)):
        raise TypeError(f"strategy {name!r} must be a Strategy subclass, got {cls!r}")
    return STRATEGIES.register(name, cls, overwrite=overwrite)


def as_strategy(strategy) -> Strategy:
    """A ``Strategy`` instance, or the registered strategy named ``strategy`` with its defaults."""
    if isinstance(strategy, type) and issubclass(strategy, Strategy):
        raise TypeError(f"strategy must be a Strategy instance, got the class {strategy.__name__}: pass {strategy.__name__}(...)")
    built = get_strategy(strategy) if isinstance(strategy, str) else strategy
    if not isinstance(built, Strategy):
        raise TypeError(f"strategy must be a Strategy or a registered name, got {strategy!r}")
    return built
