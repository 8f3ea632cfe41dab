"""Exported policies: a trained mean policy as plain arrays in one ``.npz``, run with numpy alone.

``export_policy(trainer, "policy.npz")`` writes the layers, the observation statistics and the
action bounds; ``load_policy("policy.npz")`` returns a callable observation → action that does
what the trainer's rollouts do (normalise and clip the observation, forward, clip to the action
bounds or take the argmax) with no trainer, no torch and no pickle:

    import evoes, gymnasium as gym
    policy = evoes.load_policy("policy.npz")
    env = evoes.envs.make_env(policy.env_id, **policy.env_kwargs)
    obs, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(policy(obs))
"""

import json
import os

import numpy as np

from evoes import validation

FORMAT = "evoes-policy"
VERSION = 1


def export_policy(trainer, path: str | os.PathLike, component: int | None = None) -> str:
    """Write ``trainer``'s mean policy (or mixture ``component``'s centre) to ``path``; returns the path."""
    from evoes import __version__
    from evoes.policies import ConstantPolicy, MLPPolicy

    validation.writable_file("path", path)
    policy, population = trainer.policy, trainer.population
    centers = population.centers()
    if component is None:
        if len(centers) > 1:
            raise ValueError(f"the population is a mixture of {len(centers)} components: choose one with component= "
                             f"(evoes export CHECKPOINT --component K), K from 0 to {len(centers) - 1}")
        component = 0
    if not (isinstance(component, int) and 0 <= component < len(centers)):
        raise ValueError(f"component must be in 0..{len(centers) - 1}, got {component!r}")
    params = np.asarray(centers[component], dtype=np.float32)
    arrays = {}
    if isinstance(policy, MLPPolicy):
        kind, offset = "mlp", 0
        for i, (fan_in, fan_out) in enumerate(zip(policy.sizes[:-1], policy.sizes[1:])):
            arrays[f"weight_{i}"] = params[offset : offset + fan_in * fan_out].reshape(fan_in, fan_out)
            offset += fan_in * fan_out
            arrays[f"bias_{i}"] = params[offset : offset + fan_out]
            offset += fan_out
    elif isinstance(policy, ConstantPolicy):
        kind, arrays["output"] = "constant", params
    else:
        raise TypeError(f"export supports MLPPolicy, LinearPolicy and ConstantPolicy; {type(policy).__name__} has no exported form")
    obs_mean, obs_std = trainer.obs_stats.snapshot()
    if policy.discrete:
        action = {"action_type": "discrete", "action_n": np.int64(policy.action_dim)}
    else:
        space = policy.action_space
        action = {"action_type": "box",
                  "action_low": np.broadcast_to(space.low, space.shape).reshape(-1).astype(np.float32),
                  "action_high": np.broadcast_to(space.high, space.shape).reshape(-1).astype(np.float32),
                  "action_shape": np.asarray(space.shape, dtype=np.int64)}
    metadata = {
        "env_id": trainer.env_id,
        "env_kwargs": getattr(trainer, "env_kwargs", {}),
        "generation": trainer.generation,
        "strategy": getattr(trainer.strategy, "name", type(trainer.strategy).__name__),
        "component": component,
        "evoes_version": __version__,
    }
    path = os.fspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "wb") as handle:
        np.savez(
            handle,
            format=np.str_(FORMAT),
            version=np.int64(VERSION),
            kind=np.str_(kind),
            layers=np.int64(len(policy.sizes) - 1 if kind == "mlp" else 0),
            activation=np.str_("tanh"),
            observation_shape=np.asarray(policy.observation_space.shape, dtype=np.int64),
            uses_observations=np.bool_(policy.uses_observations),
            obs_mean=obs_mean,
            obs_std=obs_std,
            obs_clip=np.float32(trainer.obs_stats.clip),
            metadata=np.str_(json.dumps(metadata)),
            **action,
            **arrays,
        )
    return path


class ExportedPolicy:
    """observation → action for one exported policy; also takes a batch (N, *observation_shape)."""

    def __init__(self, path: str | os.PathLike):
        path = os.fspath(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {key: data[key] for key in data.files}
        except (OSError, ValueError) as error:
            raise ValueError(f"{path} is not an exported evoes policy: {error}") from None
        if str(arrays.get("format", "")) != FORMAT:
            raise ValueError(f"{path} is not an exported evoes policy (write one with `evoes export` or evoes.export_policy)")
        if int(arrays["version"]) > VERSION:
            raise ValueError(f"{path} has policy format {int(arrays['version'])}; this evoes reads up to {VERSION}")
        self.path = path
        self.kind = str(arrays["kind"])
        self.metadata = json.loads(str(arrays["metadata"]))
        self.env_id = self.metadata.get("env_id")
        self.env_kwargs = self.metadata.get("env_kwargs") or {}
        self.observation_shape = tuple(int(d) for d in arrays["observation_shape"])
        self.obs_dim = int(np.prod(self.observation_shape))
        self.uses_observations = bool(arrays["uses_observations"])
        self.obs_mean, self.obs_std = arrays["obs_mean"], arrays["obs_std"]
        self.obs_clip = np.float32(arrays["obs_clip"])
        self.layers = [(arrays[f"weight_{i}"], arrays[f"bias_{i}"]) for i in range(int(arrays["layers"]))]
        self.output = arrays.get("output")
        self.discrete = str(arrays["action_type"]) == "discrete"
        if not self.discrete:
            self.action_low, self.action_high = arrays["action_low"], arrays["action_high"]
            self.action_shape = tuple(int(d) for d in arrays["action_shape"])

    def __call__(self, observation):
        x = np.asarray(observation, dtype=np.float32)
        single = x.ndim <= 1 or x.shape == self.observation_shape
        x = x.reshape(-1, self.obs_dim)
        if self.uses_observations:
            x = np.clip((x - self.obs_mean) / self.obs_std, -self.obs_clip, self.obs_clip)
        if self.kind == "constant":
            out = np.broadcast_to(self.output, (len(x), len(self.output)))
        else:
            # One row at a time, as the trainer's block forward multiplies them.
            out = x[:, None, :]
            for i, (w, b) in enumerate(self.layers):
                out = np.matmul(out, w[None])
                out += b
                if i != len(self.layers) - 1:
                    np.tanh(out, out=out)
            out = out[:, 0, :]
        if self.discrete:
            actions = np.argmax(out, axis=1)
            return int(actions[0]) if single else actions
        actions = np.clip(out, self.action_low, self.action_high).reshape((-1, *self.action_shape))
        return actions[0] if single else actions

    def __repr__(self) -> str:
        sizes = [w.shape[0] for w, _ in self.layers] + [self.layers[-1][0].shape[1]] if self.layers else []
        return f"ExportedPolicy({self.kind} {sizes or ''} for {self.env_id}, from {self.path})"


def load_policy(path: str | os.PathLike) -> ExportedPolicy:
    """The policy exported to ``path``: a callable observation → action (numpy only)."""
    return ExportedPolicy(path)
