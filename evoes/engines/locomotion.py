"""Gymnasium's MuJoCo locomotion envs rewritten as numpy over many simulations at once.

Each task reads the settings of one gymnasium env instance (its model, ``frame_skip``, reward
weights, healthy ranges, reset noise, observation options) and computes what that env's
``reset`` and ``step`` would return, with the same numpy operations in the same order and
dtypes, for the rows of a block of simulations. ``task_for(env)`` picks the task of a supported
env or raises ``ValueError`` saying why the env is not supported.

Supported: gymnasium 1.x ``HalfCheetah-v5``, ``Ant-v5``, ``Hopper-v5`` and ``Walker2d-v5`` (any
constructor arguments but ``render_mode``), wrapped only in what ``gymnasium.make`` adds.
"""

from dataclasses import dataclass

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.envs.mujoco.ant_v5 import AntEnv
from gymnasium.envs.mujoco.half_cheetah_v5 import HalfCheetahEnv
from gymnasium.envs.mujoco.hopper_v5 import HopperEnv
from gymnasium.envs.mujoco.walker2d_v5 import Walker2dEnv
from gymnasium.utils import seeding

from evoes.util import validation

#: The wrappers ``gymnasium.make`` adds, which change nothing the engine computes.
MAKE_WRAPPERS = (gym.wrappers.TimeLimit, gym.wrappers.OrderEnforcing, gym.wrappers.PassiveEnvChecker)


@dataclass
class Kinematics:
    """The rows of a block's simulations that a task reads, after a reset or a step.

    ``xpos`` and ``cfrc_ext`` are the values gymnasium's ``data`` holds after ``mj_step`` (and
    ``mj_rnePostConstraint``); they are None for tasks that do not read them.
    """

    qpos: np.ndarray
    qvel: np.ndarray
    xpos: np.ndarray | None = None
    cfrc_ext: np.ndarray | None = None


def _range(name: str, value) -> tuple[float, float]:
    """A (low, high) pair of numbers, either end possibly infinite, neither NaN."""
    return validation.sequence(name, value, validation.extended_real, length=2)


def _square_sum(action: np.ndarray) -> np.ndarray:
    """``np.sum(np.square(a))`` of each row: the same pairwise sums numpy does for one row."""
    return np.sum(np.square(action), axis=1)


