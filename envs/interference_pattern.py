"""The interference pattern of the paper's S1: a one-step env whose action is x and BC is f(x)."""

import math

import gymnasium as gym
import numpy as np


def interference(x):
    """f(x) = 5 sin(x/5) sin(20x) (eq. 4): fast oscillation under a slow envelope."""
    return 5.0 * np.sin(x / 5.0) * np.sin(20.0 * x)


#: The envelope 5 sin(x/5) peaks at x = 5π/2: there perturbations change f(x) the most.
MOST_SENSITIVE_X = math.pi / (2 * 0.2)


class InterferencePatternEnv(gym.Env):
    """One step: the action is x, the next observation (and the reward) is f(x).

    With a constant policy the population is a distribution over x itself, as in the paper; the
    behaviour is the final observation.
    """

    metadata = {"render_modes": []}

    def __init__(self, bound: float = 100.0):
        self.observation_space = gym.spaces.Box(-5.0, 5.0, shape=(1,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-bound, bound, shape=(1,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action):
        x = float(np.asarray(action, dtype=np.float64).reshape(-1)[0])
        value = float(interference(x))
        observation = np.array([value], dtype=np.float32)
        return observation, value, True, False, {"x": x}
