"""Gymnasium envs and presets for the paper's tasks; importing this registers them."""

import gymnasium as gym

from evoes.envs.interference_pattern import MOST_SENSITIVE_X, InterferencePatternEnv, interference
from evoes.envs.presets import PRESETS, Preset, preset_for


def register_envs() -> None:
    if "evoes/InterferencePattern-v0" not in gym.registry:
        gym.register(
            id="evoes/InterferencePattern-v0",
            entry_point="evoes.envs.interference_pattern:InterferencePatternEnv",
            max_episode_steps=1,
        )


register_envs()

__all__ = ["make_env", "InterferencePatternEnv", "interference", "MOST_SENSITIVE_X", "PRESETS", "Preset", "preset_for", "register_envs"]


def make_env(env_id: str, **kwargs) -> gym.Env:
    """``gymnasium.make`` plus what evoes needs: Dict observations flattened into a Box."""
    env = gym.make(env_id, **kwargs)
    if isinstance(env.observation_space, gym.spaces.Dict):
        env = gym.wrappers.FlattenObservation(env)
    return env
