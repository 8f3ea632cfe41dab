"""Quality with evolvability: Standard ES's fitness term plus λ times MaxVar's or MaxEnt's term."""

import torch

from evoes import validation
from evoes.normalize import NORMALIZERS
from evoes.strategies.base import Outcome, Strategy
from evoes.strategies.maxent import KERNELS, MaxEnt
from evoes.strategies.maxvar import MaxVar
from evoes.strategies.standard_es import StandardES

EVOLVABILITY = ("maxvar", "maxent")


class QualityEvolvability(Strategy):
    """J(θ) = E_z[f̂(z)] + λ J_evo(θ): the population is pushed to perform and to stay diverse.

    ``evolvability`` picks J_evo: ``"maxvar"`` (Σⱼ E_z[B̂ⱼ(z)²]) or ``"maxent"`` (the kernel-density
    entropy of eq. 3, with ``kernel_std`` and ``kernel``); ``bc_normalizer`` is that term's. The
    loss is the sum of Standard ES's loss and ``weight`` λ times the evolvability strategy's loss,
    so λ = 0 is Standard ES's update exactly and a large λ follows the evolvability direction.
    """

    name = "quality-evolvability"

    def __init__(
        self,
        *,
        evolvability: str = "maxvar",
        weight: float = 1.0,
        kernel_std: float = 1.0,
        kernel: str = "gaussian",
        bc_normalizer: str = "whiten",
        **kwargs,
    ):
        evolvability = validation.one_of("evolvability", evolvability, EVOLVABILITY)
        weight = validation.non_negative("weight", weight)
        kernel_std = validation.finite_positive("kernel_std", kernel_std)
        kernel = validation.one_of("kernel", kernel, KERNELS)
        bc_normalizer = validation.one_of("bc_normalizer", bc_normalizer, NORMALIZERS)
        if evolvability == "maxent":
            term = MaxEnt(kernel_std=kernel_std, kernel=kernel, bc_normalizer=bc_normalizer, **kwargs)
        else:
            term = MaxVar(bc_normalizer=bc_normalizer, **kwargs)
        super().__init__(**kwargs)
        self.evolvability = evolvability
        self.weight = weight
        self.kernel_std = kernel_std
        self.kernel = kernel
        self.bc_normalizer = bc_normalizer
        self._quality = StandardES(**kwargs)
        self._evolvability = term

    def loss(self, outcome: Outcome, log_prob: torch.Tensor) -> torch.Tensor:
        return self._quality.loss(outcome, log_prob) + self.weight * self._evolvability.loss(outcome, log_prob)

    def objective(self, outcome: Outcome) -> float:
        """Mean fitness + λ × the evolvability strategy's objective."""
        return float(outcome.fitness.mean()) + self.weight * self._evolvability.objective(outcome)

    def loss_memory(self, population_size: int, bc_dim: int) -> int:
        """Both terms' (MaxEnt's kernel blocks, where it is the evolvability term)."""
        return self._quality.loss_memory(population_size, bc_dim) + self._evolvability.loss_memory(population_size, bc_dim)
