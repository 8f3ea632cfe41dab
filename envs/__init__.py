"""Gymnasium envs, wrappers and presets for the paper's tasks; importing this registers them."""

from typing import Any

import gymnasium as gym

from evoes.envs import mujoco_messages
from evoes.envs.interference_pattern import MOST_SENSITIVE_X, InterferencePatternEnv, interference
from evoes.envs.presets import PRESETS, Preset, preset_for
from evoes.envs.wrappers import FlatGoalEnv, ForwardProgressReward, GoalPositionInfo, make_maze


def register_envs() -> None:
    """Register every preset id with Gymnasium (idempotent)."""
    for env_id, preset in PRESETS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point=preset.entry_point,
                max_episode_steps=preset.max_episode_steps,
                kwargs=dict(preset.kwargs),
            )


def make_env(env_id: str, **kwargs: Any) -> gym.Env:
    """``gymnasium.make`` plus what evoes needs: Dict observations flattened into a Box.

    Args:
        env_id: a Gymnasium id (evoes' presets are registered on import).
        **kwargs: ``gymnasium.make``'s keywords, for the env's constructor.

    Returns:
        The env, wrapped in ``FlattenObservation`` where its observations are a Dict.
    """
    env = gym.make(env_id, **kwargs)
    if isinstance(env.observation_space, gym.spaces.Dict):
        env = gym.wrappers.FlattenObservation(env)
    return env


register_envs()
mujoco_messages.install()

__all__ = [
    "make_env",
    "register_envs",
    "InterferencePatternEnv",
    "interference",
    "MOST_SENSITIVE_X",
    "GoalPositionInfo",
    "FlatGoalEnv",
    "ForwardProgressReward",
    "make_maze",
    "PRESETS",
    "Preset",
    "preset_for",
]
