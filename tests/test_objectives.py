"""Novelty search, NSR(A)-ES and quality-with-evolvability: gradients against hand-computed
score-function estimates, archive state through checkpoints, registration and bad input."""

import numpy as np
import pytest
import torch

from evoes import (
    IsotropicGaussian,
    MaxEnt,
    MaxVar,
    NoiseTable,
    NoveltyES,
    NSRES,
    QualityEvolvability,
    StandardES,
    Trainer,
    get_strategy,
)
from evoes.strategies import Outcome

N, DIM, SIGMA = 12, 4, 0.2
ENV = "evoes/InterferencePattern-v0"


@pytest.fixture
def batch():
    population = IsotropicGaussian(torch.zeros(DIM), SIGMA, NoiseTable(5_000, seed=3))
    samples = population.sample(N, np.random.default_rng(11))
    eps = (population.parameters_of(samples) - population.mean.detach().numpy()) / SIGMA
    rng = np.random.default_rng(12)
    bc = rng.normal(size=(N, 2)) * [3.0, 0.5] + [10.0, -2.0]
    fitness = rng.normal(size=N)
    archive = rng.normal(size=(5, 2)) * 2.0 + [10.0, -2.0]
    return population, samples, eps.astype(np.float64), bc, fitness, archive


def gradient(strategy, population, samples, bc, fitness):
    population.parameters()[0].grad = None
    strategy.loss(Outcome(torch.from_numpy(bc), torch.from_numpy(fitness)), population.log_prob(samples)).backward()
    return population.parameters()[0].grad.double().numpy()


def ranks(x):
    """Centred ranks in [-0.5, 0.5], written out in numpy."""
    out = np.empty(len(x))
    out[np.argsort(x, kind="stable")] = np.arange(len(x))
    return out / (len(x) - 1) - 0.5


def hand_novelty(bc, archive, k):
    references = np.vstack([archive, bc.mean(axis=0)])
    distances = np.sqrt(((bc[:, None, :] - references[None, :, :]) ** 2).sum(-1))
    return np.sort(distances, axis=1)[:, :k].mean(axis=1)


def score_function(weights, eps):
    """∇θ of -(1/N) Σᵢ wᵢ L(zᵢ): -(1/Nσ) Σᵢ wᵢ εᵢ."""
    return -(weights[:, None] * eps).sum(0) / (len(weights) * SIGMA)


def with_archive(strategy, archive):
    strategy.load_state_dict(
        {**strategy.state_dict(), "archive": torch.from_numpy(archive), "generations": len(archive)}
    )
    return strategy


@pytest.mark.parametrize("k", [1, 3, 50])
def test_novelty_gradient(batch, k):
    population, samples, eps, bc, fitness, archive = batch
    novelty = hand_novelty(bc, archive, min(k, len(archive) + 1))
    strategy = with_archive(NoveltyES(k=k), archive)
    assert np.allclose(
        gradient(strategy, population, samples, bc, fitness), score_function(ranks(novelty), eps), atol=1e-5
    )
    assert strategy.objective(Outcome(torch.from_numpy(bc), torch.from_numpy(fitness))) == pytest.approx(novelty.mean())


@pytest.mark.parametrize("w", [0.0, 0.3, 1.0])
def test_nsr_gradient(batch, w):
    population, samples, eps, bc, fitness, archive = batch
    mixed = w * ranks(fitness) + (1 - w) * ranks(hand_novelty(bc, archive, 3))
    strategy = with_archive(NSRES(k=3, fitness_weight=w), archive)
    assert np.allclose(gradient(strategy, population, samples, bc, fitness), score_function(mixed, eps), atol=1e-5)


def test_nsr_with_full_fitness_weight_is_standard_es(batch):
    population, samples, _, bc, fitness, archive = batch
    nsr = gradient(with_archive(NSRES(fitness_weight=1.0), archive), population, samples, bc, fitness)
    assert np.array_equal(nsr, gradient(StandardES(), population, samples, bc, fitness))


