"""What every strategy shares: validated hyperparameters, an optimizer, and a loss to minimise."""

from dataclasses import dataclass
from typing import Callable

import torch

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
        _check_number("population_size", population_size, int)
        _check_number("sigma", sigma, float)
        _check_number("lr", lr, float)
        _check_number("l2", l2, float)
        if population_size < 2:
            raise ValueError(f"population_size must be at least 2, got {population_size}")
        if mirrored and population_size % 2:
            raise ValueError(f"population_size must be even with mirrored sampling, got {population_size}")
        if not sigma > 0:
            raise ValueError(f"sigma must be positive, got {sigma}")
        if not lr > 0:
            raise ValueError(f"lr must be positive, got {lr}")
        if not l2 >= 0:
            raise ValueError(f"l2 must be non-negative, got {l2}")
        if optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {OPTIMIZERS}, got {optimizer!r}")
        if fitness is not None and not (isinstance(fitness, str) or callable(fitness)):
            raise TypeError(f"fitness must be a behaviour name or a callable of an episode, got {fitness!r}")
        self.population_size = int(population_size)
        self.sigma = float(sigma)
        self.lr = float(lr)
        self.l2 = float(l2)
        self.mirrored = bool(mirrored)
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
        if self.optimizer == "adam":
            return torch.optim.Adam(params, lr=self.lr, weight_decay=self.l2)
        return torch.optim.SGD(params, lr=self.lr, weight_decay=self.l2)

    def loss(self, outcome: Outcome, log_prob: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def objective(self, outcome: Outcome) -> float:
        """The objective as its paper defines it, on this generation's BCs: no surrogate, no grad."""
        raise NotImplementedError(f"{type(self).__name__} does not define objective()")

    def update(self, outcome: Outcome) -> None:
        """Called by the trainer after each generation's optimizer step; a strategy with state
        (an archive) grows it here."""

    def state_dict(self) -> dict:
        """The strategy's state beyond its hyperparameters (tensors, arrays, numbers), saved with the checkpoint."""
        return {}

    def load_state_dict(self, state: dict) -> None:
        if state:
            raise ValueError(f"{type(self).__name__} keeps no state, but the checkpoint has {sorted(state)}")

    def hyperparameters(self) -> dict:
        return {
            key: (value if not callable(value) else getattr(value, "__name__", repr(value)))
            for key, value in vars(self).items()
            if not key.startswith("_")
        }

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.hyperparameters().items())
        return f"{type(self).__name__}({args})"


def _check_number(name, value, kind):
    if isinstance(value, bool) or not isinstance(value, (int, float) if kind is float else int):
        raise TypeError(f"{name} must be {'a number' if kind is float else 'an integer'}, got {value!r}")
