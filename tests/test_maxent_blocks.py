"""MaxEnt's kernel computed in blocks of rows: the dense form's value and gradients, without N×N tensors."""

import numpy as np
import pytest
import torch
from torch.profiler import profile

from evoes import GMM, IsotropicGaussian, MaxEnt, NoiseTable, Trainer
from evoes.search.expectation import expectation
from evoes.search.normalize import whiten
from evoes.populations import GaussianMixture
from evoes.strategies import Outcome
from refusals import raises

ENV = "evoes/InterferencePattern-v0"

N, DIM, SIGMA = 30, 6, 0.3
SCALES = {"gaussian": 2 * 0.7**2, "authors": 0.7**2}


def dense_loss(bc, log_prob, kernel):
    """Eq. 3/20 written out with the whole N×N kernel, as MaxEnt computed it before blocks."""
    b = whiten(bc)
    k = torch.exp(-torch.cdist(b, b).square() / SCALES[kernel])
    return expectation(torch.log(expectation(k, log_prob, dim=1)), log_prob, dim=0)


def blocked(kernel, rows, n=N, **kwargs):
    strategy = MaxEnt(kernel_std=0.7, kernel=kernel, population_size=n, **kwargs)
    strategy.block_entries = rows * n
    return strategy


def grads(loss_fn, bc, log_prob):
    bc = bc.detach().clone().requires_grad_()
    log_prob = log_prob.detach().clone().requires_grad_()
    loss = loss_fn(bc, log_prob)
    loss.backward()
    return loss.detach(), log_prob.grad, bc.grad


@pytest.fixture
def sampled():
    """Mirrored samples of a Gaussian population, their log-densities and BCs of 2 dimensions."""
    population = IsotropicGaussian(torch.zeros(DIM), SIGMA, NoiseTable(10_000, seed=3), mirrored=True)
    samples = population.sample(N, np.random.default_rng(4))
    assert (samples.sign[::2] == -samples.sign[1::2]).all()
    rng = np.random.default_rng(5)
    bc = torch.from_numpy(rng.normal(size=(N, 2)) * [2.0, 0.3] + [4.0, -1.0])
    return population, samples, bc


@pytest.mark.parametrize("kernel", ["gaussian", "authors"])
@pytest.mark.parametrize("rows", [1, 7, 16, 29, 30])
def test_blocks_give_the_dense_value_and_gradients(sampled, kernel, rows):
    """Rows per block: 7, 16, 29 do not divide N = 30; 30 is one block, the dense path."""
    population, samples, bc = sampled
    log_prob = population.log_prob(samples)
    strategy = blocked(kernel, rows)
    loss, grad_log_prob, grad_bc = grads(lambda x, lp: strategy.loss(Outcome(x, x[:, 0]), lp), bc, log_prob)
    want_loss, want_log_prob, want_bc = grads(lambda x, lp: dense_loss(x, lp, kernel), bc, log_prob)
    assert grad_bc.abs().max() > 1e-3 and grad_log_prob.abs().max() > 1e-3
    torch.testing.assert_close(loss, want_loss, rtol=0, atol=1e-10)
    torch.testing.assert_close(grad_log_prob, want_log_prob, rtol=0, atol=1e-10)
    torch.testing.assert_close(grad_bc, want_bc, rtol=0, atol=1e-10)


@pytest.mark.parametrize("rows", [4, 11])
def test_blocks_give_the_dense_gradient_of_the_population_mean(sampled, rows):
    population, samples, bc = sampled
    outcome = Outcome(bc, bc[:, 0])
    gradients = []
    for strategy in (blocked("gaussian", rows), MaxEnt(kernel_std=0.7, population_size=N)):
        population.parameters()[0].grad = None
        strategy.loss(outcome, population.log_prob(samples)).backward()
        gradients.append(population.parameters()[0].grad.clone())
    assert gradients[1].abs().max() > 1e-3
    torch.testing.assert_close(gradients[0], gradients[1], rtol=1e-6, atol=1e-7)


def test_gmm_with_a_maxent_base_blocks_like_its_base(sampled):
    _, _, bc = sampled
    means = torch.stack([torch.zeros(DIM), torch.full((DIM,), 0.2)])
    mixture = GaussianMixture(means, SIGMA, NoiseTable(10_000, seed=3), mirrored=True)
    samples = mixture.sample(N, np.random.default_rng(6))
    assert set(samples.component) == {0, 1}
    log_prob = mixture.log_prob(samples)
    strategy = GMM(base=blocked("authors", 8), components=2)
    loss, grad_log_prob, grad_bc = grads(lambda x, lp: strategy.loss(Outcome(x, x[:, 0]), lp), bc, log_prob)
    want_loss, want_log_prob, want_bc = grads(lambda x, lp: dense_loss(x, lp, "authors"), bc, log_prob)
    torch.testing.assert_close(loss, want_loss, rtol=0, atol=1e-10)
    torch.testing.assert_close(grad_log_prob, want_log_prob, rtol=0, atol=1e-10)
    torch.testing.assert_close(grad_bc, want_bc, rtol=0, atol=1e-10)


def test_rank_normalised_bcs_block_like_the_dense_form(sampled):
    population, samples, bc = sampled
    log_prob = population.log_prob(samples).detach()
    outcome = Outcome(bc, bc[:, 0])
    values = []
    for strategy in (
        blocked("gaussian", 9, bc_normalizer="rank"),
        MaxEnt(kernel_std=0.7, population_size=N, bc_normalizer="rank"),
    ):
        lp = log_prob.clone().requires_grad_()
        loss = strategy.loss(outcome, lp)
        loss.backward()
        values.append((loss.detach(), lp.grad))
    torch.testing.assert_close(values[0], values[1], rtol=0, atol=1e-10)


def test_the_default_never_allocates_an_n_by_n_tensor():
    """At N = 3,000 (72 MB a dense kernel) no single allocation of the loss and its backward holds
    more than ``block_entries`` float64 values."""
    n = 3000
    strategy = MaxEnt(population_size=n)
    assert strategy.block_entries < n * n
    rng = np.random.default_rng(0)
    bc = torch.from_numpy(rng.normal(size=(n, 1))).requires_grad_()
    log_prob = torch.zeros(n, dtype=torch.float64, requires_grad=True)
    with profile(profile_memory=True) as prof:
        strategy.loss(Outcome(bc, bc[:, 0]), log_prob).backward()
    largest = max(event.self_cpu_memory_usage for event in prof.events())
    assert 8 * (strategy.block_entries - n) <= largest <= 8 * strategy.block_entries < 8 * n * n
    assert torch.isfinite(log_prob.grad).all() and torch.isfinite(bc.grad).all()


def test_block_entries_none_is_the_dense_form(sampled):
    population, samples, bc = sampled
    strategy = MaxEnt(kernel_std=0.7, kernel="authors", population_size=N)
    strategy.block_entries = None
    log_prob = population.log_prob(samples)
    got = grads(lambda x, lp: strategy.loss(Outcome(x, x[:, 0]), lp), bc, log_prob)
    want = grads(lambda x, lp: dense_loss(x, lp, "authors"), bc, log_prob)
    torch.testing.assert_close(got, want, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "value,error", [("x", TypeError), (2.5, TypeError), (True, TypeError), (0, ValueError), (-4, ValueError)]
)
def test_maxent_block_entries_set_by_the_user_is_checked_at_construction(value, error):
    strategy = MaxEnt(population_size=8)
    strategy.block_entries = value
    raises(error, lambda: Trainer(strategy, ENV, workers=0), "block_entries")
