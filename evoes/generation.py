"""One generation's draws and update, shared by ``Trainer`` and ``AskTell``.

Both take their random numbers from the same streams in the same order (the samples, then the
env seeds, then the draws that pick the rollouts recorded for the observation statistics) and
update with the same steps (loss, backward, optimizer step, ``strategy.update``), so ask/tell with
the trainer's BCs and fitnesses gives the trainer's run bit for bit.
"""

from dataclasses import dataclass

import numpy as np
import torch

from evoes import validation
from evoes.errors import EvaluationError
from evoes.populations import Samples
from evoes.strategies import Outcome, Strategy
from evoes.threads import on_driver_threads


@dataclass
class Streams:
    """The random streams a seed gives: the generations' draws, the noise table's seed, the
    policy's initialisation and a mixture's initial means."""

    rng: np.random.Generator
    noise_seed: int
    init_rng: np.random.Generator
    mixture_rng: np.random.Generator


def streams(seed: int) -> Streams:
    sequences = np.random.SeedSequence(seed).spawn(3)
    return Streams(
        rng=np.random.default_rng(sequences[0]),
        noise_seed=int(sequences[1].generate_state(1)[0]),
        init_rng=np.random.default_rng(sequences[2]),
        mixture_rng=np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(7,))),
    )


def noise_table_size(given: int | None, num_params: int) -> int:
    """``given``, else the default table: 1,000 values a parameter within [2**20, 2**25], and at
    least 4 a parameter; refused if smaller than the parameters."""
    size = given or max(min(max(1000 * num_params, 2**20), 2**25), 4 * num_params)
    if size < num_params:
        raise ValueError(f"noise_table_size must be at least the policy's {num_params} parameters, got {size}")
    return size


@dataclass
class Draw:
    """A generation's samples (their env seeds with them: mirrored pairs share one) and the
    rollouts whose states feed the observation statistics."""

    samples: Samples
    record: np.ndarray

    @property
    def env_seeds(self) -> np.ndarray:
        return self.samples.env_seed


def sample(population, n: int, rng: np.random.Generator) -> Samples:
    """``n`` samples of ``population``, any ``n``: whole groups (mirrored pairs) are drawn, the
    last cut short, so the first ``n`` are those of the next even draw (``sample_behaviors``)."""
    size = population.group_size
    return population.sample(-(-n // size) * size, rng).subset(np.arange(n))


@on_driver_threads
def draw(population, strategy: Strategy, rng: np.random.Generator, record_probability: float) -> Draw:
    """A generation's draws, in the order every driver takes them (the record draws are taken even
    when nothing is recorded, so the stream stays the same)."""
    n = strategy.population_size
    return Draw(population.sample(n, rng), rng.random(n) < record_probability)


@on_driver_threads
def update(strategy: Strategy, population, optimizer, outcome: Outcome, samples: Samples, generation: int) -> tuple[float, float]:
    """The strategy's update from a generation's outcome: its loss through the population's
    log-density, one optimizer step and ``strategy.update``; returns (loss, objective). Raises an
    ``EvaluationError`` naming the generation if the loss, gradient or new mean is not finite."""
    log_prob = population.log_prob(samples)
    loss = strategy.loss(outcome, log_prob)
    if not torch.isfinite(loss):
        raise EvaluationError(f"generation {generation}: the {strategy.name} loss is not finite ({loss.item()})", generation=generation)
    objective = _objective(strategy, outcome, loss)
    optimizer.zero_grad()
    loss.backward()
    _check_update(strategy, optimizer, generation, "gradient", [p.grad for p in population.parameters() if p.grad is not None], loss)
    try:
        optimizer.step()
    except RuntimeError as error:  # torch's own refusals, e.g. a step size that overflows float32
        raise EvaluationError(f"generation {generation}: the {type(optimizer).__name__} step failed under {strategy.name} "
                              f"(lr {learning_rates(optimizer)}): {error}", generation=generation) from error
    _check_update(strategy, optimizer, generation, "population mean", [p.detach() for p in population.parameters()], loss)
    strategy.update(outcome)
    return loss.item(), objective


def _objective(strategy: Strategy, outcome: Outcome, loss: torch.Tensor) -> float:
    """The strategy's objective, before ``update`` (an archive must not see this generation yet).
    The default objective is the loss's forward value negated, bit for bit: no second pass."""
    if type(strategy).objective is Strategy.objective:
        return -loss.item()
    return strategy.objective(outcome)


def check_start(population, obs_stats, optimizer, env_name: str, g: int) -> None:
    """Before generation ``g`` is evaluated: the population mean, the observation statistics the
    policy's inputs are normalised with and the optimizer's hyperparameters (which the user may
    have changed since construction) are finite, so that no NaN is blamed on the fitness."""
    centers = population.centers()
    if not np.isfinite(centers).all():
        raise EvaluationError(f"generation {g}: the population mean is not finite ({int((~np.isfinite(centers)).sum())} "
                              f"of {centers.size} values) before evaluation", generation=g)
    for what, values in zip(("mean", "standard deviation"), obs_stats.snapshot()):
        if not np.isfinite(values).all():
            raise EvaluationError(
                f"env {env_name}: the observation {what} (of the observations recorded so far, which normalise the "
                f"policy's inputs) is not finite at generation {g}: {values.tolist()}", generation=g)
    for i, group in enumerate(optimizer.param_groups):
        for key in ("lr", "weight_decay", "eps", "momentum", "dampening"):
            if key in group:
                validation.non_negative(f"optimizer param_groups[{i}]['{key}']", group[key])
        if "betas" in group:
            validation.sequence(f"optimizer param_groups[{i}]['betas']", group["betas"], validation.probability, length=2)


def learning_rates(optimizer) -> str:
    """The learning rates the optimizer steps with (the user may have changed the strategy's)."""
    return ", ".join(map(str, sorted({float(group["lr"]) for group in optimizer.param_groups})))


def _check_update(strategy: Strategy, optimizer, g: int, what: str, tensors, loss: torch.Tensor) -> None:
    """Raise, naming the generation, if the gradient or the updated mean is not finite: the
    gradient of a finite loss overflowed in its backward; a finite step that made the mean
    non-finite was too large for it."""
    bad = sum(int((~torch.isfinite(t)).sum()) for t in tensors)
    if bad:
        size = sum(t.numel() for t in tensors)
        if what == "gradient":
            happened, cause = "the gradient is", f"the loss {loss.item():.6g} is finite, so its backward overflowed"
        else:
            happened, cause = "the update made the population mean", f"lr {learning_rates(optimizer)} may be too large"
        raise EvaluationError(
            f"generation {g}: {happened} non-finite under {strategy.name} ({bad} of {size} values; "
            f"{cause}); nothing was saved over the last checkpoint",
            generation=g,
        )
