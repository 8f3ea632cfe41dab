"""Strategies: hyperparameters declared once, plus a loss written with ``evoes.expectation``.

Names resolve through the ``evoes.strategies`` entry-point group (``evoes.strategies.registry``),
where the package registers ``standard``, ``maxvar``, ``maxent``, ``gmm``, ``gmm-split``,
``novelty``, ``nsr`` and ``quality-evolvability``, and a third-party package can add its own.
"""

from evoes.strategies.base import Outcome, Strategy
from evoes.strategies.gmm import GMM, GMMSplit
from evoes.strategies.hyperparameters import Hyperparameter
from evoes.strategies.maxent import MaxEnt
from evoes.strategies.maxvar import MaxVar
from evoes.strategies.novelty import NSRES, NoveltyES
from evoes.strategies.quality_evolvability import QualityEvolvability
from evoes.strategies.registry import STRATEGIES, as_strategy, get_strategy, register_strategy
from evoes.strategies.standard_es import StandardES

__all__ = [
    "Strategy",
    "Outcome",
    "Hyperparameter",
    "GMM",
    "GMMSplit",
    "StandardES",
    "MaxVar",
    "MaxEnt",
    "NoveltyES",
    "NSRES",
    "QualityEvolvability",
    "as_strategy",
    "get_strategy",
    "register_strategy",
    "STRATEGIES",
]
