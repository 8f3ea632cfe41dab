"""S1: the interference env is a valid Gymnasium env, and both Evolvability ES variants climb towards
its most sensitive point."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import evoes.envs  # noqa: F401  (registers the env)
from benchmarks.interference import train, variants
from evoes.envs import MOST_SENSITIVE_X, interference


def test_env_passes_gymnasium_checker_and_computes_f():
    env = gym.make("evoes/InterferencePattern-v0")
    check_env(env.unwrapped)
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.array([2.0], dtype=np.float32))
    assert terminated and not truncated
    assert obs[0] == pytest.approx(5 * math.sin(2.0 / 5) * math.sin(40.0), rel=1e-6)
    assert reward == pytest.approx(float(interference(2.0)))
    assert MOST_SENSITIVE_X == pytest.approx(7.853981, rel=1e-6)


@pytest.mark.parametrize("name", ["maxvar", "maxent"])
def test_first_generations_move_the_mean_towards_the_most_sensitive_point(name):
    """From x = 1 the evolvability gradient points up the slope towards x = 5π/2 in every generation,
    so Adam moves the mean by nearly its full step (lr) each time: over 20 generations at population
    200, seeds 0-4 moved 0.93-0.97 × 20·lr, and the same strategies with the loss negated moved
    -0.98 × 20·lr. Convergence to 5π/2 at the paper's settings (1,000 MaxVar, 3,000 MaxEnt generations,
    population 500) is the ``interference`` benchmark's: ``python -m benchmarks run interference``
    reports ``converged`` per strategy in its JSON summary and exits 1 when either misses."""
    strategy, _ = variants()[name]
    strategy = type(strategy)(**{**strategy.hyperparameters(), "population_size": 200})
    generations = 20
    means, _ = train(strategy, generations, seed=0, start=1.0)
    assert 1.0 < means[0] < 2.0
    assert means[-1] - 1.0 >= 0.8 * strategy.lr * generations, means
