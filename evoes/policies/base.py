"""The policy interface: a flat parameter vector, a batched forward over many of them, and the
one observation → action path (``actor``) that engines, videos and exported policies all take."""

from typing import TYPE_CHECKING, Callable

import gymnasium as gym
import numpy as np

from evoes.util.signatures import constructor_arguments
from evoes.util.validation import keyword_hints

if TYPE_CHECKING:
    from evoes.rollouts.messages import ObservationNormalization


class ActionError(ValueError):
    """A policy's forward returned what is not one row of real numbers per observation, as many
    as the action space needs (``action_dim``)."""


class Policy:
    """Maps a flat float32 parameter vector and an observation to an action.

    ``bind(params)`` takes a block of B parameter vectors, shape (B, num_params), and returns a
    function from B observations (B, obs_dim) to B actions: the forward pass for many policies at
    once. Box actions are clipped to the bounds; Discrete actions are the argmax of the outputs.
    ``actor`` puts the observation normalisation in front. ``export`` and ``imported`` carry one
    parameter vector to an exported policy file and back (``evoes.outputs.export``).
    """

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "__init__" in vars(cls):
            cls.__init__ = keyword_hints(cls.__init__)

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
        """Raw outputs for a block: (B, num_params) → (obs (B, obs_dim) → (B, action_dim)). A block
        of one vector takes any number of observations: an exported policy acts on a batch so."""
        raise NotImplementedError

    def bind(self, params: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        forward, action_dim = self.forward(params), self.action_dim

        def raw(obs):
            out = forward(obs)
            if type(out) is not np.ndarray or out.shape != (len(obs), action_dim) or out.dtype.kind not in "biuf":
                out = self.checked_outputs(out, len(obs))
            return out

        if self.discrete:
            return lambda obs: np.argmax(raw(obs), axis=1)
        low, high, shape = self._low, self._high, self._action_shape
        return lambda obs: np.clip(raw(obs), low, high).reshape((-1, *shape))

    def checked_outputs(self, out, rows: int) -> np.ndarray:
        """``forward``'s outputs for ``rows`` observations as an array, refused (``ActionError``)
        unless they are (rows, action_dim) real numbers: a wrong shape would otherwise reach the
        env broadcast, or fail in numpy with no word of the policy."""
        try:
            array = np.asarray(out.detach().cpu().numpy() if hasattr(out, "detach") else out)
        except (TypeError, ValueError) as error:
            raise ActionError(f"forward returned {type(out).__name__} values that are not an array ({error})") from None
        if array.dtype.kind not in "biuf":
            raise ActionError(f"forward returned {array.dtype} values, not real numbers")
        if array.shape != (rows, self.action_dim):
            what = f"{self.action_dim} logits" if self.discrete else f"{self.action_dim} action values"
            raise ActionError(
                f"forward returned outputs of shape {array.shape} for {rows} observations, but the action space "
                f"{self.action_space} needs ({rows}, {self.action_dim}): {what} per observation"
            )
        return array

    def actor(
        self, params: np.ndarray, normalization: "ObservationNormalization"
    ) -> Callable[[np.ndarray], np.ndarray]:
        """What a rollout does each step: observations (B, obs_dim) → actions of ``bind(params)``,
        its inputs ``normalization.normalize(obs)`` unless the policy ignores them.

        Args:
            params: the block's parameter vectors, (B, num_params) float32.
            normalization: the observation normalisation fixed for the generation.

        Returns:
            A function from observations (B, obs_dim) to B actions.
        """
        act = self.bind(params)
        if not self.uses_observations:
            return act
        normalize = normalization.normalize
        return lambda obs: act(normalize(obs))

    def export(self, params: np.ndarray) -> dict[str, np.ndarray]:
        """One parameter vector as the named arrays of an exported policy, which ``imported`` reads
        back, ``kind`` naming their layout: by default the vector itself, so that any registered
        policy exports."""
        return {"kind": np.str_("params"), "params": np.asarray(params, dtype=np.float32)}

    def imported(self, arrays: dict) -> np.ndarray:
        """The parameter vector that ``export`` wrote as ``arrays``."""
        return np.asarray(arrays["params"], dtype=np.float32)

    def arguments(self) -> dict:
        """The constructor arguments besides the two spaces: what a checkpoint needs to rebuild it.
        By default the attributes named as the constructor's parameters."""
        return constructor_arguments(self, skip=("observation_space", "action_space"))

    def describe(self) -> str:
        return f"{type(self).__name__}: {self.num_params:,} parameters"
