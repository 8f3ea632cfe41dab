"""Gaussian-mixture populations for meta-learning specialists (paper, 5.4): vanilla and splitting."""

import numpy as np
import torch

from evoes import validation
from evoes.strategies.base import Strategy

SHARED = ("population_size", "sigma", "lr", "l2", "mirrored", "optimizer", "fitness")


class GMM(Strategy):
    """A K-component mixture population trained with another strategy's loss (``base``: ``"maxvar"``,
    ``"maxent"``, a registered name or a ``Strategy``). The loss is the base's, evaluated with the
    mixture's log-density; each component starts from its own random initialisation.
    """

    name = "gmm"

    def __init__(self, *, base: str | Strategy = "maxvar", components: int = 2, **hyperparameters):
        components = validation.positive_int("components", components)
        if not isinstance(base, (str, Strategy)) or isinstance(base, GMM):
            raise TypeError(f"base must be a non-mixture Strategy or its name, got {base!r}")
        if isinstance(base, str):
            from evoes.strategies import STRATEGIES, get_strategy

            if base not in STRATEGIES:
                raise validation.unknown("base strategy", base, STRATEGIES.names())
            base = get_strategy(base, **hyperparameters)
            if isinstance(base, GMM):
                raise TypeError(f"base must be a non-mixture strategy, got {type(base).__name__}")
        elif hyperparameters:
            raise ValueError("pass hyperparameters to the base strategy, not to GMM, when base is a Strategy")
        super().__init__(**{key: getattr(base, key) for key in SHARED})
        per_component = 2 if self.mirrored else 1
        if self.population_size < per_component * components:
            pairs = " (a mirrored pair each)" if self.mirrored else ""
            raise ValueError(f"components must be at most population_size // {per_component} = {self.population_size // per_component} so that "
                             f"each component can get samples{pairs}, got {components} components for population_size {self.population_size}")
        self.base = base
        self.components = components

    def loss(self, outcome, log_prob):
        return self.base.loss(outcome, log_prob)

    def objective(self, outcome):
        return self.base.objective(outcome)

    def update(self, outcome):
        self.base.update(outcome)

    def state_dict(self):
        return self.base.state_dict()

    def load_state_dict(self, state):
        self.base.load_state_dict(state)

    def loss_memory(self, population_size: int, bc_dim: int) -> int:
        """The base's, plus the responsibilities of each sample for each component."""
        return self.base.loss_memory(population_size, bc_dim) + 3 * 8 * population_size * self.components

    def initial_means(self, init_mean: torch.Tensor, initializer, rng: np.random.Generator, source_sigma: float | None):
        """Component 0 starts at ``init_mean``; the others at fresh random initialisations."""
        return torch.stack([init_mean] + [initializer(k) for k in range(1, self.components)])

    def make_population(self, init_mean, noise, *, initializer=None, rng=None, source_sigma=None):
        from evoes.populations import GaussianMixture

        means = self.initial_means(init_mean, initializer, rng, source_sigma)
        return GaussianMixture(means, self.sigma, noise, mirrored=self.mirrored)

    def hyperparameters(self) -> dict:
        values = super().hyperparameters()
        values["base"] = type(self.base).__name__
        return values


class GMMSplit(GMM):
    """Splitting GMM: seed K component means with independent samples θ + σεₖ of a trained
    uni-modal population (``Trainer(GMMSplit(...), env, init_from=trainer_or_checkpoint)``), which
    breaks the symmetry between components; εₖ come from the trainer's seeded RNG and σ is the
    source population's.
    """

    name = "gmm-split"
    requires_source = True

    def initial_means(self, init_mean, initializer, rng, source_sigma):
        sigma = source_sigma if source_sigma is not None else self.sigma
        noise = torch.from_numpy(rng.standard_normal((self.components, init_mean.numel()), dtype=np.float32))
        return init_mean[None, :] + sigma * noise
