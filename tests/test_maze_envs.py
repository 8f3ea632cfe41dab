"""The maze presets are plain Box-observation envs that pass stable-baselines3's check_env."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

from evoes.envs import GoalPositionInfo, make_env


@pytest.mark.parametrize(
    "env_id, maze_id", [("evoes/PointMaze-v0", "PointMaze_UMaze-v3"), ("evoes/AntMaze-v0", "AntMaze_UMaze-v5")]
)
def test_maze_passes_check_env_and_keeps_its_observations(env_id, maze_id):
    env = make_env(env_id)
    assert isinstance(env.observation_space, gym.spaces.Box)
    assert not hasattr(env.unwrapped, "compute_reward") and hasattr(env.unwrapped.goal_env.unwrapped, "compute_reward")
    check_env(env)  # raises on failure
    observation, info = env.reset(seed=3)
    reference = gym.wrappers.FlattenObservation(GoalPositionInfo(gym.make(maze_id)))
    expected, expected_info = reference.reset(seed=3)
    assert np.array_equal(observation, expected) and info["x_position"] == expected_info["x_position"]
    action = env.action_space.sample()
    assert np.array_equal(env.step(action)[0], reference.step(action)[0])
