"""The Gaussian population's log_prob and its streamed gradient agree with a dense computation; its
mean is a finite, detached tensor."""

import pickle

import numpy as np
import pytest
import torch
from torch.distributions import Normal

import evoes.populations
from evoes import GMM, IsotropicGaussian, MaxVar, NoiseTable, Trainer
from refusals import raises

NAN, INF = float("nan"), float("inf")


def make(dim=5, sigma=0.3, mirrored=True):
    return IsotropicGaussian(torch.linspace(-1, 1, dim), sigma, NoiseTable(10_000, seed=3), mirrored=mirrored)


@pytest.mark.parametrize("mirrored", [True, False])
def test_log_prob_and_gradient_match_dense(mirrored):
    population = make(mirrored=mirrored)
    samples = population.sample(40, np.random.default_rng(0))
    z = torch.from_numpy(population.parameters_of(samples)).double()
    weights = torch.randn(40, dtype=torch.float64, generator=torch.Generator().manual_seed(1))

    log_prob = population.log_prob(samples)
    (weights * log_prob).sum().backward()

    theta = population.mean.detach().double().requires_grad_(True)
    dense = Normal(theta, population.sigma).log_prob(z).sum(-1)
    (weights * dense).sum().backward()
    assert torch.allclose(log_prob, dense.detach(), rtol=1e-5, atol=1e-4)  # z is float32
    assert torch.allclose(population.parameters()[0].grad.double(), theta.grad, rtol=1e-4, atol=1e-5)


def test_mirrored_samples_come_in_antithetic_pairs():
    population = make()
    samples = population.sample(10, np.random.default_rng(0))
    z = population.parameters_of(samples)
    mean = population.mean.detach().numpy()
    assert np.allclose(z[0::2] - mean, -(z[1::2] - mean), atol=1e-6)
    assert len(set(samples.noise_index[0::2])) == 5


def test_noise_tables_of_one_size_and_seed_share_one_read_only_draw():
    """The cache hands every table of (size, seed) the same array, the draw a fresh generator gives."""
    a, b, other = NoiseTable(1000, 7), pickle.loads(pickle.dumps(NoiseTable(1000, 7))), NoiseTable(1000, 8)
    assert a.values is b.values and other.values is not a.values
    assert np.array_equal(a.values, np.random.default_rng(7).standard_normal(1000, dtype=np.float32))
    assert not a.values.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        a.values[0] = 0.0
    assert np.array_equal(a.values, np.random.default_rng(7).standard_normal(1000, dtype=np.float32))


def test_odd_population_with_mirroring_is_refused():
    with pytest.raises(ValueError, match="even population"):
        make().sample(7, np.random.default_rng(0))


def test_noise_table_rebuilds_identically_and_rejects_small_tables():
    a, b = NoiseTable(1000, 7), NoiseTable(1000, 7)
    assert np.array_equal(a.values, b.values)
    with pytest.raises(ValueError, match="smaller than"):
        IsotropicGaussian(torch.zeros(2000), 0.1, a)
    with pytest.raises(ValueError, match="sigma must be positive"):
        IsotropicGaussian(torch.zeros(5), 0.0, a)


@pytest.mark.parametrize("mirrored", [True, False])
def test_mixture_log_density_and_gradient_match_dense(mirrored):
    from evoes.populations import GaussianMixture

    means = torch.tensor([[0.0, 0.0, 0.0], [0.4, -0.3, 0.2], [-0.2, 0.1, 0.5]])
    population = GaussianMixture(means, 0.3, NoiseTable(10_000, seed=4), mirrored=mirrored)
    samples = population.sample(60, np.random.default_rng(2))
    assert set(samples.component) == {0, 1, 2}
    z = torch.from_numpy(population.parameters_of(samples)).double()
    weights = torch.randn(60, dtype=torch.float64, generator=torch.Generator().manual_seed(3))

    log_prob = population.log_prob(samples)
    (weights * log_prob).sum().backward()

    dense_means = means.double().requires_grad_(True)
    per_component = Normal(dense_means[None, :, :], 0.3).log_prob(z[:, None, :]).sum(-1)  # (N, K)
    dense = torch.logsumexp(per_component - np.log(3), dim=1)
    (weights * dense).sum().backward()
    assert torch.allclose(log_prob, dense.detach(), atol=1e-4)
    assert torch.allclose(population.means.grad.double(), dense_means.grad, rtol=1e-4, atol=1e-4)


