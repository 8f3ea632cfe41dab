"""MaxVar Evolvability ES: maximise the variance of normalised behaviour (eq. 1, 19)."""

from functools import partial

import torch

from evoes.util import validation
from evoes.search.expectation import expectation
from evoes.search.normalize import NORMALIZERS, get_normalizer
from evoes.strategies.base import Outcome, Strategy
from evoes.strategies.hyperparameters import Hyperparameter


class MaxVar(Strategy):
    """J(θ) = Σⱼ E_z[(B̂ⱼ(z))²] with B̂ the BCs normalised over the generation (zero mean).

    ``bc_normalizer``: ``"whiten"`` (the paper: zero mean, unit std per dimension) or ``"rank"``
    (per-dimension centred ranks, as in the authors' code).
    """

    name = "maxvar"
    reads = ("bcs",)
    bc_normalizer = Hyperparameter(
        "whiten",
        str,
        partial(validation.one_of, choices=NORMALIZERS),
        doc='"whiten" (the paper: zero mean, unit std per dimension) or "rank" (centred ranks, the authors\' code)',
    )

    def loss(self, outcome: Outcome, log_prob: torch.Tensor) -> torch.Tensor:
        b = get_normalizer(self.bc_normalizer)(outcome.bc)
        return -expectation((b**2).sum(dim=1), log_prob)

    def objective(self, outcome: Outcome) -> float:
        """Σⱼ Var_z[Bⱼ(z)] on the raw BCs (eq. 1): whitened BCs would always give D."""
        return float(outcome.bc.var(dim=0, unbiased=False).sum())
