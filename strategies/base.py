"""What every strategy shares: declared hyperparameters, an optimizer, and a loss to minimise."""

import inspect
from dataclasses import dataclass
from functools import partial
from typing import Callable

import numpy as np
import torch

from evoes.util import validation
from evoes.search.noise_table import NoiseTable
from evoes.populations import IsotropicGaussian, Population
from evoes.populations.base import groups
from evoes.strategies.hyperparameters import Hyperparameter, declare

OPTIMIZERS = ("adam", "sgd")


@dataclass
class Outcome:
    """Per-sample results of one generation, as the strategy's loss sees them.

    Attributes:
        bc: (N, D) float64 behaviour characteristics, one row per sample.
        fitness: (N,) float64 fitnesses, larger is better.
    """

    bc: torch.Tensor
    fitness: torch.Tensor


class Strategy:
    """Hyperparameters plus ``loss(outcome, log_prob)``, a surrogate to minimise with autograd.

    ``population_size``, ``sigma`` (fixed), ``lr`` and ``l2`` (Adam's coupled weight decay, as in
    the authors' code) are shared by all strategies; ``fitness`` names the behaviour (or gives the
    callable of an episode) reported as fitness, the episode return by default.

    A subclass declares its own hyperparameters as ``Hyperparameter`` class attributes (see
    ``evoes.strategies.hyperparameters``) and sets up anything derived from them in
    ``__post_init__``. A strategy made of others names them in ``parts``: their ``update``, state
    and loss memory are its own.
    """

    name = "strategy"
    #: What the loss reads of a generation's results: ``AskTell.tell`` requires these (a strategy of
    #: your own reads both unless it says otherwise).
    reads: tuple[str, ...] = ("bcs", "fitness")
    population_size = Hyperparameter(
        1000, int, partial(validation.integer, minimum=2), doc="samples drawn each generation (even when mirrored)"
    )
    sigma = Hyperparameter(
        0.02, float, validation.finite_positive, doc="the fixed standard deviation of the perturbations"
    )
    lr = Hyperparameter(0.01, float, validation.finite_positive, doc="the optimizer's learning rate")
    l2 = Hyperparameter(
        0.0, float, validation.non_negative, doc="weight decay of the mean (Adam's coupled weight_decay)"
    )
    mirrored = Hyperparameter(
        True, bool, validation.boolean, doc="draw perturbations in pairs ε, -ε (antithetic sampling)"
    )
    optimizer = Hyperparameter(
        "adam",
        str,
        partial(validation.one_of, choices=OPTIMIZERS),
        doc='"adam" (the paper) or "sgd" (plain gradient ascent, as the authors\' interference code)',
    )
    fitness = Hyperparameter(
        None,
        str | Callable | None,
        partial(validation.optional, partial(validation.callable_or_name, what="a behaviour name")),
        doc="the behaviour reported (and, for Standard ES, maximised) as fitness; the episode return if None",
    )

    #: The number of components of the population the strategy trains (a mixture's K).
    components = 1
    #: Whether the strategy starts from a trained population (``Trainer(init_from=...)``).
    requires_source = False
    #: Attributes holding the strategies this one is made of.
    parts: tuple[str, ...] = ()

    def __init__(self, **hyperparameters):
        """Check each declared hyperparameter (its default where none is given) and keep it under
        its name, then ``__post_init__``."""
        rows = type(self)._assigned
        rest = {key: value for key, value in hyperparameters.items() if key not in rows}
        if rest and not any(row.takes_rest for row in rows.values()):
            name = next(iter(rest))
            raise TypeError(
                f"{type(self).__name__}() got an unexpected keyword argument {name!r}"
                f"{validation.suggestion(name, type(self)._rows)}"
            )
        for key, row in rows.items():
            value = hyperparameters.get(key, row.default)
            setattr(self, key, row.build(self, value, rest) if row.takes_rest else row.validate(value))
        self.__post_init__()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        cls._rows, cls._assigned = declare(cls, super(cls, cls)._rows, super(cls, cls)._assigned)

    def __post_init__(self) -> None:
        """Checks across hyperparameters, once each has passed its own; state derived from them."""
        groups(self.population_size, self.mirrored, "population_size")

    @classmethod
    def keywords(cls, given: dict | None = None) -> dict[str, Hyperparameter]:
        """The keywords ``cls(**given)`` accepts, by name: its hyperparameters and, where one is a
        base strategy (a mixture's), those of the base that ``given`` names (or the default)."""
        keywords = {}
        for row in cls._rows.values():
            keywords.update(row.schema(given or {}))
        return keywords

    def arguments(self) -> dict:
        """Every constructor keyword with the value this strategy holds, as objects (a callable
        fitness, a mixture's base as a ``Strategy``): ``type(s)(**s.arguments())`` rebuilds it in
        this process. Files take ``hyperparameters()``, a mixture's base takes ``shared()``."""
        return {key: getattr(self, key) for key in type(self)._rows if hasattr(self, key)}

    def hyperparameters(self) -> dict:
        """``arguments()`` as plain values: a callable by its name, a base strategy by its
        registered name followed by its own hyperparameters (as ``GMM(base="maxent", sigma=...)``
        takes them), so that ``type(s)(**s.hyperparameters())`` builds it again."""
        values = {}
        for key, value in self.arguments().items():
            values.update(type(self)._rows[key].plain(value))
        return values

    def shared(self) -> dict:
        """Only the hyperparameters every strategy has (population size, σ, optimizer, lr, l2,
        mirroring, fitness), as this one holds them: what a mixture's base hands its owner."""
        return {key: getattr(self, key) for key in Strategy._rows}

    def make_population(
        self,
        init_mean: torch.Tensor,
        noise: NoiseTable,
        *,
        initializer: Callable[[int], torch.Tensor] | None = None,
        rng: np.random.Generator | None = None,
        source_sigma: float | None = None,
    ) -> Population:
        """The search distribution this strategy trains, centred on ``init_mean``.

        Mixture strategies also get ``initializer(k)`` (a fresh random initialisation), a seeded
        ``rng`` and the σ of the population they start from, if any.

        Args:
            init_mean: the flat initial mean (float32).
            noise: the ``NoiseTable`` the population's perturbations are read from.
            initializer: ``initializer(k)`` gives k fresh random initial means (mixtures only).
            rng: a seeded ``numpy.random.Generator`` (mixtures only).
            source_sigma: the σ of the trained population the run starts from, if any.

        Returns:
            The ``Population`` to train: here an ``IsotropicGaussian`` with this strategy's
                ``sigma`` and ``mirrored``.
        """
        return IsotropicGaussian(init_mean, self.sigma, noise, mirrored=self.mirrored)

    def make_optimizer(self, params) -> torch.optim.Optimizer:
        """Adam or SGD with ``lr`` and ``l2``, checked again: they may have been set since construction."""
        lr, l2 = validation.finite_positive("lr", self.lr), validation.non_negative("l2", self.l2)
        if validation.one_of("optimizer", self.optimizer, OPTIMIZERS) == "adam":
            return torch.optim.Adam(params, lr=lr, weight_decay=l2)
        return torch.optim.SGD(params, lr=lr, weight_decay=l2)

    def loss(self, outcome: Outcome, log_prob: torch.Tensor) -> torch.Tensor:
        """The surrogate whose gradient descent is this strategy's update.

        Args:
            outcome: the generation's per-sample BCs and fitnesses.
            log_prob: (N,) the samples' log-density under the population, carrying its gradient.

        Returns:
            A scalar tensor to minimise (its forward value estimates -J for the strategies built
                on ``expectation``).
        """
        raise NotImplementedError

    @torch.no_grad()
    def objective(self, outcome: Outcome) -> float:
        """J on this generation's samples, as the paper defines it, for the logs (no surrogate).

        By default the loss's forward value negated: ``expectation`` is the sample mean there, so
        for a loss made of it that is the plain estimate of -J. Strategies whose loss normalises
        away what J measures (MaxVar, Standard ES) override this."""
        return -float(self.loss(outcome, torch.zeros(len(outcome.fitness), dtype=torch.float64)))

    def _parts(self) -> dict:
        return {key: getattr(self, key) for key in self.parts}

    def update(self, outcome: Outcome) -> None:
        """Called after each generation's optimizer step; a strategy with state (an archive) grows
        it here. By default the parts' updates."""
        for part in self._parts().values():
            part.update(outcome)

    def state_dict(self) -> dict:
        """The strategy's own state (tensors, arrays, numbers), saved with the checkpoint: none, or
        its parts' (one part's as its own; several parts', each that has any under its name)."""
        states = {key: part.state_dict() for key, part in self._parts().items()}
        if len(states) == 1:
            return next(iter(states.values()))
        return {key: state for key, state in states.items() if state}

    def load_state_dict(self, state: dict) -> None:
        parts = self._parts()
        if len(parts) == 1:
            return next(iter(parts.values())).load_state_dict(state)
        unknown = sorted(set(state) - set(parts))
        if unknown:
            raise ValueError(f"{type(self).__name__} keeps no state, but was given {unknown}")
        for key, part in parts.items():
            part.load_state_dict(state.get(key, {}))

    def loss_memory(self, population_size: int, bc_dim: int) -> int:
        """Bytes ``loss`` and its backward allocate at least: here a few float64 copies of the
        BCs (normalised, squared) and of the per-sample values, or the parts' together; checked
        before the first generation.

        Args:
            population_size: the samples N of a generation.
            bc_dim: the BC's width D.

        Returns:
            A lower bound, in bytes.
        """
        parts = self._parts().values()
        if parts:
            return sum(part.loss_memory(population_size, bc_dim) for part in parts)
        return 8 * population_size * (3 * bc_dim + 4)

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.hyperparameters().items())
        return f"{type(self).__name__}({args})"


Strategy._rows, Strategy._assigned = declare(Strategy, {}, {})
Strategy.__init__.__signature__ = inspect.Signature(
    [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD), *Strategy.__signature__.parameters.values()]
)
