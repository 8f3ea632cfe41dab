"""Search distributions over policy parameters."""

from evoes.populations.base import Population, Samples
from evoes.populations.gaussian import IsotropicGaussian
from evoes.populations.mixture import GaussianMixture

__all__ = ["Population", "Samples", "IsotropicGaussian", "GaussianMixture"]
