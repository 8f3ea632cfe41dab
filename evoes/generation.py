"""One generation's draws and update, shared by ``Trainer`` and ``AskTell``.

Both take their random numbers from the same streams in the same order (the samples, then the
env seeds, then the draws that pick the rollouts recorded for the observation statistics) and
update with the same steps (loss, backward, optimizer step, ``strategy.update``), so ask/tell with
the trainer's BCs and fitnesses gives the trainer's run bit for bit.
"""

from dataclasses import dataclass

import numpy as np
import torch

from evoes.errors import EvaluationError
from evoes.populations import Samples
from evoes.strategies import Outcome, Strategy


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
    """A generation's samples, their env seeds (mirrored pairs share one) and the rollouts whose
    states feed the observation statistics."""

    samples: Samples
    env_seeds: np.ndarray
    record: np.ndarray


def draw_samples(population, strategy: Strategy, n: int, rng: np.random.Generator) -> tuple[Samples, np.ndarray]:
    """``n`` samples of ``population`` and their env seeds."""
    samples = population.sample(n, rng)
    if strategy.mirrored:
        env_seeds = np.repeat(rng.integers(0, 2**31 - 1, n // 2), 2)
    else:
        env_seeds = rng.integers(0, 2**31 - 1, n)
    return samples, env_seeds


def draw(population, strategy: Strategy, rng: np.random.Generator, record_probability: float) -> Draw:
    """A generation's draws, in the order every driver takes them (the record draws are taken even
    when nothing is recorded, so the stream stays the same)."""
    n = strategy.population_size
    samples, env_seeds = draw_samples(population, strategy, n, rng)
    return Draw(samples, env_seeds, rng.random(n) < record_probability)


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
    _check_update(strategy, generation, "gradient", [p.grad for p in population.parameters() if p.grad is not None])
    optimizer.step()
    _check_update(strategy, generation, "population mean", [p.detach() for p in population.parameters()])
    strategy.update(outcome)
    return loss.item(), objective


def _objective(strategy: Strategy, outcome: Outcome, loss: torch.Tensor) -> float:
    """The strategy's objective, before ``update`` (an archive must not see this generation yet).
    The default objective is the loss's forward value negated, bit for bit: no second pass."""
    if type(strategy).objective is Strategy.objective:
        return -loss.item()
    return strategy.objective(outcome)


def _check_update(strategy: Strategy, g: int, what: str, tensors) -> None:
    """Raise, naming the generation, if the gradient or the updated mean is not finite."""
    bad = sum(int((~torch.isfinite(t)).sum()) for t in tensors)
    if bad:
        size = sum(t.numel() for t in tensors)
        happened = "the gradient is" if what == "gradient" else "the update made the population mean"
        raise EvaluationError(
            f"generation {g}: {happened} non-finite under {strategy.name} ({bad} of {size} values; "
            f"lr {strategy.lr} may be too large); nothing was saved over the last checkpoint",
            generation=g,
        )
