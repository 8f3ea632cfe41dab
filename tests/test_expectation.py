"""The expectation operator's gradients agree with closed forms within a few standard errors."""

import math

import pytest
import torch
from torch.distributions import Normal

from evoes import expectation, likelihood_ratio

N, D, SIGMA = 200_000, 3, 0.7


def sample(theta, n=N, sigma=SIGMA, seed=0):
    g = torch.Generator().manual_seed(seed)
    z = theta.detach() + sigma * torch.randn(n, theta.numel(), generator=g, dtype=torch.float64)
    log_prob = Normal(theta, sigma).log_prob(z).sum(-1)
    return z, log_prob


def check(estimate, expected, per_sample, k=4.0):
    se = per_sample.std(dim=0) / math.sqrt(per_sample.shape[0])
    assert torch.all((estimate - expected).abs() <= k * se + 1e-12), (estimate, expected, se)


def test_forward_is_the_sample_mean_and_ratio_is_one():
    theta = torch.tensor([0.3, -1.0, 2.0], dtype=torch.float64, requires_grad=True)
    z, log_prob = sample(theta, n=1000)
    assert torch.allclose(likelihood_ratio(log_prob), torch.ones(1000, dtype=torch.float64))
    assert torch.allclose(expectation(z, log_prob), z.mean(0))


def test_gradient_of_mean_component():
    theta = torch.tensor([0.3, -1.0, 2.0], dtype=torch.float64, requires_grad=True)
    z, log_prob = sample(theta)
    expectation(z[:, 0], log_prob).backward()
    score = (z - theta.detach()) / SIGMA**2
    check(theta.grad, torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64), z[:, :1] * score)


def test_gradient_of_squared_norm():
    theta = torch.tensor([0.3, -1.0, 2.0], dtype=torch.float64, requires_grad=True)
    z, log_prob = sample(theta, seed=1)
    values = (z**2).sum(1)
    expectation(values, log_prob).backward()
    score = (z - theta.detach()) / SIGMA**2
    check(theta.grad, 2 * theta.detach(), values[:, None] * score)


def test_gradient_flows_through_values_too():
    theta = torch.tensor([0.3, -1.0], dtype=torch.float64, requires_grad=True)
    z, log_prob = sample(theta, n=1000, seed=2)
    c = torch.tensor([2.0, -3.0], dtype=torch.float64)
    (expectation((theta * c).sum().expand(1000), log_prob.detach())).backward()
    assert torch.allclose(theta.grad, c)


def test_nested_log_kernel_density_gradient():
    """E_z[log E_z'[k(z, z')]], z ~ N(θ, σ²I), z' ~ N(φ, τ²I), k(z, z') = exp(-‖z - z'‖² / 2h²).

    Closed form: const - (‖θ - φ‖² + dσ²) / (2(h² + τ²)), so ∇θ = -(θ - φ)/(h² + τ²) = -∇φ.
    """
    h, tau, n = 1.2, 0.5, 2000
    theta = torch.tensor([0.5, -0.3], dtype=torch.float64, requires_grad=True)
    phi = torch.tensor([-0.4, 0.6], dtype=torch.float64, requires_grad=True)
    grads = []
    for seed in range(20):
        z, lp_z = sample(theta, n=n, seed=100 + seed)
        w, lp_w = sample(phi, n=n, sigma=tau, seed=200 + seed)
        kernel = torch.exp(-torch.cdist(z, w).square() / (2 * h**2))
        inner = expectation(kernel, lp_w, dim=1)
        outer = expectation(torch.log(inner), lp_z, dim=0)
        gt, gp = torch.autograd.grad(outer, (theta, phi))
        grads.append(torch.cat([gt, gp]))
    grads = torch.stack(grads)
    expected_theta = -(theta.detach() - phi.detach()) / (h**2 + tau**2)
    expected = torch.cat([expected_theta, -expected_theta])
    se = grads.std(0) / math.sqrt(len(grads))
    estimate = grads.mean(0)
    assert torch.all((estimate - expected).abs() <= 4 * se + 0.01 * expected.abs()), (estimate, expected, se)


def test_log_prob_must_match_samples():
    values = torch.zeros(5, 3)
    with pytest.raises(ValueError, match="log_prob has 4 samples"):
        expectation(values, torch.zeros(4), dim=0)