def old_draws(rng, n, high, mirrored, components=None):
    """The draws as they were written before the population decided pairing alone: the noise, the
    mixture's components, then (in the trainer's draw functions) the env seeds."""
    half = n // 2 if mirrored else n
    widen = (lambda x: np.repeat(x, 2)) if mirrored else (lambda x: x)
    index = widen(rng.integers(0, high, half))
    component = widen(rng.integers(0, components, half)) if components else np.zeros(n, dtype=np.int64)
    return index, component, widen(rng.integers(0, 2**31 - 1, half))


@pytest.mark.parametrize("mirrored", [True, False])
@pytest.mark.parametrize("mixture", [False, True])
def test_samples_carry_their_pairs_components_and_env_seeds_drawn_as_before(mirrored, mixture):
    from evoes.populations import GaussianMixture

    noise = NoiseTable(10_000, seed=3)
    population = (
        GaussianMixture(torch.zeros(3, 5), 0.3, noise, mirrored=mirrored)
        if mixture
        else IsotropicGaussian(torch.zeros(5), 0.3, noise, mirrored=mirrored)
    )
    rng, before = np.random.default_rng(8), np.random.default_rng(8)
    samples = population.sample(12, rng)
    index, component, env_seed = old_draws(before, 12, noise.max_index(5), mirrored, 3 if mixture else None)
    assert np.array_equal(samples.noise_index, index) and np.array_equal(samples.component, component)
    assert np.array_equal(samples.env_seed, env_seed) and rng.random() == before.random()
    assert samples.sign.tolist() == ([1.0, -1.0] * 6 if mirrored else [1.0] * 12)
    assert population.components == (3 if mixture else 1) and population.group_size == (2 if mirrored else 1)
    assert np.array_equal(samples.subset([3, 4]).env_seed, env_seed[[3, 4]])


def test_any_number_of_samples_is_the_start_of_a_draw_of_whole_pairs():
    population = make()
    odd, even = population.sample_exactly(7, np.random.default_rng(1)), population.sample(8, np.random.default_rng(1))
    for field in ("noise_index", "sign", "component", "env_seed"):
        assert np.array_equal(getattr(odd, field), getattr(even, field)[:7])


@pytest.mark.parametrize(
    "make",
    [
        lambda noise: evoes.populations.IsotropicGaussian(torch.tensor([0.0, NAN]), 0.1, noise),
        lambda noise: evoes.populations.IsotropicGaussian(np.array([INF, 0.0]), 0.1, noise),
        lambda noise: evoes.populations.IsotropicGaussian([1e39, 0.0], 0.1, noise),
        lambda noise: evoes.populations.GaussianMixture(torch.tensor([[0.0, 0.0], [NAN, 0.0]]), 0.1, noise),
    ],
)
def test_population_with_a_non_finite_mean_is_refused(make):
    from evoes.search.noise_table import NoiseTable

    raises(ValueError, lambda: make(NoiseTable(64, 0)), "must be finite", "1 non-finite")


@pytest.mark.parametrize(
    "strategy", [MaxVar(population_size=4, sigma=0.5), GMM(base="maxvar", components=2, population_size=4, sigma=0.5)]
)
def test_the_population_mean_is_a_detached_tensor(strategy):
    trainer = Trainer(strategy, "evoes/InterferencePattern-v0", workers=0)
    mean = trainer.population.mean
    assert isinstance(mean, torch.Tensor) and not mean.requires_grad
    assert mean.numpy().shape == (1,)
    trainer.fit(1, progress=False)
    assert np.isfinite(trainer.population.mean.numpy()).all()
