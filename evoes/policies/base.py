"""The policy interface: a flat parameter vector, and a batched forward over many of them."""

from typing import Callable

import gymnasium as gym
import numpy as np

from evoes.signatures import constructor_arguments


class Policy:
    """Maps a flat float32 parameter vector and an observation to an action.

    ``bind(params)`` takes a block of B parameter vectors, shape (B, num_params), and returns a
    function from B observations (B, obs_dim) to B actions: the forward pass for many policies at
    once. Box actions are clipped to the bounds; Discrete actions are the argmax of the outputs.
    """

    uses_observations = True

    def __init__(self, observation_space: gym.Space, action_space: gym.Space):
        if isinstance(action_space, gym.spaces.Box):
            self.action_dim = int(np.prod(action_space.shape))
            self._low = np.broadcast_to(action_space.low, action_space.shape).reshape(-1).astype(np.float32)
            self._high = np.broadcast_to(action_space.high, action_space.shape).reshape(-1).astype(np.float32)
            self.discrete = False
        elif isinstance(action_space, gym.spaces.Discrete):
            self.action_dim = int(action_space.n)
            self.discrete = True
        else:
            raise TypeError(
                f"evoes policies support Box and Discrete action spaces, got {type(action_space).__name__}: {action_space}"
            )
        if not isinstance(observation_space, gym.spaces.Box):
            raise TypeError(
                f"evoes policies need a Box observation space (flatten Dict observations first), "
                f"got {type(observation_space).__name__}"
            )
        self.observation_space = observation_space
        self.action_space = action_space
        self.obs_dim = int(np.prod(observation_space.shape))
        self._action_shape = action_space.shape

    @property
    def num_params(self) -> int:
        raise NotImplementedError

    def initial_params(self, rng: np.random.Generator) -> np.ndarray:
        raise NotImplementedError

    def forward(self, params: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        """Raw outputs for a block: (B, num_params) → (obs (B, obs_dim) → (B, action_dim))."""
        raise NotImplementedError

    def bind(self, params: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        raw = self.forward(params)
        if self.discrete:
            return lambda obs: np.argmax(raw(obs), axis=1)
        low, high, shape = self._low, self._high, self._action_shape
        return lambda obs: np.clip(raw(obs), low, high).reshape((-1, *shape))

    def arguments(self) -> dict:
        """The constructor arguments besides the two spaces: what a checkpoint needs to rebuild it.
        By default the attributes named as the constructor's parameters."""
        return constructor_arguments(self, skip=("observation_space", "action_space"))

    def describe(self) -> str:
        return f"{type(self).__name__}: {self.num_params:,} parameters"
