"""What every strategy shares: validated hyperparameters, an optimizer, and a loss to minimise."""

from dataclasses import dataclass
from typing import Callable

import torch

from evoes import validation

OPTIMIZERS = ("adam", "sgd")


@dataclass
class Outcome:
    """Per-sample results of one generation, as the strategy's loss sees them."""

    bc: torch.Tensor  # (N, D) float64 behaviour characteristics
    fitness: torch.Tensor  # (N,) float64


class Strategy:
    """Hyperparameters plus ``loss(outcome, log_prob)``, a surrogate to minimise with autograd.

    ``population_size``, ``sigma`` (fixed), ``lr`` and ``l2`` (Adam's coupled weight decay, as in
    the authors' code) are shared by all strategies; ``fitness`` names the behaviour (or gives the
    callable of an episode) reported as fitness, the episode return by default.
    """

    name = "strategy"

    def __init__(
        self,
        *,
        population_size: int = 1000,
        sigma: float = 0.02,
        lr: float = 0.01,
        l2: float = 0.0,
        mirrored: bool = True,
        optimizer: str = "adam",
        fitness: str | Callable | None = None,
    ):
        population_size = validation.integer("population_size", population_size, minimum=2)
        sigma = validation.finite_positive("sigma", sigma)
        lr = validation.finite_positive("lr", lr)
        l2 = validation.non_negative("l2", l2)
        mirrored = validation.boolean("mirrored", mirrored)
        optimizer = validation.one_of("optimizer", optimizer, OPTIMIZERS)
        if fitness is not None:
            validation.callable_or_name("fitness", fitness, "a behaviour name")
        if mirrored and population_size % 2:
            raise ValueError(f"population_size must be even with mirrored sampling, got {population_size}")
        self.population_size = population_size
        self.sigma = sigma
        self.lr = lr
        self.l2 = l2
        self.mirrored = mirrored
        self.optimizer = optimizer
        self.fitness = fitness

    requires_source = False

    def make_population(self, init_mean: torch.Tensor, noise, *, initializer=None, rng=None, source_sigma=None):
        """The search distribution this strategy trains, centred on ``init_mean``.

        Mixture strategies also get ``initializer(k)`` (a fresh random initialisation), a seeded
        ``rng`` and the σ of the population they start from, if any."""
        from evoes.populations import IsotropicGaussian

        return IsotropicGaussian(init_mean, self.sigma, noise, mirrored=self.mirrored)

    def make_optimizer(self, params) -> torch.optim.Optimizer:
        """Adam or SGD with ``lr`` and ``l2``, checked again: they may have been set since construction."""
        lr, l2 = validation.finite_positive("lr", self.lr), validation.non_negative("l2", self.l2)
        if validation.one_of("optimizer", self.optimizer, OPTIMIZERS) == "adam":
            return torch.optim.Adam(params, lr=lr, weight_decay=l2)
        return torch.optim.SGD(params, lr=lr, weight_decay=l2)

    def loss(self, outcome: Outcome, log_prob: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    @torch.no_grad()
    def objective(self, outcome: Outcome) -> float:
        """J on this generation's samples, as the paper defines it, for the logs (no surrogate).

        By default the loss's forward value negated: ``expectation`` is the sample mean there, so
        for a loss made of it that is the plain estimate of -J. Strategies whose loss normalises
        away what J measures (MaxVar, Standard ES) override this."""
        return -float(self.loss(outcome, torch.zeros(len(outcome.fitness), dtype=torch.float64)))

    def update(self, outcome: Outcome) -> None:
        """Called after each generation's optimizer step; a strategy with state (an archive) grows it here."""

    def state_dict(self) -> dict:
        """The strategy's own state (tensors, arrays, numbers), saved with the checkpoint."""
        return {}

    def load_state_dict(self, state: dict) -> None:
        if state:
            raise ValueError(f"{type(self).__name__} keeps no state, but was given {sorted(state)}")

    def loss_memory(self, population_size: int, bc_dim: int) -> int:
        """Bytes ``loss`` and its backward allocate at least: here a few float64 copies of the
        BCs (normalised, squared) and of the per-sample values; checked before the first generation."""
        return 8 * population_size * (3 * bc_dim + 4)

    def hyperparameters(self) -> dict:
        return {
            key: (value if not callable(value) else getattr(value, "__name__", repr(value)))
            for key, value in vars(self).items()
            if not key.startswith("_")
        }

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.hyperparameters().items())
        return f"{type(self).__name__}({args})"