def test_nsra_raises_weight_on_improvement_and_lowers_it_after_patience():
    strategy = NSRES(fitness_weight=0.5, adaptive=True, weight_step=0.1, patience=2)
    weights = []
    for mean_fitness in [1.0, 2.0, 3.0, 3.0, 3.0, 2.0, 1.0, 4.0]:
        strategy.update(
            Outcome(torch.zeros(4, 1, dtype=torch.float64), torch.full((4,), mean_fitness, dtype=torch.float64))
        )
        weights.append(round(strategy.weight, 10))
    assert weights == [0.5, 0.6, 0.7, 0.7, 0.6, 0.6, 0.5, 0.6]
    fixed = NSRES(fitness_weight=0.5)
    fixed.update(Outcome(torch.zeros(4, 1, dtype=torch.float64), torch.ones(4, dtype=torch.float64)))
    assert fixed.weight == 0.5


def test_archive_grows_with_each_generation_mean_and_sampled_bcs():
    bc = torch.arange(12, dtype=torch.float64).reshape(6, 2)
    strategy = NoveltyES(archive_samples=2, seed=4)
    strategy.update(Outcome(bc, torch.zeros(6, dtype=torch.float64)))
    strategy.update(Outcome(bc + 100, torch.zeros(6, dtype=torch.float64)))
    archive = strategy.archive
    assert archive.shape == (6, 2)
    assert torch.equal(archive[0], bc.mean(0)) and torch.equal(archive[3], (bc + 100).mean(0))
    assert all(any(torch.equal(row, b) for b in bc) for row in archive[1:3])
    again = NoveltyES(archive_samples=2, seed=4)
    again.update(Outcome(bc, torch.zeros(6, dtype=torch.float64)))
    assert torch.equal(again.archive, archive[:3])
    with pytest.raises(ValueError, match="novelty archive holds 2-value BCs"):
        strategy.update(Outcome(torch.zeros(6, 3, dtype=torch.float64), torch.zeros(6, dtype=torch.float64)))


def _mean_bc_is_far(strategy, far):
    """One NS-ES step on a 1-D BC f(x) = x: the mean moves away from an archive entry at ``far``."""
    population = IsotropicGaussian(torch.zeros(1), 0.5, NoiseTable(10_000, seed=0))
    optimizer = torch.optim.SGD(population.parameters(), lr=0.5)
    for _ in range(5):
        samples = population.sample(200, np.random.default_rng(1))
        bc = torch.from_numpy(population.parameters_of(samples).astype(np.float64))
        outcome = Outcome(bc, torch.zeros(200, dtype=torch.float64))
        optimizer.zero_grad()
        strategy.loss(outcome, population.log_prob(samples)).backward()
        optimizer.step()
        strategy.update(outcome)
    return float(population.mean.detach()[0])


def test_novelty_pushes_the_mean_away_from_the_archive():
    assert _mean_bc_is_far(with_archive(NoveltyES(k=3), np.array([[1.0]])), 1.0) < 0
    assert _mean_bc_is_far(with_archive(NoveltyES(k=3), np.array([[-1.0]])), -1.0) > 0


@pytest.mark.parametrize(
    "strategy",
    [
        lambda: NoveltyES(population_size=8, sigma=0.5, lr=0.05, k=3, archive_samples=2),
        lambda: NSRES(population_size=8, sigma=0.5, lr=0.05, k=3, adaptive=True, patience=1, weight_step=0.2),
    ],
)
def test_archive_resume_is_bit_identical(tmp_path, strategy):
    make = lambda: Trainer(strategy(), ENV, init_params=[1.0], workers=0, seed=3)
    straight = make()
    straight.fit(6, progress=False)
    first = make()
    first.fit(3, progress=False)
    first.save(tmp_path / "ck.pt")
    resumed = Trainer.load(tmp_path / "ck.pt", workers=0)
    assert torch.equal(resumed.strategy.archive, first.strategy.archive)
    resumed.fit(3, progress=False)
    assert torch.equal(resumed.population.mean, straight.population.mean)
    assert torch.equal(resumed.strategy.archive, straight.strategy.archive)
    assert resumed.strategy.state_dict().keys() == straight.strategy.state_dict().keys()
    for key, value in straight.strategy.state_dict().items():
        assert torch.equal(torch.as_tensor(resumed.strategy.state_dict()[key]), torch.as_tensor(value)), key
    assert resumed.strategy.archive.shape[0] == 6 * (1 + resumed.strategy.archive_samples)
    assert [r["loss"] for r in resumed.history] == [r["loss"] for r in straight.history]


