"""Strategies: hyperparameters plus a loss written with ``evoes.expectation``.

Names resolve through the ``evoes.strategies`` entry-point group, where the package registers
``standard``, ``maxvar``, ``maxent``, ``gmm``, ``gmm-split``, ``novelty``, ``nsr`` and
``quality-evolvability``, and a third-party package can add its own.
"""

from evoes.registry import Registry
from evoes.strategies.base import Outcome, Strategy
from evoes.strategies.gmm import GMM, GMMSplit
from evoes.strategies.maxent import MaxEnt
from evoes.strategies.maxvar import MaxVar
from evoes.strategies.novelty import NSRES, NoveltyES
from evoes.strategies.quality_evolvability import QualityEvolvability
from evoes.strategies.standard_es import StandardES

STRATEGIES = Registry("evoes.strategies", "strategy")


def get_strategy(name: str, **hyperparameters) -> Strategy:
    """The strategy registered as ``name``, built with ``hyperparameters``."""
    return STRATEGIES.get(name)(**hyperparameters)


def register_strategy(name: str, cls: type, *, overwrite: bool = False) -> type:
    """Register a ``Strategy`` class by name, so that ``Trainer(name, ...)`` and checkpoints can name it."""
    if not (isinstance(cls, type) and issubclass(cls, Strategy)):
        raise TypeError(f"strategy {name!r} must be a Strategy subclass, got {cls!r}")
    return STRATEGIES.register(name, cls, overwrite=overwrite)


__all__ = ["Strategy", "Outcome", "GMM", "GMMSplit", "StandardES", "MaxVar", "MaxEnt", "NoveltyES", "NSRES", "QualityEvolvability", "get_strategy", "register_strategy", "STRATEGIES"]
