"""Each strategy's gradient on a hand-made batch equals its formula written out by hand, and each
hyperparameter of the wrong type or out of range is refused at construction, naming it."""

import re

import numpy as np
import pytest
import torch

from evoes import (
    GMM,
    NSRES,
    GMMSplit,
    IsotropicGaussian,
    MaxEnt,
    MaxVar,
    NoiseTable,
    NoveltyES,
    QualityEvolvability,
    StandardES,
    Trainer,
    get_strategy,
    register_strategy,
)
from evoes.search.normalize import centered_ranks, whiten
from evoes.strategies import STRATEGIES, Outcome
from refusals import raises, tiny

ENV = "evoes/InterferencePattern-v0"
NAN, INF = float("nan"), float("inf")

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


def _numbers(name, *, positive=True, integer=False):
    bad_type = [True, False, np.bool_(True), "1", "0.1", None, [1], (1,), 1 + 2j, torch.tensor([1.0, 2.0])]
    if integer:
        bad_type += [16.0, 2.5, np.float64(4.0)]
    bad_value = [-1, -(10**6)] + ([0] if positive else []) + ([] if integer else [NAN, INF, -INF, np.float32("nan")])
    return [(name, v, TypeError) for v in bad_type] + [(name, v, ValueError) for v in bad_value]


STRATEGY_CASES = (
    _numbers("population_size", integer=True)
    + [("population_size", 1, ValueError), ("population_size", 7, ValueError)]
    + _numbers("sigma")
    + _numbers("lr")
    + _numbers("l2", positive=False)
    + [("mirrored", v, TypeError) for v in ("no", "yes", 0, 1, None, [True], np.int64(1))]
    + [("optimizer", v, ValueError) for v in ("adma", "Adam", "rmsprop", "")]
    + [("optimizer", v, TypeError) for v in (None, 1, torch.optim.Adam)]
    + [("fitness", v, TypeError) for v in (1, 1.5, [1], b"final_x")]
)


@pytest.mark.parametrize("name,value,error", STRATEGY_CASES, ids=[f"{n}={v!r}"[:40] for n, v, _ in STRATEGY_CASES])
def test_shared_hyperparameter_refused(name, value, error):
    kwargs = {"population_size": 8, name: value}
    message = str(raises(error, lambda: MaxVar(**kwargs), name))
    shown = [repr(value), str(value)] + ([str(float(value))] if isinstance(value, (int, float, np.floating)) else [])
    assert isinstance(value, (torch.Tensor, type)) or any(text in message for text in shown), message


SPECIFIC_CASES = (
    [(MaxEnt, "kernel_std", v, e) for _, v, e in _numbers("kernel_std")]
    + [(MaxEnt, "kernel", v, ValueError) for v in ("gausian", "Gaussian", "authours", "rbf")]
    + [(MaxEnt, "kernel", v, TypeError) for v in (None, 1.0)]
    + [(cls, "bc_normalizer", v, ValueError) for cls in (MaxVar, MaxEnt) for v in ("whitten", "ranks", "zscore")]
    + [(cls, "bc_normalizer", v, TypeError) for cls in (MaxVar, MaxEnt) for v in (None, 0)]
    + [(GMM, "components", v, e) for _, v, e in _numbers("components", integer=True)]
    + [(GMM, "base", v, ValueError) for v in ("maxnet", "max_var")]
    + [(GMM, "base", v, TypeError) for v in (1, GMM(population_size=8))]
)


@pytest.mark.parametrize(
    "cls,name,value,error", SPECIFIC_CASES, ids=[f"{c.__name__}-{n}={v!r}"[:40] for c, n, v, _ in SPECIFIC_CASES]
)
def test_strategy_specific_argument_refused(cls, name, value, error):
    raises(error, lambda: cls(population_size=8, **{name: value}), "base" if name == "base" else name)