class LocomotionTask:
    """One gymnasium locomotion env's reset, observation, reward and termination, vectorised."""

    env_class: type = gym.Env
    reads_xpos = False
    reads_contact_forces = False
    #: The env's attributes the task computes with, each set from the constructor argument of the
    #: same name (less the underscore), and the check each must pass for the task to reproduce the env.
    settings = {
        "frame_skip": validation.positive_int,
        "_reset_noise_scale": validation.real,
        "_forward_reward_weight": validation.real,
        "_ctrl_cost_weight": validation.real,
        "_exclude_current_positions_from_observation": validation.boolean,
    }

    def __init__(self, env: gym.Env):
        for attribute, check in self.settings.items():
            check(f"{attribute.lstrip('_')} (an argument of {type(env).__name__})", getattr(env, attribute))
        self.model = env.model
        self.frame_skip = int(env.frame_skip)
        self.dt = env.dt
        self.init_qpos = env.init_qpos.copy()
        self.init_qvel = env.init_qvel.copy()
        self.noise_scale = env._reset_noise_scale
        self.forward_weight = env._forward_reward_weight
        self.ctrl_weight = env._ctrl_cost_weight
        self.exclude_positions = env._exclude_current_positions_from_observation
        self.obs_dim = int(np.prod(env.observation_space.shape))

    def initial_state(self, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """The qpos and qvel ``env.reset(seed=seed)`` sets: the env's noise drawn from its own seeding."""
        rng, _ = seeding.np_random(seed)
        low, high = -self.noise_scale, self.noise_scale
        qpos = self.init_qpos + rng.uniform(low=low, high=high, size=self.model.nq)
        return qpos, self._initial_qvel(rng, low, high)

    def _initial_qvel(self, rng, low, high) -> np.ndarray:
        return self.init_qvel + self.noise_scale * rng.standard_normal(self.model.nv)

    def position(self, s: Kinematics) -> np.ndarray:
        """What the forward velocity is measured from, before a step."""
        return s.qpos[:, 0].copy()

    def observation(self, s: Kinematics) -> np.ndarray:
        raise NotImplementedError

    def outcome(self, before: np.ndarray, s: Kinematics, action: np.ndarray):
        """(reward, terminated, terms): the step's reward, termination and info terms, per row."""
        raise NotImplementedError

    def info(self, qpos: np.ndarray, terms: dict) -> dict:
        """The last step's ``info`` of one simulation, from its final qpos and its terms."""
        raise NotImplementedError


class HalfCheetahTask(LocomotionTask):
    env_class = HalfCheetahEnv

    def observation(self, s):
        position = s.qpos[:, 1:] if self.exclude_positions else s.qpos
        return np.concatenate((position, s.qvel), axis=1)

    def outcome(self, before, s, action):
        x_velocity = (s.qpos[:, 0] - before) / self.dt
        forward_reward = self.forward_weight * x_velocity
        ctrl_cost = self.ctrl_weight * _square_sum(action)
        reward = forward_reward - ctrl_cost
        terms = {"x_velocity": x_velocity, "reward_forward": forward_reward, "reward_ctrl": -ctrl_cost}
        return reward, np.zeros(len(reward), dtype=bool), terms

    def info(self, qpos, terms):
        return {"x_position": qpos[0], **terms}


class AntTask(LocomotionTask):
    """Ant-v5: forward velocity of the main body's ``xpos``, the contact cost from ``cfrc_ext``
    (computed, as gymnasium does, by ``mj_rnePostConstraint`` after the step), healthy-z
    termination."""

    env_class = AntEnv
    reads_xpos = True
    settings = {
        **LocomotionTask.settings,
        "_contact_cost_weight": validation.real,
        "_healthy_reward": validation.real,
        "_terminate_when_unhealthy": validation.boolean,
        "_healthy_z_range": _range,
        "_contact_force_range": _range,
        "_include_cfrc_ext_in_observation": validation.boolean,
    }

    def __init__(self, env):
        super().__init__(env)
        try:
            self.main_body = env.model.body(env._main_body).id
        except (KeyError, TypeError, ValueError, IndexError) as error:
            raise ValueError(
                f"main_body (an argument of {type(env).__name__}) must name or index a body of its model, "
                f"got {env._main_body!r}: {error}"
            ) from None
        self.contact_weight = env._contact_cost_weight
        self.healthy_reward = env._healthy_reward
        self.terminate_when_unhealthy = env._terminate_when_unhealthy
        self.healthy_z_range = env._healthy_z_range
        self.contact_force_range = env._contact_force_range
        self.include_contact_forces = env._include_cfrc_ext_in_observation
        # a zero weight is still a cost of 0.0 * sum(...), so only an exact 0 with no forces in
        # the observation lets the engine skip computing the forces
        self.reads_contact_forces = bool(self.include_contact_forces or self.contact_weight != 0)

    def position(self, s):
        return s.xpos[:, self.main_body, :2].copy()

    def _contact_forces(self, s):
        low, high = self.contact_force_range
        return np.clip(s.cfrc_ext, low, high)

    def observation(self, s):
        position = s.qpos[:, 2:] if self.exclude_positions else s.qpos
        parts = [position, s.qvel]
        if self.include_contact_forces:
            parts.append(self._contact_forces(s)[:, 1:].reshape(len(s.qpos), -1))
        return np.concatenate(parts, axis=1)

    def healthy(self, s):
        min_z, max_z = self.healthy_z_range
        finite = np.isfinite(s.qpos).all(axis=1) & np.isfinite(s.qvel).all(axis=1)
        z = s.qpos[:, 2]
        return finite & (min_z <= z) & (z <= max_z)

    def outcome(self, before, s, action):
        xy_velocity = (s.xpos[:, self.main_body, :2] - before) / self.dt
        x_velocity, y_velocity = xy_velocity[:, 0], xy_velocity[:, 1]
        is_healthy = self.healthy(s)
        forward_reward = x_velocity * self.forward_weight
        healthy_reward = is_healthy * self.healthy_reward
        rewards = forward_reward + healthy_reward
        ctrl_cost = self.ctrl_weight * _square_sum(action)
        if self.reads_contact_forces:
            contact_cost = self.contact_weight * np.sum(np.square(self._contact_forces(s)), axis=(1, 2))
        else:
            contact_cost = np.zeros(len(action))
        costs = ctrl_cost + contact_cost
        reward = rewards - costs
        terminated = ~is_healthy & bool(self.terminate_when_unhealthy)
        terms = {
            "x_velocity": x_velocity,
            "y_velocity": y_velocity,
            "reward_forward": forward_reward,
            "reward_ctrl": -ctrl_cost,
            "reward_contact": -contact_cost,
            "reward_survive": healthy_reward,
        }
        return reward, terminated, terms

    def info(self, qpos, terms):
        return {
            "x_position": qpos[0],
            "y_position": qpos[1],
            "distance_from_origin": np.linalg.norm(qpos[0:2], ord=2),
            **terms,
        }


class _PlanarWalkerTask(LocomotionTask):
    """Hopper-v5 and Walker2d-v5: x from qpos, velocities clipped to ±10 in the observation,
    uniform reset noise on qvel too, termination outside the healthy ranges."""

    settings = {
        **LocomotionTask.settings,
        "_healthy_reward": validation.real,
        "_terminate_when_unhealthy": validation.boolean,
        "_healthy_z_range": _range,
        "_healthy_angle_range": _range,
    }

    def __init__(self, env):
        super().__init__(env)
        self.healthy_reward = env._healthy_reward
        self.terminate_when_unhealthy = env._terminate_when_unhealthy
        self.healthy_z_range = env._healthy_z_range
        self.healthy_angle_range = env._healthy_angle_range

    def _initial_qvel(self, rng, low, high):
        return self.init_qvel + rng.uniform(low=low, high=high, size=self.model.nv)

    def observation(self, s):
        position = s.qpos[:, 1:] if self.exclude_positions else s.qpos
        return np.concatenate((position, np.clip(s.qvel, -10, 10)), axis=1)

    def healthy(self, s):
        z, angle = s.qpos[:, 1], s.qpos[:, 2]
        min_z, max_z = self.healthy_z_range
        min_angle, max_angle = self.healthy_angle_range
        return (min_z < z) & (z < max_z) & (min_angle < angle) & (angle < max_angle)

    def outcome(self, before, s, action):
        x_velocity = (s.qpos[:, 0] - before) / self.dt
        is_healthy = self.healthy(s)
        forward_reward = self.forward_weight * x_velocity
        healthy_reward = is_healthy * self.healthy_reward
        rewards = forward_reward + healthy_reward
        ctrl_cost = self.ctrl_weight * _square_sum(action)
        reward = rewards - ctrl_cost
        terminated = ~is_healthy & bool(self.terminate_when_unhealthy)
        terms = {
            "x_velocity": x_velocity,
            "reward_forward": forward_reward,
            "reward_ctrl": -ctrl_cost,
            "reward_survive": healthy_reward,
        }
        return reward, terminated, terms

    def info(self, qpos, terms):
        return {
            "x_position": qpos[0],
            "z_distance_from_origin": qpos[1] - self.init_qpos[1],
            "x_velocity": terms["x_velocity"],
            "reward_forward": terms["reward_forward"],
            "reward_ctrl": terms["reward_ctrl"],
            "reward_survive": terms["reward_survive"],
        }


class HopperTask(_PlanarWalkerTask):
    env_class = HopperEnv
    settings = {**_PlanarWalkerTask.settings, "_healthy_state_range": _range}

    def __init__(self, env):
        super().__init__(env)
        self.healthy_state_range = env._healthy_state_range

    def healthy(self, s):
        min_state, max_state = self.healthy_state_range
        state = np.concatenate((s.qpos, s.qvel), axis=1)[:, 2:]
        healthy_state = np.all(np.logical_and(min_state < state, state < max_state), axis=1)
        return healthy_state & super().healthy(s)


class Walker2dTask(_PlanarWalkerTask):
    env_class = Walker2dEnv


TASKS = (HalfCheetahTask, AntTask, HopperTask, Walker2dTask)


def unsupported_reason(env: gym.Env) -> str | None:
    """Why the MuJoCo engine cannot reproduce ``env`` exactly, or None if it can."""
    names = ", ".join(t.env_class.__name__ for t in TASKS)
    layer = env
    while isinstance(layer, gym.Wrapper):
        if type(layer) not in MAKE_WRAPPERS:
            return (
                f"it is wrapped in {type(layer).__name__}, which the mujoco engine cannot reproduce "
                f"(only the TimeLimit, OrderEnforcing and PassiveEnvChecker that gymnasium.make adds)"
            )
        layer = layer.env
    if not any(type(layer) is t.env_class for t in TASKS):
        return (
            f"it is a {type(layer).__module__}.{type(layer).__name__}; the mujoco engine supports gymnasium's {names}"
        )
    if layer.render_mode is not None:
        return f"it renders (render_mode={layer.render_mode!r}); the mujoco engine does not"
    return None


def supported_class(env: gym.Env) -> bool:
    """Whether ``env`` is, under its wrappers, one of the classes the mujoco engine has a task for."""
    return any(type(env.unwrapped) is t.env_class for t in TASKS)


def same_model(a: mujoco.MjModel, b: mujoco.MjModel) -> bool:
    """Whether two models hold the same numbers in every array and option (an instance whose model
    was edited after ``gymnasium.make`` is not the env its id makes)."""
    for name in dir(a):
        if name.startswith("_"):
            continue
        x, y = getattr(a, name, None), getattr(b, name, None)
        if isinstance(x, np.ndarray) and not (
            isinstance(y, np.ndarray) and x.shape == y.shape and np.array_equal(x, y)
        ):
            return False
    options = ("timestep", "gravity", "wind", "density", "viscosity", "integrator", "iterations", "tolerance")
    return all(np.array_equal(getattr(a.opt, o), getattr(b.opt, o)) for o in options)


def task_for(env: gym.Env) -> LocomotionTask:
    """The task computing what ``env`` computes; ``ValueError`` if the engine cannot reproduce it."""
    reason = unsupported_reason(env)
    if reason is not None:
        raise ValueError(f"the mujoco engine cannot run this env: {reason}; use engine='gymnasium'")
    unwrapped = env.unwrapped
    return next(t for t in TASKS if type(unwrapped) is t.env_class)(unwrapped)


def max_episode_steps(env: gym.Env) -> int | None:
    """The TimeLimit gymnasium.make put around ``env``, if any."""
    layer = env
    while isinstance(layer, gym.Wrapper):
        if isinstance(layer, gym.wrappers.TimeLimit):
            return layer._max_episode_steps
        layer = layer.env
    return None
