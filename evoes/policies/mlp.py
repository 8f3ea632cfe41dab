"""Multi-layer perceptron policies, evaluated for a whole block of parameter vectors at once."""

import numpy as np

from evoes.util import validation
from evoes.policies.base import Policy


def normc(rng: np.random.Generator, fan_in: int, fan_out: int, std: float) -> np.ndarray:
    """Salimans et al.'s normalised-columns initialisation: each output unit's weights have norm ``std``."""
    w = rng.standard_normal((fan_in, fan_out))
    return (w * std / np.sqrt(np.square(w).sum(axis=0, keepdims=True))).astype(np.float32)


class MLPPolicy(Policy):
    """tanh MLP with ``hidden`` layers (default 2×256, the paper's), normc init, zero biases.

    Parameters are laid out layer by layer as (W of shape (in, out), b). ``forward`` views a block
    of B parameter vectors as stacked float32 weights and runs one batched matmul per layer
    (numpy's stacked matmul: about twice as fast as torch's batched GEMV for one-row inputs).
    An exported MLP keeps its layers as ``weight_i`` (in, out) and ``bias_i`` arrays.
    """

    def __init__(self, observation_space, action_space, hidden=(256, 256), init_std=(1.0, 0.01)):
        hidden = validation.sequence("hidden", hidden, validation.positive_int)
        init_std = validation.sequence("init_std", init_std, validation.non_negative, length=2)
        super().__init__(observation_space, action_space)
        self.hidden = hidden
        self.init_std = init_std
        self.sizes = (self.obs_dim, *self.hidden, self.action_dim)
        self._layers = []
        offset = 0
        for fan_in, fan_out in zip(self.sizes[:-1], self.sizes[1:]):
            self._layers.append((offset, fan_in, fan_out))
            offset += fan_in * fan_out + fan_out
        self._num_params = offset

    @property
    def num_params(self) -> int:
        return self._num_params

    def initial_params(self, rng: np.random.Generator) -> np.ndarray:
        hidden_std, output_std = self.init_std
        pieces = []
        for i, (_, fan_in, fan_out) in enumerate(self._layers):
            std = output_std if i == len(self._layers) - 1 else hidden_std
            pieces += [normc(rng, fan_in, fan_out, std).ravel(), np.zeros(fan_out, dtype=np.float32)]
        return np.concatenate(pieces)

    def forward(self, params):
        params = np.ascontiguousarray(params, dtype=np.float32)
        block = params.shape[0]
        layers = [
            (
                params[:, offset : offset + fan_in * fan_out].reshape(block, fan_in, fan_out),
                params[:, offset + fan_in * fan_out : offset + fan_in * fan_out + fan_out].reshape(block, 1, fan_out),
            )
            for offset, fan_in, fan_out in self._layers
        ]
        last = len(layers) - 1

        def run(obs: np.ndarray) -> np.ndarray:
            x = np.asarray(obs, dtype=np.float32).reshape(-1, 1, self.obs_dim)
            for i, (w, b) in enumerate(layers):
                x = np.matmul(x, w)
                x += b
                if i != last:
                    np.tanh(x, out=x)
            return x.reshape(len(x), -1)

        return run

    def export(self, params: np.ndarray) -> dict[str, np.ndarray]:
        arrays = {"kind": np.str_("mlp"), "layers": np.int64(len(self._layers)), "activation": np.str_("tanh")}
        for i, (offset, fan_in, fan_out) in enumerate(self._layers):
            arrays[f"weight_{i}"] = params[offset : offset + fan_in * fan_out].reshape(fan_in, fan_out)
            arrays[f"bias_{i}"] = params[offset + fan_in * fan_out : offset + fan_in * fan_out + fan_out]
        return arrays

    def imported(self, arrays: dict) -> np.ndarray:
        pieces = [arrays[f"{kind}_{i}"].ravel() for i in range(len(self._layers)) for kind in ("weight", "bias")]
        return np.concatenate(pieces).astype(np.float32, copy=False)


class LinearPolicy(MLPPolicy):
    """A linear map from observations to actions (no hidden layer), zero-initialised output."""

    def __init__(self, observation_space, action_space, init_std=0.01):
        init_std = validation.non_negative("init_std", init_std)
        super().__init__(observation_space, action_space, hidden=(), init_std=(1.0, init_std))

    def arguments(self) -> dict:
        return {"init_std": self.init_std[1]}
