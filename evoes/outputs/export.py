"""Exported policies: a trained mean policy as plain arrays in one ``.npz``, with no pickle.

``export_policy(trainer, "policy.npz")`` writes the policy's registered name and arguments, its
parameters as ``Policy.export`` lays them out (``kind``: ``mlp``, the layers as ``weight_i`` and
``bias_i``; ``constant``, the ``output``; ``params``, the parameter vector of any other registered
policy), the observation statistics and both spaces.
``load_policy("policy.npz")`` rebuilds the policy from the registry and returns a callable
observation → action that acts through ``Policy.actor``, the code the trainer's rollouts run
(normalise and clip the observation, forward, clip to the action bounds or take the argmax),
with no trainer and no torch:

    import evoes, gymnasium as gym
    policy = evoes.load_policy("policy.npz")
    env = evoes.envs.make_env(policy.env_id, **policy.env_kwargs)
    obs, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(policy(obs))
    action, _ = policy.predict(obs, deterministic=True)   # stable-baselines3's call

An observation of another shape than the policy's is refused, naming the env it was trained on.

Files of format version 1 (MLP and constant policies only, named by ``kind``) still load.
"""

import json
import os
from typing import Any

import gymnasium as gym
import numpy as np

from evoes.util import bounded_reads, validation
from evoes.rollouts.messages import ObservationNormalization
from evoes.outputs.mean_policy import MeanPolicy, component_index
from evoes.checkpoint.by_name import build_policy, policy_spec
from evoes.version import __version__

FORMAT = "evoes-policy"
VERSION = 2
#: The most an exported policy may unpack to: its parameters (float32) and observation statistics.
POLICY_BYTES = 4 * 2**30


@validation.keyword_hints
def export_policy(trainer: Any, path: str | os.PathLike, component: int | None = None) -> str:
    """Write ``trainer``'s mean policy (or mixture ``component``'s centre) to ``path``; returns the path.

    Args:
        trainer: the ``Trainer`` whose population's mean (and observation statistics) is written.
        path: the ``.npz`` file to write (a folder above it must exist).
        component: a mixture's component (default 0).

    Returns:
        The path written; ``load_policy(path)`` acts as the rollouts did, without torch.

    Raises:
        TypeError: a policy whose arguments are not JSON.
        ValueError: a path that cannot be written, or a component the population lacks.
    """
    validation.writable_file("path", path)
    policy, population = trainer.policy, trainer.population
    component = component_index(population, component)
    spec = policy_spec(policy)
    try:
        described = json.dumps(spec)
    except TypeError as error:
        raise TypeError(
            f"an exported policy keeps its arguments as JSON, and those of {spec['name']!r} are not "
            f"({error}): {spec['arguments']!r}"
        ) from None
    arrays = policy.export(np.asarray(population.centers()[component], dtype=np.float32))
    normalization = trainer.obs_stats.normalization()
    observation = policy.observation_space
    fields = {
        "format": np.str_(FORMAT),
        "version": np.int64(VERSION),
        "policy": np.str_(described),
        "observation_shape": np.asarray(observation.shape, dtype=np.int64),
        "observation_low": np.broadcast_to(observation.low, observation.shape),
        "observation_high": np.broadcast_to(observation.high, observation.shape),
        "uses_observations": np.bool_(policy.uses_observations),
        "obs_mean": normalization.mean,
        "obs_std": normalization.std,
        "obs_clip": np.float32(normalization.clip),
        "metadata": np.str_(json.dumps(_metadata(trainer, component))),
        **_action_fields(policy),
    }
    clash = sorted(fields.keys() & arrays.keys())
    if clash:
        raise ValueError(
            f"{type(policy).__name__}.export names arrays {clash}, which the exported file keeps for itself"
        )
    path = os.fspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "wb") as handle:
        np.savez(handle, **fields, **arrays)
    return path


def _metadata(trainer, component: int) -> dict:
    return {
        "env_id": trainer.env_id,
        "env_kwargs": getattr(trainer, "env_kwargs", {}),
        "horizon": trainer.horizon,
        "generation": trainer.generation,
        "strategy": getattr(trainer.strategy, "name", type(trainer.strategy).__name__),
        "component": component,
        "evoes_version": __version__,
    }


