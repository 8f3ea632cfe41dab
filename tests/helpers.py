"""Tiny Gymnasium envs for tests (importable by worker processes)."""

import pathlib

import gymnasium as gym
import numpy as np


class QuadraticEnv(gym.Env):
    """One step; the reward is -‖action - target‖², so Standard ES should find ``target``."""

    def __init__(self, target=(1.5, -0.5)):
        self.target = np.asarray(target, dtype=np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(1,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-10.0, 10.0, shape=self.target.shape, dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action):
        reward = -float(np.sum((np.asarray(action) - self.target) ** 2))
        return np.array([reward], dtype=np.float32), reward, True, False, {}


class RandomStartEnv(gym.Env):
    """One step that leaves the state as ``reset`` drew it from the env's seed: the final
    observation is the episode's start."""

    def __init__(self):
        self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state = self.np_random.uniform(-1.0, 1.0, size=2).astype(np.float32)
        return self.state.copy(), {}

    def step(self, action):
        return self.state.copy(), 0.0, True, False, {}


class TupleActionEnv(QuadraticEnv):
    def __init__(self):
        super().__init__()
        self.action_space = gym.spaces.Tuple((gym.spaces.Discrete(2), gym.spaces.Discrete(3)))


class FaultyEnv(gym.Env):
    """A short continuous-control episode that goes wrong at ``fault_step`` for every sample:
    ``fault="nan"`` returns a NaN observation, ``fault="raise"`` raises in ``step``."""

    def __init__(self, fault="nan", fault_step=3):
        self.fault, self.fault_step = fault, fault_step
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.np_random.normal(size=3).astype(np.float32), {}

    def step(self, action):
        self.t += 1
        if self.t == self.fault_step and self.fault == "raise":
            raise RuntimeError("simulator exploded")
        obs = self.np_random.normal(size=3).astype(np.float32)
        if self.t == self.fault_step and self.fault == "nan":
            obs[1] = np.nan
        return obs, float(np.sum(action)), False, self.t >= 10, {}


class BadEnv(gym.Env):
    """Five-step episodes; from its second episode on, ``fault`` puts ``value`` in the
    observation (``"obs"``: at step 2, ``"reset_obs"``: at reset) or the reward (at step 2)."""

    def __init__(self, fault=None, value=None):
        self.fault, self.value = fault, value
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.episodes = 0

    def _faulty(self, kind):
        return self.fault == kind and self.episodes >= 2

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.episodes += 1
        self.t = 0
        obs = self.np_random.normal(size=3).astype(np.float32)
        return (self.value if self._faulty("reset_obs") else obs), {}

    def step(self, action):
        self.t += 1
        obs, reward = self.np_random.normal(size=3).astype(np.float32), float(np.sum(action))
        if self.t == 2 and self._faulty("obs"):
            obs = self.value
        if self.t == 2 and self._faulty("reward"):
            reward = self.value
        return obs, reward, False, self.t >= 5, {}


class WritesAFile:
    """Unpickling this writes ``target``: what a malicious checkpoint would do."""

    def __init__(self, target):
        self.target = target

    def __call__(self, episode):
        return np.asarray(episode.observation, dtype=float)

    def __reduce__(self):
        return (pathlib.Path.write_text, (pathlib.Path(self.target), "pwned"))


def forge(path, text: str, tensors: dict):
    """A checkpoint container around any description ``text``, checksummed as a forger would,
    bypassing every check of ``evoes.checkpoint.write``."""
    from safetensors.torch import save as save_tensors

    from evoes import checkpoint

    metadata = {"format": checkpoint.FORMAT, "description": text}
    _, table, data = checkpoint._split(save_tensors(tensors, metadata=metadata))
    metadata["sha256"] = checkpoint._digest(text, table, data)
    pathlib.Path(path).write_bytes(save_tensors(tensors, metadata=metadata))
    return path
