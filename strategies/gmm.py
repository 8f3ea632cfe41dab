"""Gaussian-mixture populations for meta-learning specialists (paper, 5.4): vanilla and splitting."""

from collections.abc import Callable

import numpy as np
import torch

from evoes.util import validation
from evoes.populations import GaussianMixture
from evoes.populations.base import group_size
from evoes.strategies.base import Strategy
from evoes.strategies.hyperparameters import Hyperparameter
from evoes.strategies.registry import STRATEGIES, get_strategy


class BaseStrategy(Hyperparameter):
    """A strategy, or the registered name of one, built with the keywords that its owner does not
    declare; the owner's shared hyperparameters (population, σ, optimizer, fitness) are its."""

    takes_rest = True

    def build(self, owner: Strategy, value, rest: dict) -> Strategy:
        value = self.validate(value)
        if isinstance(value, str):
            if value not in STRATEGIES:
                raise validation.unknown(f"{self.name} strategy", value, STRATEGIES.names())
            value = self.validate(get_strategy(value, **rest))
        elif rest:
            raise ValueError(
                f"pass hyperparameters to the {self.name} strategy, not to {type(owner).__name__}, "
                f"when {self.name} is a Strategy"
            )
        for key, shared in value.shared().items():
            setattr(owner, key, Strategy.keywords()[key].validate(shared))
        return value

    def plain(self, base: Strategy) -> dict:
        """The base by its registered name and its hyperparameters; itself where it has no name."""
        name = STRATEGIES.name_of(type(base), type(base).name)
        return {self.name: base} if name is None else {self.name: name, **base.hyperparameters()}

    def schema(self, given: dict) -> dict:
        """This row, after the keywords of the base strategy ``given`` names (or the default)."""
        base = given.get(self.name, self.default)
        known = isinstance(base, str) and base in STRATEGIES
        return {**(STRATEGIES.get(base).keywords() if known else {}), self.name: self}


def non_mixture(name: str, value):
    """A strategy (or its name) that is not itself a mixture."""
    if not isinstance(value, (str, Strategy)) or isinstance(value, GMM):
        raise TypeError(f"{name} must be a non-mixture Strategy or its name, got {value!r}")
    return value


class GMM(Strategy):
    """A K-component mixture population trained with another strategy's loss (``base``: ``"maxvar"``,
    ``"maxent"``, a registered name or a ``Strategy``). The loss is the base's, evaluated with the
    mixture's log-density; each component starts from its own random initialisation.
    """

    name = "gmm"
    base = BaseStrategy(
        "maxvar",
        str | Strategy,
        non_mixture,
        doc="the strategy each mode trains with (a name, whose hyperparameters are passed here, or a Strategy)",
    )
    components = Hyperparameter(2, int, validation.positive_int, doc="K, the number of equally likely modes")
    parts = ("base",)

    def __post_init__(self) -> None:
        super().__post_init__()
        per_component = group_size(self.mirrored)
        if self.population_size < per_component * self.components:
            pairs = " (a mirrored pair each)" if self.mirrored else ""
            raise ValueError(
                f"components must be at most population_size // {per_component} = {self.population_size // per_component} so that "
                f"each component can get samples{pairs}, got {self.components} components for population_size {self.population_size}"
            )

    @property
    def reads(self) -> tuple[str, ...]:
        """The base strategy's."""
        return self.base.reads

    def loss(self, outcome, log_prob):
        return self.base.loss(outcome, log_prob)

    def objective(self, outcome):
        return self.base.objective(outcome)

    def loss_memory(self, population_size: int, bc_dim: int) -> int:
        """The base's, plus the responsibilities of each sample for each component."""
        return super().loss_memory(population_size, bc_dim) + 3 * 8 * population_size * self.components

    def initial_means(
        self,
        init_mean: torch.Tensor,
        initializer: Callable[[int], torch.Tensor],
        rng: np.random.Generator,
        source_sigma: float | None,
    ) -> torch.Tensor:
        """Component 0 starts at ``init_mean``; the others at fresh random initialisations.

        Args:
            init_mean: the flat initial mean.
            initializer: ``initializer(k)`` gives component k's fresh random mean.
            rng: a seeded generator (read by ``GMMSplit``).
            source_sigma: the σ of the trained population the run starts from (read by ``GMMSplit``).

        Returns:
            The (K, dim) initial means.
        """
        return torch.stack([init_mean] + [initializer(k) for k in range(1, self.components)])

    def make_population(self, init_mean, noise, *, initializer=None, rng=None, source_sigma=None):
        means = self.initial_means(init_mean, initializer, rng, source_sigma)
        return GaussianMixture(means, self.sigma, noise, mirrored=self.mirrored)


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