def test_trainer_state_dict_carries_strategy_state():
    trainer = Trainer(NoveltyES(population_size=8, sigma=0.5), ENV, init_params=[1.0], workers=0)
    trainer.fit(2, progress=False)
    state = trainer.state_dict()
    assert state["strategy_state"]["archive"].shape == (2, 1)
    fresh = Trainer(NoveltyES(population_size=8, sigma=0.5), ENV, init_params=[1.0], workers=0)
    fresh.load_state_dict(state)
    assert torch.equal(fresh.strategy.archive, trainer.strategy.archive)


def test_stateless_strategy_rejects_a_state():
    assert MaxVar().state_dict() == {}
    MaxVar().load_state_dict({})
    with pytest.raises(ValueError, match="MaxVar keeps no state"):
        MaxVar().load_state_dict({"archive": torch.zeros(1)})
    with pytest.raises(ValueError, match="lacks"):
        NoveltyES().load_state_dict({"archive": torch.zeros(1, 1)})


# -- quality with evolvability -------------------------------------------------------------------
def whiten(x):
    return (x - x.mean(0)) / x.std(0)


@pytest.mark.parametrize("weight", [0.0, 0.7, 3.0])
def test_quality_maxvar_gradient(batch, weight):
    population, samples, eps, bc, fitness, _ = batch
    expected = score_function(ranks(fitness) + weight * (whiten(bc) ** 2).sum(1), eps)
    strategy = QualityEvolvability(evolvability="maxvar", weight=weight)
    assert np.allclose(gradient(strategy, population, samples, bc, fitness), expected, atol=1e-5)


def test_quality_maxent_gradient(batch):
    """λ∇E_i[log p_i] with p_i = (1/N) Σ_j K_ij: (λ/Nσ) Σ_i log p_i ε_i + (λ/N²σ) Σ_ij K_ij ε_j / p_i."""
    population, samples, eps, bc, fitness, _ = batch
    weight, b = 0.8, whiten(bc)
    kernel = np.exp(-((b[:, None, :] - b[None, :, :]) ** 2).sum(-1) / (2 * 1.5**2))
    p = kernel.mean(1)
    entropy = (np.log(p)[:, None] * eps).sum(0) / (N * SIGMA) + ((kernel / p[:, None]) @ eps).sum(0) / (N**2 * SIGMA)
    expected = score_function(ranks(fitness), eps) + weight * entropy
    strategy = QualityEvolvability(evolvability="maxent", weight=weight, kernel_std=1.5)
    assert np.allclose(gradient(strategy, population, samples, bc, fitness), expected, atol=1e-5)


@pytest.mark.parametrize("evolvability", ["maxvar", "maxent"])
def test_zero_weight_is_standard_es_exactly(batch, evolvability):
    population, samples, _, bc, fitness, _ = batch
    mixed = gradient(QualityEvolvability(evolvability=evolvability, weight=0.0), population, samples, bc, fitness)
    assert np.array_equal(mixed, gradient(StandardES(), population, samples, bc, fitness))


