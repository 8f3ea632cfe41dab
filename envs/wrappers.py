"""Small Gymnasium wrappers that record what behaviour extractors need."""

import gymnasium as gym
import numpy as np


class GoalPositionInfo(gym.Wrapper):
    """Copies a goal-conditioned env's ``achieved_goal`` (the maze agent's x, y) into ``info``
    as ``x_position`` / ``y_position``, where ``final_xy`` reads it."""

    def _annotate(self, observation, info):
        x, y = np.asarray(observation["achieved_goal"], dtype=np.float64)[:2]
        info = dict(info)
        info["x_position"], info["y_position"] = float(x), float(y)
        return info

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        return observation, self._annotate(observation, info)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        return observation, reward, terminated, truncated, self._annotate(observation, info)


def make_maze(maze_id: str, **kwargs) -> gym.Env:
    """A gymnasium-robotics maze with its position in ``info`` and its Dict observation flattened."""
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    env = gym.make(maze_id, **kwargs)
    return gym.wrappers.FlattenObservation(GoalPositionInfo(env))


class ForwardProgressReward(gym.Wrapper):
    """Reward = the step's progress along +x (info ``x_position``), so an episode's return is its
    final x minus its initial x: the fast-adaptation task of the paper's 5.3 for reward-based
    learners such as PPO."""

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        self._x = float(info.get("x_position", self.env.unwrapped.data.qpos[0]))
        return observation, info

    def step(self, action):
        observation, _, terminated, truncated, info = self.env.step(action)
        x = float(info.get("x_position", self.env.unwrapped.data.qpos[0]))
        reward, self._x = x - self._x, x
        return observation, reward, terminated, truncated, info
