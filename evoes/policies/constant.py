"""The constant policy: the parameter vector is the action, as in the interference pattern."""

import numpy as np

from evoes.util import validation
from evoes.policies.base import Policy


class ConstantPolicy(Policy):
    """Ignores observations; its parameters are the (pre-clipping) action itself."""

    uses_observations = False

    def __init__(self, observation_space, action_space, init: float = 0.0):
        init = validation.real("init", init)
        if abs(init) > float(np.finfo(np.float32).max):
            raise ValueError(f"init must fit in float32 (|x| <= 3.4e38), got {init:.3g}")
        super().__init__(observation_space, action_space)
        self.init = init

    @property
    def num_params(self) -> int:
        return self.action_dim

    def initial_params(self, rng: np.random.Generator) -> np.ndarray:
        return np.full(self.num_params, self.init, dtype=np.float32)

    def forward(self, params):
        params = np.asarray(params, dtype=np.float32)
        return lambda obs: np.broadcast_to(params, (len(obs), params.shape[1]))

    def export(self, params: np.ndarray) -> dict[str, np.ndarray]:
        return {"kind": np.str_("constant"), "output": np.asarray(params, dtype=np.float32)}

    def imported(self, arrays: dict) -> np.ndarray:
        return np.asarray(arrays["output"], dtype=np.float32)
