"""Small Gymnasium wrappers that record what behaviour extractors need."""

from typing import Any

import gymnasium as gym
import numpy as np

from evoes.util import validation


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


class FlatGoalEnv(gym.Env):
    """A goal-conditioned env seen as the plain env evoes trains on: the Dict observation
    flattened into a Box (``FlattenObservation``'s order), the achieved goal's (x, y) in ``info``.

    It is an ``Env`` of its own, not a wrapper, so ``unwrapped`` is this env and has no
    ``compute_reward``: tools such as SB3's ``check_env`` then check it as the Box-observation env
    it is, instead of as a goal env whose observations should be Dicts. The goal env stays
    reachable as ``goal_env``.
    """

    def __init__(self, goal_env: gym.Env):
        self.goal_env = goal_env
        self._flat = gym.wrappers.FlattenObservation(GoalPositionInfo(goal_env))
        self.observation_space = self._flat.observation_space
        self.action_space = self._flat.action_space
        self.metadata = goal_env.metadata
        self.render_mode = goal_env.render_mode

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self._flat.reset(seed=seed, options=options)

    def step(self, action):
        return self._flat.step(action)

    def render(self):
        return self._flat.render()

    def close(self):
        self._flat.close()


def make_maze(maze_id: str, **kwargs: Any) -> gym.Env:
    """A gymnasium-robotics maze with its position in ``info`` and its Dict observation flattened.

    Args:
        maze_id: a gymnasium-robotics id, such as ``"PointMaze_UMaze-v3"``.
        **kwargs: ``gymnasium.make``'s keywords for it.

    Returns:
        The maze wrapped in ``FlatGoalEnv``.

    Raises:
        ImportError: gymnasium-robotics is not installed.
    """
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    return FlatGoalEnv(gym.make(maze_id, **kwargs))


class ForwardProgressReward(gym.Wrapper):
    """Reward = the step's progress along +x (info ``x_position``), or along -x with
    ``direction=-1``, so an episode's return is its signed distance travelled: the fast-adaptation
    task of the paper's 5.3 for reward-based learners such as PPO.

    Args:
        env: a MuJoCo locomotion env (its x from ``info["x_position"]``, else ``qpos[0]``).
        direction: 1 rewards progress along +x, -1 along -x.

    Raises:
        TypeError: ``direction`` is not an integer.
        ValueError: ``direction`` is neither 1 nor -1.
    """

    def __init__(self, env: gym.Env, direction: int = 1):
        super().__init__(env)
        if validation.integer("direction", direction) not in (1, -1):
            raise ValueError(f"direction must be 1 (+x) or -1 (-x), got {direction!r}")
        self.direction = direction

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        self._x = float(info.get("x_position", self.env.unwrapped.data.qpos[0]))
        return observation, info

    def step(self, action):
        observation, _, terminated, truncated, info = self.env.step(action)
        x = float(info.get("x_position", self.env.unwrapped.data.qpos[0]))
        reward, self._x = self.direction * (x - self._x), x
        return observation, reward, terminated, truncated, info
