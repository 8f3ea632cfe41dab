"""evoes: Evolvability ES on Gymnasium environments.

Populations of neural-network policies whose random perturbations behave as diversely as
possible (Gajewski et al., "Evolvability ES"), plus Standard ES, trained with PyTorch autograd
through the nested-expectation operator ``evoes.expectation``.
"""

from evoes.errors import EvaluationError
from evoes.expectation import expectation, likelihood_ratio
from evoes.export import export_policy, load_policy
from evoes.noise_table import NoiseTable
from evoes.populations import GaussianMixture, IsotropicGaussian, Population, Samples
from evoes.trainer import Trainer
from evoes.behaviors import get_behavior, register_behavior  # noqa: E402
from evoes.strategies import GMM, GMMSplit, MaxEnt, MaxVar, StandardES, Strategy, get_strategy, register_strategy  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "expectation",
    "likelihood_ratio",
    "NoiseTable",
    "Population",
    "IsotropicGaussian",
    "GaussianMixture",
    "Samples",
    "Trainer",
    "EvaluationError",
    "Strategy",
    "StandardES",
    "MaxVar",
    "MaxEnt",
    "GMM",
    "GMMSplit",
    "get_strategy",
    "register_strategy",
    "get_behavior",
    "register_behavior",
    "export_policy",
    "load_policy",
]
