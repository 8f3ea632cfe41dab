"""The isotropic Gaussian population N(θ, σ²I) of Standard ES and Evolvability ES."""

import math

import numpy as np
import torch

from evoes.util import validation
from evoes.search.noise_table import NoiseTable
from evoes.populations.base import Population, Samples, check_finite


class _GaussianLogProb(torch.autograd.Function):
    """log N(zᵢ; θ, σ²I) with zᵢ = θ + σεᵢ; backward gives Σᵢ gᵢ εᵢ / σ, streamed from the table."""

    @staticmethod
    def forward(ctx, mean, population, samples):
        d = mean.numel()
        squared = population.noise.squared_norms(samples.noise_index, d)
        log_prob = -0.5 * squared - d * math.log(population.sigma) - 0.5 * d * math.log(2 * math.pi)
        ctx.population, ctx.samples = population, samples
        return torch.as_tensor(log_prob, dtype=torch.float64)

    @staticmethod
    def backward(ctx, grad_output):
        population, samples = ctx.population, ctx.samples
        weights = grad_output.detach().double().numpy() * samples.sign / population.sigma
        grad = population.noise.weighted_sum(samples.noise_index, weights, population.dim)
        return torch.from_numpy(grad).to(population.mean.dtype), None, None


class IsotropicGaussian(Population):
    """N(θ, σ²I) with learnable mean θ and fixed σ; mirrored (antithetic) sampling by default.

    Args:
        mean: the initial θ, flattened to float32 (a copy).
        sigma: the fixed standard deviation σ, positive.
        noise: the table that perturbations are read from.
        mirrored: whether samples come in pairs θ ± σε.

    Raises:
        ValueError: ``sigma`` is not positive, ``mean`` holds a non-finite value, or the table is
            shorter than ``mean``.
        TypeError: ``sigma`` is not a real number or ``mirrored`` not a bool.
    """

    def __init__(self, mean: torch.Tensor, sigma: float, noise: NoiseTable, mirrored: bool = True):
        sigma = validation.finite_positive("sigma", sigma)
        mirrored = validation.boolean("mirrored", mirrored)
        self._mean = torch.nn.Parameter(torch.as_tensor(mean, dtype=torch.float32).detach().clone().flatten())
        check_finite("mean", self._mean)
        self.sigma = float(sigma)
        self.noise = noise
        self.mirrored = mirrored
        noise.max_index(self.dim)

    @property
    def dim(self) -> int:
        return self._mean.numel()

    @property
    def mean(self) -> torch.Tensor:
        """θ, detached: a plain tensor (``.numpy()`` works); ``parameters()`` holds the learnable one."""
        return self._mean.detach()

    def centers(self) -> np.ndarray:
        return self._mean.detach().numpy()[None, :].copy()

    def parameters(self) -> list[torch.Tensor]:
        return [self._mean]

    def log_prob(self, samples: Samples) -> torch.Tensor:
        return _GaussianLogProb.apply(self._mean, self, samples)

    def state_dict(self) -> dict:
        return {"mean": self._mean.detach().clone()}

    def load_state_dict(self, state: dict) -> None:
        with torch.no_grad():
            self._mean.copy_(state["mean"])
