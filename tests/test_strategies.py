"""Each strategy's gradient on a hand-made batch equals its formula written out by hand."""

import numpy as np
import pytest
import torch

from evoes import IsotropicGaussian, MaxEnt, MaxVar, NoiseTable, StandardES, get_strategy, register_strategy
from evoes.search.normalize import centered_ranks, whiten
from evoes.strategies import STRATEGIES, Outcome

N, DIM, SIGMA = 12, 4, 0.2


@pytest.fixture
def batch():
    population = IsotropicGaussian(torch.zeros(DIM), SIGMA, NoiseTable(5_000, seed=1))
    samples = population.sample(N, np.random.default_rng(5))
    eps = (population.parameters_of(samples) - population.mean.detach().numpy()) / SIGMA
    rng = np.random.default_rng(6)
    bc = torch.from_numpy(rng.normal(size=(N, 2)) * [3.0, 0.5] + [10.0, -2.0])
    fitness = torch.from_numpy(rng.normal(size=N))
    return population, samples, torch.from_numpy(eps).double(), Outcome(bc, fitness)


def gradient(strategy, population, samples, outcome):
    population.parameters()[0].grad = None
    strategy.loss(outcome, population.log_prob(samples)).backward()
    return population.parameters()[0].grad.double()


def test_standard_es_gradient(batch):
    population, samples, eps, outcome = batch
    ranks = centered_ranks(outcome.fitness)
    assert ranks.min() == -0.5 and ranks.max() == 0.5
    expected = -(ranks[:, None] * eps).sum(0) / (N * SIGMA)
    assert torch.allclose(gradient(StandardES(), population, samples, outcome), expected, atol=1e-5)


def test_maxvar_gradient(batch):
    population, samples, eps, outcome = batch
    b = (outcome.bc - outcome.bc.mean(0)) / outcome.bc.std(0, unbiased=False)
    expected = -((b**2).sum(1)[:, None] * eps).sum(0) / (N * SIGMA)
    assert torch.allclose(gradient(MaxVar(), population, samples, outcome), expected, atol=1e-5)


def test_maxvar_rank_normalizer(batch):
    population, samples, eps, outcome = batch
    b = centered_ranks(outcome.bc)
    expected = -((b**2).sum(1)[:, None] * eps).sum(0) / (N * SIGMA)
    assert torch.allclose(gradient(MaxVar(bc_normalizer="rank"), population, samples, outcome), expected, atol=1e-5)


@pytest.mark.parametrize("kernel,scale", [("gaussian", 2 * 1.5**2), ("authors", 1.5**2)])
def test_maxent_gradient(batch, kernel, scale):
    """∇ of E_i[log p_i] with p_i = (1/N) Σ_j K_ij: (1/Nσ) Σ_i log p_i ε_i + (1/N²σ) Σ_ij K_ij ε_j / p_i."""
    population, samples, eps, outcome = batch
    b = whiten(outcome.bc)
    k = torch.exp(-((b[:, None, :] - b[None, :, :]) ** 2).sum(-1) / scale)
    p = k.mean(1)
    expected = (torch.log(p)[:, None] * eps).sum(0) / (N * SIGMA) + ((k / p[:, None]) @ eps).sum(0) / (N**2 * SIGMA)
    strategy = MaxEnt(kernel_std=1.5, kernel=kernel)
    assert torch.allclose(gradient(strategy, population, samples, outcome), expected, atol=1e-5)


def test_whiten_gives_zero_mean_unit_std_and_handles_constants():
    x = torch.tensor([[1.0, 5.0], [2.0, 5.0], [4.0, 5.0]], dtype=torch.float64)
    w = whiten(x)
    assert torch.allclose(w[:, 0].mean(), torch.tensor(0.0, dtype=torch.float64), atol=1e-12)
    assert torch.allclose(w[:, 0].std(unbiased=False), torch.tensor(1.0, dtype=torch.float64))
    assert torch.all(w[:, 1] == 0)


def test_registry_comes_from_entry_points():
    from importlib.metadata import entry_points

    names = {ep.name for ep in entry_points(group="evoes.strategies")}
    assert {"standard", "maxvar", "maxent"} <= names
    assert isinstance(get_strategy("maxent", population_size=10), MaxEnt)
    assert isinstance(get_strategy("standard"), StandardES)
    with pytest.raises(ValueError, match="unknown strategy 'nope'"):
        get_strategy("nope")


def test_plugin_strategy_registers():
    class Novelty(MaxVar):
        name = "novelty-test"

    register_strategy("novelty-test", Novelty)
    try:
        assert isinstance(get_strategy("novelty-test"), Novelty)
    finally:
        STRATEGIES._items.pop("novelty-test")


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"sigma": 0.0}, "sigma must be positive"),
        ({"sigma": -1.0}, "sigma must be positive"),
        ({"population_size": 1, "mirrored": False}, "at least 2"),
        ({"population_size": 7}, "even with mirrored"),
        ({"lr": 0.0}, "lr must be positive"),
        ({"l2": -0.1}, "l2 must be non-negative"),
        ({"optimizer": "rmsprop"}, "optimizer must be one of"),
    ],
)
def test_bad_hyperparameters(kwargs, message):
    with pytest.raises(ValueError, match=message):
        MaxVar(**kwargs)


def test_bad_strategy_specific_hyperparameters():
    with pytest.raises(ValueError, match="kernel_std"):
        MaxEnt(kernel_std=0)
    with pytest.raises(ValueError, match="bc_normalizer"):
        MaxVar(bc_normalizer="zscore")
    with pytest.raises(TypeError, match="population_size must be an integer"):
        StandardES(population_size=10.5)
