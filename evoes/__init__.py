"""evoes: Evolvability ES on Gymnasium environments.

Populations of neural-network policies whose random perturbations behave as diversely as
possible (Gajewski et al., "Evolvability ES"), plus Standard ES, trained with PyTorch autograd
through the nested-expectation operator ``evoes.expectation``.
"""

from evoes.ask_tell import AskTell
from evoes.checkpoint import CheckpointError
from evoes.episode import Episode
from evoes.errors import EvaluationError, InsufficientMemoryError
from evoes.expectation import expectation, likelihood_ratio
from evoes.export import export_policy, load_policy
from evoes.noise_table import NoiseTable
from evoes.populations import GaussianMixture, IsotropicGaussian, Population, Samples
from evoes.policies import register_policy
from evoes.trainer import Trainer
from evoes.trajectory import Trajectory, trajectory
from evoes.version import __version__
from evoes.behaviors import get_behavior, register_behavior
from evoes.strategies import GMM, GMMSplit, MaxEnt, MaxVar, StandardES, Strategy, get_strategy, register_strategy
from evoes.strategies import NSRES, NoveltyES, QualityEvolvability

__all__ = [
    "expectation",
    "likelihood_ratio",
    "NoiseTable",
    "Population",
    "IsotropicGaussian",
    "GaussianMixture",
    "Samples",
    "Trainer",
    "Episode",
    "Trajectory",
    "trajectory",
    "AskTell",
    "EvaluationError",
    "CheckpointError",
    "register_policy",
    "InsufficientMemoryError",
    "Strategy",
    "StandardES",
    "MaxVar",
    "MaxEnt",
    "GMM",
    "GMMSplit",
    "NoveltyES",
    "NSRES",
    "QualityEvolvability",
    "get_strategy",
    "register_strategy",
    "get_behavior",
    "register_behavior",
    "export_policy",
    "load_policy",
]
