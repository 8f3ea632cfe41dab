"""S1: the interference env is a valid Gymnasium env, and both Evolvability ES variants converge."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import evoes.envs  # noqa: F401  (registers the env)
from benchmarks.interference import TOLERANCE, train, variants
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
def test_converges_to_most_sensitive_point(name):
    """S1 with the paper's hyperparameters (Tables S1, S2), MaxEnt at population 200 instead of 500:
    its kernel costs N² a generation, and the paper's scale is the ``interference`` benchmark's
    (results/interference). At 200 it converges within the tolerance for seeds 0-2 (7.854-7.857)."""
    strategy, generations = variants()[name]
    if name == "maxent":
        strategy = type(strategy)(**{**strategy.hyperparameters(), "population_size": 200})
    means, _ = train(strategy, generations, seed=0, start=1.0)
    assert means[0] < 2.0
    assert abs(means[-1] - MOST_SENSITIVE_X) <= TOLERANCE, means[-1]
