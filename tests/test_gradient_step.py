"""One generation's update: a step, gradient, mean or observation statistic that is not finite is
named with its cause, not blamed on a hyperparameter that did not cause it."""

import pytest
import torch

from evoes import EvaluationError, StandardES, Trainer
from refusals import on_bad_env, raises, tiny

ENV = "evoes/InterferencePattern-v0"
NAN, INF = float("nan"), float("inf")


OPTIMIZER_CASES = [
    ("lr", NAN),
    ("lr", INF),
    ("lr", -1.0),
    ("weight_decay", NAN),
    ("weight_decay", -0.5),
    ("eps", NAN),
    ("betas", (0.9, 1.5)),
    ("betas", (NAN, 0.999)),
    ("lr", "0.1"),
]


@pytest.mark.parametrize("key,value", OPTIMIZER_CASES, ids=[f"{k}={v!r}" for k, v in OPTIMIZER_CASES])
def test_optimizer_hyperparameters_changed_by_the_user_are_named_not_blamed_on_the_lr_being_large(key, value):
    trainer = on_bad_env(tiny())
    trainer.optimizer.param_groups[0][key] = value
    error = raises((ValueError, TypeError), lambda: trainer.fit(1, progress=False), f"param_groups[0]['{key}']")
    assert "too large" not in str(error) and trainer.generation == 0


def test_a_finite_step_too_large_for_the_mean_names_the_lr_actually_used():
    trainer = Trainer(tiny(optimizer="sgd"), ENV, workers=0)
    trainer.optimizer.param_groups[0]["lr"] = 3e38  # the strategy's lr stays 0.05
    raises(
        EvaluationError,
        lambda: trainer.fit(1, progress=False),
        "population mean non-finite",
        "lr 3e+38 may be too large",
    )


@pytest.mark.parametrize("lr", [1e38, 3e38])
def test_a_step_torch_refuses_is_named_with_the_lr(lr):
    trainer = on_bad_env(tiny(lr=lr))
    error = raises(EvaluationError, lambda: trainer.fit(1, progress=False), "the Adam step failed", f"lr {lr}")
    assert isinstance(error.__cause__, RuntimeError) and trainer.generation == 0


class InfiniteGradient(StandardES):
    """A loss whose value is finite (0) but whose gradient is not (the derivative of √x at 0)."""

    def loss(self, outcome, log_prob):
        return torch.sqrt((log_prob - log_prob.detach()).sum())


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # the noise table's weighted sum of inf
def test_a_non_finite_gradient_of_a_finite_loss_is_not_blamed_on_the_lr():
    trainer = on_bad_env(InfiniteGradient(population_size=4))
    error = raises(
        EvaluationError, lambda: trainer.fit(1, progress=False), "the gradient is non-finite", "backward overflowed"
    )
    assert "lr" not in str(error)


@pytest.mark.parametrize(
    "field,value,words",
    [
        ("mean", INF, "observation mean"),
        ("mean", NAN, "observation mean"),
        ("var", INF, "observation standard deviation"),
        ("var", NAN, "observation standard deviation"),
    ],
)
def test_non_finite_observation_statistics_name_the_observations_not_the_fitness(field, value, words):
    trainer = on_bad_env(tiny(StandardES))
    getattr(trainer.obs_stats.rms, field)[1] = value
    error = raises(EvaluationError, lambda: trainer.fit(1, progress=False), "env BadEnv", words, "generation 0")
    assert "fitness" not in str(error)


def test_a_population_mean_made_non_finite_by_the_user_is_named_before_evaluation():
    trainer = on_bad_env(tiny(StandardES))
    with torch.no_grad():
        trainer.population.mean[0] = NAN
    error = raises(
        EvaluationError, lambda: trainer.fit(1, progress=False), "population mean is not finite", "before evaluation"
    )
    assert "fitness" not in str(error)
