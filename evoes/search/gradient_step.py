"""One update of a search distribution from a generation's outcome, and the checks around it.

The strategy's loss through the population's log-density, backward, one optimizer step and
``strategy.update``, with the checks that name what broke when a number is not finite (the loss,
its gradient, the new mean) and, before a generation is evaluated, that what it starts from is finite.
"""

import numpy as np
import torch

from evoes.util import validation
from evoes.util.errors import EvaluationError
from evoes.populations import Samples
from evoes.strategies import Outcome, Strategy
from evoes.util.threads import on_driver_threads


@on_driver_threads
def step(
    strategy: Strategy, population, optimizer, outcome: Outcome, samples: Samples, generation: int
) -> tuple[float, float]:
    """The strategy's update from a generation's outcome; returns (loss, objective).

    Args:
        strategy: whose loss, objective and ``update`` are applied.
        population: the search distribution whose parameters the optimizer steps.
        optimizer: the strategy's optimizer over ``population.parameters()``.
        outcome: the samples' BCs and fitnesses.
        samples: the samples the outcome belongs to.
        generation: named in the errors.

    Raises:
        EvaluationError: naming the generation, if the loss, gradient or new mean is not finite.
    """
    log_prob = population.log_prob(samples)
    loss = strategy.loss(outcome, log_prob)
    if not torch.isfinite(loss):
        raise EvaluationError(
            f"generation {generation}: the {strategy.name} loss is not finite ({loss.item()})", generation=generation
        )
    objective = _objective(strategy, outcome, loss)
    optimizer.zero_grad()
    loss.backward()
    _check_update(
        strategy,
        optimizer,
        generation,
        "gradient",
        [p.grad for p in population.parameters() if p.grad is not None],
        loss,
    )
    try:
        optimizer.step()
    except RuntimeError as error:  # torch's own refusals, e.g. a step size that overflows float32
        raise EvaluationError(
            f"generation {generation}: the {type(optimizer).__name__} step failed under {strategy.name} "
            f"(lr {learning_rates(optimizer)}): {error}",
            generation=generation,
        ) from error
    _check_update(
        strategy, optimizer, generation, "population mean", [p.detach() for p in population.parameters()], loss
    )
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
    have changed since construction) are finite, so that no NaN is blamed on the fitness.

    Raises:
        EvaluationError: naming the generation and what is not finite.
        ValueError: an optimizer hyperparameter out of its range.
    """
    centers = population.centers()
    if not np.isfinite(centers).all():
        raise EvaluationError(
            f"generation {g}: the population mean is not finite ({int((~np.isfinite(centers)).sum())} "
            f"of {centers.size} values) before evaluation",
            generation=g,
        )
    for what, values in zip(("mean", "standard deviation"), obs_stats.snapshot()):
        if not np.isfinite(values).all():
            raise EvaluationError(
                f"env {env_name}: the observation {what} (of the observations recorded so far, which normalise the "
                f"policy's inputs) is not finite at generation {g}: {values.tolist()}",
                generation=g,
            )
    for i, group in enumerate(optimizer.param_groups):
        for key in ("lr", "weight_decay", "eps", "momentum", "dampening"):
            if key in group:
                validation.non_negative(f"optimizer param_groups[{i}]['{key}']", group[key])
        if "betas" in group:
            validation.sequence(
                f"optimizer param_groups[{i}]['betas']", group["betas"], validation.probability, length=2
            )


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