def test_zero_weight_trains_like_standard_es():
    runs = []
    for strategy in (
        StandardES(population_size=8, sigma=0.5, lr=0.05),
        QualityEvolvability(weight=0.0, population_size=8, sigma=0.5, lr=0.05),
    ):
        trainer = Trainer(strategy, ENV, init_params=[1.0], workers=0)
        trainer.fit(4, progress=False)
        runs.append(trainer.population.mean.detach().clone())
    assert torch.equal(*runs)


@pytest.mark.parametrize("evolvability,alone", [("maxvar", MaxVar()), ("maxent", MaxEnt())])
def test_large_weight_follows_the_evolvability_direction(batch, evolvability, alone):
    population, samples, _, bc, fitness, _ = batch
    mixed = gradient(QualityEvolvability(evolvability=evolvability, weight=1e4), population, samples, bc, fitness)
    direction = gradient(alone, population, samples, bc, fitness)
    quality = gradient(StandardES(), population, samples, bc, fitness)
    cosine = lambda a, b: float(a @ b / np.linalg.norm(a) / np.linalg.norm(b))
    assert cosine(mixed, direction) > 0.9999
    assert cosine(quality, direction) < 0.99


def test_quality_objective_adds_the_evolvability_objective(batch):
    _, _, _, bc, fitness, _ = batch
    outcome = Outcome(torch.from_numpy(bc), torch.from_numpy(fitness))
    for evolvability, alone in (("maxvar", MaxVar()), ("maxent", MaxEnt())):
        mixed = QualityEvolvability(evolvability=evolvability, weight=2.0).objective(outcome)
        assert mixed == pytest.approx(fitness.mean() + 2.0 * alone.objective(outcome))


# -- registration and bad input -------------------------------------------------------------------
def test_registered_through_entry_points():
    from importlib.metadata import entry_points

    names = {ep.name for ep in entry_points(group="evoes.strategies")}
    assert {"novelty", "nsr", "quality-evolvability"} <= names
    assert isinstance(get_strategy("novelty", k=5), NoveltyES)
    assert get_strategy("nsr", adaptive=True).adaptive
    assert get_strategy("quality-evolvability", evolvability="maxent").evolvability == "maxent"
    assert "archive=" not in repr(NoveltyES()) and "weight=1.0" in repr(QualityEvolvability())


@pytest.mark.parametrize(
    "make,error,message",
    [
        (lambda: NoveltyES(k=0), ValueError, r"k must be positive \(an integer >= 1\), got 0"),
        (lambda: NoveltyES(k=2.5), TypeError, "k must be an integer"),
        (lambda: NoveltyES(archive_samples=-1), ValueError, "archive_samples"),
        (lambda: NSRES(fitness_weight=1.5), ValueError, r"fitness_weight must be a probability in \[0, 1\]"),
        (lambda: NSRES(patience=0), ValueError, "patience"),
        (lambda: QualityEvolvability(evolvability="maxnov"), ValueError, "evolvability must be one of"),
        (lambda: QualityEvolvability(weight=-1.0), ValueError, "weight must be non-negative"),
        (lambda: QualityEvolvability(kernel_std=0.0), ValueError, "kernel_std must be positive"),
        (lambda: QualityEvolvability(evolvability="maxent", kernel="box"), ValueError, "kernel must be one of"),
        (lambda: QualityEvolvability(sigma=-1.0), ValueError, "sigma must be positive"),
    ],
)
def test_bad_hyperparameters(make, error, message):
    with pytest.raises(error, match=message):
        make()


@pytest.mark.parametrize(
    "strategy",
    [
        NoveltyES(k=4, archive_samples=3, seed=2),
        NSRES(fitness_weight=0.2, adaptive=True, patience=3),
        QualityEvolvability(evolvability="maxent", weight=0.5, kernel_std=2.0, kernel="authors"),
    ],
)
def test_hyperparameters_rebuild_the_strategy(strategy):
    """A checkpoint that stores names and hyperparameters, not code, can rebuild each strategy."""
    assert type(strategy)(**strategy.hyperparameters()).hyperparameters() == strategy.hyperparameters()
