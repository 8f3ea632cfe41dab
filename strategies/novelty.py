"""Novelty search ES (NS-ES) and its quality mixes NSR-ES / NSRA-ES (Conti et al., 2018)."""

import numpy as np
import torch

from evoes.util import validation
from evoes.search.expectation import expectation
from evoes.search.normalize import centered_ranks
from evoes.strategies.base import Outcome, Strategy
from evoes.strategies.hyperparameters import Hyperparameter


class NoveltyES(Strategy):
    """J(θ) = E_z[N̂(z)]: N(z) is the mean distance of B(z) to its ``k`` nearest neighbours in the
    archive, N̂ its centred ranks over the generation.

    The archive holds the population mean's BC of every past generation and of the current one.
    The trainer does not evaluate the unperturbed mean, so its BC is stood in for by the mean of
    the generation's BCs (with mirrored sampling and small σ, the BC of θ to first order).
    ``archive_samples`` > 0 also archives that many of each generation's sampled BCs, drawn at
    random with a generator seeded by (``seed``, generation). The archive is the strategy's state:
    ``state_dict``/``load_state_dict`` carry it through checkpoints.
    """

    name = "novelty"
    reads = ("bcs",)
    k = Hyperparameter(
        10, int, validation.positive_int, doc="nearest neighbours in the archive that novelty averages over"
    )
    archive_samples = Hyperparameter(
        0, int, validation.non_negative_int, doc="sampled BCs archived each generation besides the mean policy's"
    )
    seed = Hyperparameter(0, int, validation.non_negative_int, doc="seed of the draws of archived samples")

    def __post_init__(self) -> None:
        super().__post_init__()
        self._archive = torch.zeros(0, 0, dtype=torch.float64)
        self._generations = 0

    @property
    def archive(self) -> torch.Tensor:
        """The archived BCs, (A, D) float64, oldest first."""
        return self._archive

    def novelty(self, bc: torch.Tensor, references: torch.Tensor) -> torch.Tensor:
        """Mean Euclidean distance of each row of ``bc`` to its k nearest ``references``.

        Args:
            bc: (N, D) the samples' BCs.
            references: (R, D) the BCs novelty is measured against (the archive and the mean's
                stand-in, ``references(outcome)``); k is capped at R.

        Returns:
            The (N,) novelty of each sample.
        """
        k = min(self.k, references.shape[0])
        return torch.cdist(bc, references).topk(k, dim=1, largest=False).values.mean(dim=1)

    def references(self, outcome: Outcome) -> torch.Tensor:
        """The archive plus this generation's stand-in for the mean's BC."""
        self._check_dim(outcome.bc)
        return torch.cat([self._archive.reshape(-1, outcome.bc.shape[1]), outcome.bc.mean(dim=0, keepdim=True)])

    def loss(self, outcome: Outcome, log_prob: torch.Tensor) -> torch.Tensor:
        novelty = self.novelty(outcome.bc, self.references(outcome))
        return -expectation(centered_ranks(novelty), log_prob)

    def objective(self, outcome: Outcome) -> float:
        """The generation's mean novelty against the archive."""
        return float(self.novelty(outcome.bc, self.references(outcome)).mean())

    def update(self, outcome: Outcome) -> None:
        added = [outcome.bc.mean(dim=0, keepdim=True)]
        if self.archive_samples:
            rng = np.random.default_rng([self.seed, self._generations])
            rows = rng.choice(outcome.bc.shape[0], size=min(self.archive_samples, outcome.bc.shape[0]), replace=False)
            added.append(outcome.bc[torch.from_numpy(np.sort(rows))])
        self._check_dim(outcome.bc)
        self._archive = torch.cat([self._archive.reshape(-1, outcome.bc.shape[1]), *[a.double() for a in added]])
        self._generations += 1

    def state_dict(self) -> dict:
        return {"archive": self._archive.clone(), "generations": self._generations}

    def load_state_dict(self, state: dict) -> None:
        missing = {"archive", "generations"} - set(state)
        if missing:
            raise ValueError(f"{type(self).__name__} state lacks {sorted(missing)}")
        self._archive = torch.as_tensor(state["archive"], dtype=torch.float64).clone()
        self._generations = int(state["generations"])

    def _check_dim(self, bc: torch.Tensor) -> None:
        if self._archive.numel() and self._archive.shape[1] != bc.shape[1]:
            raise ValueError(
                f"the BCs have {bc.shape[1]} values but the novelty archive holds {self._archive.shape[1]}-value BCs"
            )


class NSRES(NoveltyES):
    """J(θ) = E_z[w f̂(z) + (1 - w) N̂(z)]: centred-rank fitness and novelty mixed by ``fitness_weight`` w.

    Fixed w is NSR-ES (Conti et al. use w = 0.5). With ``adaptive=True`` it is NSRA-ES: w starts at
    ``fitness_weight``, rises by ``weight_step`` whenever the generation's mean fitness (the stand-in
    for the mean policy's fitness) beats the best so far (the first generation sets the best), and falls by ``weight_step`` after
    ``patience`` generations without such an improvement.
    """

    name = "nsr"
    reads = ("bcs", "fitness")
    fitness_weight = Hyperparameter(
        0.5, float, validation.probability, doc="w: the loss is w·fitness + (1 - w)·novelty"
    )
    adaptive = Hyperparameter(False, bool, validation.boolean, doc="adapt w as NSRA-ES does")
    weight_step = Hyperparameter(0.05, float, validation.probability, doc="how much an adaptive w moves at a time")
    patience = Hyperparameter(
        10, int, validation.positive_int, doc="generations without improvement before an adaptive w falls"
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        self._weight = self.fitness_weight
        self._best = -np.inf
        self._stagnant = 0

    @property
    def weight(self) -> float:
        """The current fitness weight w."""
        return self._weight

    def loss(self, outcome: Outcome, log_prob: torch.Tensor) -> torch.Tensor:
        novelty = self.novelty(outcome.bc, self.references(outcome))
        w = self._weight
        return -expectation(w * centered_ranks(outcome.fitness) + (1 - w) * centered_ranks(novelty), log_prob)

    def objective(self, outcome: Outcome) -> float:
        """w × mean fitness + (1 - w) × mean novelty, with the current w."""
        return self._weight * float(outcome.fitness.mean()) + (1 - self._weight) * super().objective(outcome)

    def update(self, outcome: Outcome) -> None:
        super().update(outcome)
        if not self.adaptive:
            return
        fitness = float(outcome.fitness.mean())
        if fitness > self._best:
            if np.isfinite(self._best):
                self._weight = min(1.0, self._weight + self.weight_step)
            self._best, self._stagnant = fitness, 0
        else:
            self._stagnant += 1
            if self._stagnant >= self.patience:
                self._weight, self._stagnant = max(0.0, self._weight - self.weight_step), 0

    def state_dict(self) -> dict:
        return {**super().state_dict(), "weight": self._weight, "best": self._best, "stagnant": self._stagnant}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self._weight, self._best, self._stagnant = float(state["weight"]), float(state["best"]), int(state["stagnant"])