def _action_fields(policy) -> dict:
    if policy.discrete:
        return {"action_type": "discrete", "action_n": np.int64(policy.action_dim)}
    space = policy.action_space
    return {
        "action_type": "box",
        "action_low": np.broadcast_to(space.low, space.shape).reshape(-1).astype(np.float32),
        "action_high": np.broadcast_to(space.high, space.shape).reshape(-1).astype(np.float32),
        "action_shape": np.asarray(space.shape, dtype=np.int64),
    }


def _version_1_spec(arrays: dict) -> dict:
    """The registered policy that a version-1 file's ``kind`` stands for."""
    if str(arrays["kind"]) == "constant":
        return {"name": "constant", "arguments": {}}
    return {
        "name": "mlp",
        "arguments": {"hidden": [int(arrays[f"bias_{i}"].shape[0]) for i in range(int(arrays["layers"]) - 1)]},
    }


class ExportedPolicy(MeanPolicy):
    """observation → action for one exported policy; also takes a batch (N, *observation_shape),
    and answers stable-baselines3's ``predict``."""

    def __init__(self, path: str | os.PathLike):
        path = os.fspath(path)
        try:
            bounded_reads.check_archive(path, POLICY_BYTES)
            with np.load(path, allow_pickle=False) as data:
                arrays = {key: data[key] for key in data.files}
        except bounded_reads.TooLarge:
            raise
        except (OSError, ValueError) as error:
            raise ValueError(f"{path} is not an exported evoes policy: {error}") from None
        if str(arrays.get("format", "")) != FORMAT:
            raise ValueError(
                f"{path} is not an exported evoes policy (write one with `evoes export` or evoes.export_policy)"
            )
        if int(arrays["version"]) > VERSION:
            raise ValueError(f"{path} has policy format {int(arrays['version'])}; this evoes reads up to {VERSION}")
        self.path = path
        self.metadata = json.loads(str(arrays["metadata"]))
        self.env_kwargs = self.metadata.get("env_kwargs") or {}
        self.horizon = self.metadata.get("horizon")
        self.observation_shape = tuple(int(d) for d in arrays["observation_shape"])
        self.discrete = str(arrays["action_type"]) == "discrete"
        if not self.discrete:
            self.action_low, self.action_high = arrays["action_low"], arrays["action_high"]
            self.action_shape = tuple(int(d) for d in arrays["action_shape"])
        spec = json.loads(str(arrays["policy"])) if "policy" in arrays else _version_1_spec(arrays)
        self.kind = str(arrays["kind"])
        policy = build_policy(spec)(self._observation_space(arrays), self._action_space(arrays))
        params = policy.imported(arrays)
        if params.shape != (policy.num_params,):
            raise ValueError(
                f"{path} holds {params.size} parameters for a {spec['name']!r} policy of {policy.num_params}"
            )
        normalization = ObservationNormalization(arrays["obs_mean"], arrays["obs_std"], arrays["obs_clip"])
        super().__init__(policy, params, normalization, self.metadata.get("env_id"), source=f"the policy in {path}")

    def _observation_space(self, arrays: dict) -> gym.spaces.Box:
        if "observation_low" not in arrays:
            return gym.spaces.Box(-np.inf, np.inf, self.observation_shape, dtype=np.float32)
        low, high = arrays["observation_low"], arrays["observation_high"]
        return gym.spaces.Box(low, high, self.observation_shape, dtype=low.dtype)

    def _action_space(self, arrays: dict) -> gym.Space:
        if self.discrete:
            return gym.spaces.Discrete(int(arrays["action_n"]))
        shape = self.action_shape
        return gym.spaces.Box(self.action_low.reshape(shape), self.action_high.reshape(shape), shape, dtype=np.float32)

    def __repr__(self) -> str:
        sizes = list(getattr(self.policy, "sizes", ()))
        return f"ExportedPolicy({self.kind} {sizes or ''} for {self.env_id}, from {self.path})"


@validation.keyword_hints
def load_policy(path: str | os.PathLike) -> ExportedPolicy:
    """The policy exported to ``path``: a callable observation → action (numpy only)."""
    return ExportedPolicy(path)
