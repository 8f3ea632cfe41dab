"""Search distributions over policy parameters."""

from evoes.populations.base import Population, Samples
from evoes.populations.gaussian import IsotropicGaussian

__all__ = ["Population", "Samples", "IsotropicGaussian"]
