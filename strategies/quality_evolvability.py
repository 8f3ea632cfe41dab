"""Quality with evolvability: Standard ES's fitness term plus λ times MaxVar's or MaxEnt's term."""

import torch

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
        if evolvability not in EVOLVABILITY:
            raise ValueError(f"evolvability must be one of {EVOLVABILITY}, got {evolvability!r}")
        if isinstance(weight, bool) or not isinstance(weight, (int, float)) or not weight >= 0:
            raise ValueError(f"weight must be a non-negative number, got {weight!r}")
        if evolvability == "maxent":
            term = MaxEnt(kernel_std=kernel_std, kernel=kernel, bc_normalizer=bc_normalizer, **kwargs)
        else:
            if kernel not in KERNELS:
                raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
            if isinstance(kernel_std, bool) or not isinstance(kernel_std, (int, float)) or not kernel_std > 0:
                raise ValueError(f"kernel_std must be a positive number, got {kernel_std!r}")
            term = MaxVar(bc_normalizer=bc_normalizer, **kwargs)
        super().__init__(**kwargs)
        self.evolvability = evolvability
        self.weight = float(weight)
        self.kernel_std = float(kernel_std)
        self.kernel = kernel
        self.bc_normalizer = bc_normalizer
        self._quality = StandardES(**kwargs)
        self._evolvability = term

    def loss(self, outcome: Outcome, log_prob: torch.Tensor) -> torch.Tensor:
        return self._quality.loss(outcome, log_prob) + self.weight * self._evolvability.loss(outcome, log_prob)

    def objective(self, outcome: Outcome) -> float:
        """Mean fitness + λ × the evolvability strategy's objective."""
        return float(outcome.fitness.mean()) + self.weight * self._evolvability.objective(outcome)
