"""The constant policy: the parameter vector is the action, as in the interference pattern."""

import numpy as np

from evoes.policies.base import Policy


class ConstantPolicy(Policy):
    """Ignores observations; its parameters are the (pre-clipping) action itself."""

    uses_observations = False

    def __init__(self, observation_space, action_space, init: float = 0.0):
        super().__init__(observation_space, action_space)
        self.init = float(init)

    @property
    def num_params(self) -> int:
        return self.action_dim

    def initial_params(self, rng: np.random.Generator) -> np.ndarray:
        return np.full(self.num_params, self.init, dtype=np.float32)

    def forward(self, params):
        params = np.asarray(params, dtype=np.float32)
        return lambda obs: params
