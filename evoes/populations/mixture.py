"""A Gaussian mixture of K equally likely isotropic components with one fixed σ (paper, 5.4)."""

import math

import numpy as np
import torch

from evoes.util import validation
from evoes.search.noise_table import NoiseTable
from evoes.populations.base import Population, Samples, check_finite


class _MixtureLogProb(torch.autograd.Function):
    """log p(zᵢ) = logsumexp_k [log(1/K) + log N(zᵢ; μ_k, σ²I)] from noise descriptors.

    With zᵢ = μ_cᵢ + σ sᵢ εᵢ, ‖zᵢ - μ_k‖² = ‖μ_c - μ_k‖² + 2σ sᵢ εᵢ·(μ_c - μ_k) + σ²‖εᵢ‖², so only
    the dot products εᵢ·μ_k are needed. The gradient into μ_k is Σᵢ gᵢ r_ik (zᵢ - μ_k)/σ², each
    sample shared among components by its responsibilities r_ik, streamed from the noise table.
    """

    @staticmethod
    def forward(ctx, means, population, samples):
        sigma, d, k = population.sigma, means.shape[1], means.shape[0]
        centers = means.detach().double()
        dots = torch.from_numpy(population.noise.dots(samples.noise_index, population.centers()))
        squared = torch.from_numpy(population.noise.squared_norms(samples.noise_index, d))
        sign = torch.from_numpy(samples.sign.astype(np.float64))
        own = torch.from_numpy(samples.component)
        gap = torch.cdist(centers, centers).square()[own]  # ‖μ_c - μ_k‖², (N, K)
        cross = dots[torch.arange(len(own)), own][:, None] - dots  # εᵢ·(μ_c - μ_k)
        distance = gap + 2 * sigma * sign[:, None] * cross + sigma**2 * squared[:, None]
        component_log_prob = -distance / (2 * sigma**2) - d * math.log(sigma) - 0.5 * d * math.log(2 * math.pi)
        joint = component_log_prob - math.log(k)
        log_prob = torch.logsumexp(joint, dim=1)
        ctx.population, ctx.samples = population, samples
        ctx.responsibilities = torch.exp(joint - log_prob[:, None])
        return log_prob

    @staticmethod
    def backward(ctx, grad_output):
        population, samples = ctx.population, ctx.samples
        sigma = population.sigma
        weights = grad_output.detach().double()[:, None] * ctx.responsibilities  # g_i r_ik, (N, K)
        centers = population.means.detach().double()
        k = centers.shape[0]
        own = torch.nn.functional.one_hot(torch.from_numpy(samples.component), k).double()  # (N, K)
        # Σ_i w_ik (μ_cᵢ - μ_k) / σ²
        grad = (weights.T @ own @ centers - weights.sum(0)[:, None] * centers) / sigma**2
        signed = weights.numpy() * samples.sign[:, None]
        for j in range(k):
            grad[j] += (
                torch.from_numpy(population.noise.weighted_sum(samples.noise_index, signed[:, j], population.dim))
                / sigma
            )
        return grad.to(population.means.dtype), None, None


class GaussianMixture(Population):
    """K components N(μ_k, σ²I) with weights 1/K; μ_k learnable, σ fixed.

    Each sample's component is drawn from the trainer's seeded RNG; mirrored pairs share their
    component and their noise, with opposite signs.

    Args:
        means: the initial μ_k, shape (K, dim), as float32 (a copy).
        sigma: the fixed standard deviation σ of every component, positive.
        noise: the table that perturbations are read from.
        mirrored: whether samples come in pairs μ_k ± σε.

    Raises:
        ValueError: ``means`` is not of shape (K, dim) with K ≥ 1 or holds a non-finite value,
            ``sigma`` is not positive, or the table is shorter than dim.
        TypeError: ``sigma`` is not a real number or ``mirrored`` not a bool.
    """

    def __init__(self, means: torch.Tensor, sigma: float, noise: NoiseTable, mirrored: bool = True):
        sigma = validation.finite_positive("sigma", sigma)
        mirrored = validation.boolean("mirrored", mirrored)
        means = torch.as_tensor(means, dtype=torch.float32).detach().clone()
        if means.dim() != 2 or means.shape[0] < 1:
            raise ValueError(f"means must have shape (components, dim), got {tuple(means.shape)}")
        self.means = torch.nn.Parameter(means)
        check_finite("means", self.means)
        self.sigma = float(sigma)
        self.noise = noise
        self.mirrored = mirrored
        noise.max_index(self.dim)

    @property
    def components(self) -> int:
        return self.means.shape[0]

    @property
    def dim(self) -> int:
        return self.means.shape[1]

    @property
    def mean(self) -> torch.Tensor:
        """The mixture's mean, (1/K) Σ_k μ_k, detached."""
        return self.means.detach().mean(0)

    def centers(self) -> np.ndarray:
        return self.means.detach().numpy().copy()

    def parameters(self) -> list[torch.Tensor]:
        return [self.means]

    def _draw_components(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """Each group's component, equally likely."""
        return rng.integers(0, self.components, count)

    def log_prob(self, samples: Samples) -> torch.Tensor:
        return _MixtureLogProb.apply(self.means, self, samples)

    def state_dict(self) -> dict:
        return {"means": self.means.detach().clone()}

    def load_state_dict(self, state: dict) -> None:
        with torch.no_grad():
            self.means.copy_(state["means"])