STRATEGY_ARGUMENT_CASES = (
    [(NoveltyES, "k", v, TypeError) for v in ("3", 3.0, True, None, np.float64(3))]
    + [(NoveltyES, "k", v, ValueError) for v in (0, -1)]
    + [(NoveltyES, "archive_samples", v, TypeError) for v in ("1", 1.5, False)]
    + [(NoveltyES, "archive_samples", -1, ValueError)]
    + [(NoveltyES, "seed", v, TypeError) for v in (True, "0", 0.0)]
    + [(NoveltyES, "seed", -1, ValueError)]
    + [(NSRES, name, v, ValueError) for name in ("fitness_weight", "weight_step") for v in (1.5, -0.1, NAN, INF)]
    + [(NSRES, name, v, TypeError) for name in ("fitness_weight", "weight_step") for v in ("0.5", True, None)]
    + [(NSRES, "patience", v, e) for v, e in ((0, ValueError), (-2, ValueError), (1.5, TypeError), ("3", TypeError))]
    + [(NSRES, "adaptive", v, TypeError) for v in ("yes", 1, 0, None)]
    + [(QualityEvolvability, "weight", v, ValueError) for v in (INF, NAN, -1.0, -INF)]
    + [(QualityEvolvability, "weight", v, TypeError) for v in ("1", True, None, [1.0])]
    + [(QualityEvolvability, "evolvability", v, ValueError) for v in ("maxnet", "novelty")]
    + [(QualityEvolvability, "evolvability", v, TypeError) for v in (1, None)]
    + [(QualityEvolvability, "kernel_std", v, ValueError) for v in (0.0, -1.0, INF, NAN)]
    + [(QualityEvolvability, "kernel_std", v, TypeError) for v in ("1", True)]
    + [(QualityEvolvability, "kernel", v, ValueError) for v in ("rbf", "Gaussian")]
    + [(QualityEvolvability, "bc_normalizer", v, ValueError) for v in ("whitten", "z")]
    + [(QualityEvolvability, "bc_normalizer", v, TypeError) for v in (None, 0)]
)


@pytest.mark.parametrize(
    "cls,name,value,error",
    STRATEGY_ARGUMENT_CASES,
    ids=[f"{c.__name__}-{n}={v!r}"[:50] for c, n, v, _ in STRATEGY_ARGUMENT_CASES],
)
def test_novelty_and_quality_arguments_refused_in_validation_words(cls, name, value, error):
    message = str(raises(error, lambda: cls(population_size=8, **{name: value}), name))
    assert re.search(
        r"must be (an integer|a real number|positive|non-negative|a probability|True or False|a finite|one of)", message
    )


@pytest.mark.parametrize("evolvability", ["maxvar", "maxent"])
def test_novelty_and_quality_accept_numpy_numbers(evolvability):
    assert NoveltyES(k=np.int64(3), archive_samples=np.int32(2), seed=np.uint8(1)).k == 3
    nsr = NSRES(
        fitness_weight=np.float64(0.25), weight_step=np.float32(0.5), patience=np.int64(3), adaptive=np.bool_(True)
    )
    assert (nsr.fitness_weight, nsr.weight_step, nsr.patience, nsr.adaptive) == (0.25, 0.5, 3, True)
    quality = QualityEvolvability(evolvability=evolvability, weight=np.float64(2.0), kernel_std=np.float32(0.5))
    assert type(quality.weight) is float and quality.weight == 2.0 and quality.kernel_std == 0.5


MIXTURE_CASES = [
    lambda: GMM(population_size=4, components=3),
    lambda: GMM(population_size=6, components=4),
    lambda: GMM(population_size=8, components=5, base="maxent"),
    lambda: GMM(population_size=3, mirrored=False, components=4),
    lambda: GMMSplit(population_size=4, components=3),
    lambda: GMM(base=MaxVar(population_size=4), components=3),
    lambda: GMM(population_size=2, components=2),
]


@pytest.mark.parametrize("make", MIXTURE_CASES)
def test_mixture_with_more_components_than_the_population_can_sample_is_refused(make):
    raises(ValueError, make, "components", "population_size", "each component can get samples")


def test_mixture_with_enough_samples_per_component_is_accepted():
    assert GMM(population_size=4, components=2).components == 2
    assert GMM(population_size=3, mirrored=False, components=3).components == 3


@pytest.mark.parametrize(
    "name,value,error",
    [
        ("lr", NAN, ValueError),
        ("lr", -0.1, ValueError),
        ("lr", "0.1", TypeError),
        ("l2", INF, ValueError),
        ("optimizer", "adamw", ValueError),
    ],
)
def test_strategy_hyperparameters_set_after_construction_are_checked_when_the_optimizer_is_made(name, value, error):
    strategy = tiny()
    setattr(strategy, name, value)
    message = str(raises(error, lambda: Trainer(strategy, ENV, workers=0), name))
    assert "Invalid" not in message  # not torch's own words
