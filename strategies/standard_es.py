"""Standard ES (Salimans et al.): maximise the expected rank-normalised fitness (eq. 18)."""

import torch

from evoes.search.expectation import expectation
from evoes.search.normalize import centered_ranks
from evoes.strategies.base import Outcome, Strategy


class StandardES(Strategy):
    """J(θ) = E_z[f̂(z)] with f̂ the centred ranks of fitness in [-0.5, 0.5].

    ``fitness`` is a behaviour name or a callable of the episode (the paper: ``"final_x"``);
    the default is the episode return.
    """

    name = "standard"
    reads = ("fitness",)

    def loss(self, outcome: Outcome, log_prob: torch.Tensor) -> torch.Tensor:
        ranked = centered_ranks(outcome.fitness)
        return -expectation(ranked, log_prob)

    def objective(self, outcome: Outcome) -> float:
        """E_z[f(z)]: the mean raw fitness (the ranks are only for the gradient)."""
        return float(outcome.fitness.mean())
