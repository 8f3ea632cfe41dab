"""Quality with evolvability: Standard ES's fitness term plus λ times MaxVar's or MaxEnt's term."""

from functools import partial

import torch

from evoes.util import validation
from evoes.strategies.base import Outcome, Strategy
from evoes.strategies.hyperparameters import Hyperparameter
from evoes.strategies.maxent import MaxEnt
from evoes.strategies.maxvar import MaxVar
from evoes.strategies.standard_es import StandardES

EVOLVABILITY = ("maxvar", "maxent")


class QualityEvolvability(Strategy):
    """J(θ) = E_z[f̂(z)] + λ J_evo(θ): the population is pushed to perform and to stay diverse.

    ``evolvability`` picks J_evo: ``"maxvar"`` (Σⱼ E_z[B̂ⱼ(z)²]) or ``"maxent"`` (the kernel-density
    entropy of eq. 3, with ``kernel_std`` and ``kernel``); ``bc_normalizer`` is that term's. The
    loss is the sum of Standard ES's loss and ``weight`` λ times the evolvability strategy's loss,
    so λ = 0 is Standard ES's update exactly and a large λ follows the evolvability direction.
    Its loss memory, update and state are both terms' (``parts``).
    """

    name = "quality-evolvability"
    evolvability = Hyperparameter(
        "maxvar",
        str,
        partial(validation.one_of, choices=EVOLVABILITY),
        doc='the evolvability term: "maxvar" or "maxent"',
    )
    weight = Hyperparameter(
        1.0, float, validation.non_negative, doc="λ, the evolvability term's weight beside Standard ES's"
    )
    kernel_std = MaxEnt.kernel_std
    kernel = MaxEnt.kernel
    bc_normalizer = MaxEnt.bc_normalizer
    parts = ("_quality", "_evolvability")

    def __post_init__(self) -> None:
        """The two terms, each a strategy of its own with this one's shared hyperparameters."""
        super().__post_init__()
        shared = self.shared()
        self._quality = StandardES(**shared)
        if self.evolvability == "maxent":
            self._evolvability = MaxEnt(
                kernel_std=self.kernel_std, kernel=self.kernel, bc_normalizer=self.bc_normalizer, **shared
            )
        else:
            self._evolvability = MaxVar(bc_normalizer=self.bc_normalizer, **shared)

    def loss(self, outcome: Outcome, log_prob: torch.Tensor) -> torch.Tensor:
        return self._quality.loss(outcome, log_prob) + self.weight * self._evolvability.loss(outcome, log_prob)

    def objective(self, outcome: Outcome) -> float:
        """Mean fitness + λ × the evolvability strategy's objective."""
        return float(outcome.fitness.mean()) + self.weight * self._evolvability.objective(outcome)
