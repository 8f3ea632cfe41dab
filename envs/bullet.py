"""PyBullet's HalfCheetah and Ant, the paper's simulator, as plain Gymnasium envs evoes trains on.

The robots come from ``pybullet-envs-gymnasium`` (the optional extra ``evoes[bullet]``). As in the
authors' code, the policy sees PyBullet's observation as it is: height change, the sine and cosine
of the angle to a walk target 1 km along +x, body velocities, roll and pitch, joint positions and
speeds, foot contacts, clipped to ±5; no absolute position. ``position_in_observation=True``
appends the body position, x (HalfCheetah) or (x, y) (Ant), as the paper's text describes the
inputs. ``info`` carries ``x_position`` and ``y_position``: PyBullet's ``robot.body_xyz``, the mean
x and y of the robot's parts, which the authors' code reads as the behaviour, so ``final_x`` and
``final_xy`` read it too. A step is 0.0165 s of simulated time (four substeps of 0.004125 s).
"""

import contextlib
import os
import sys

import gymnasium as gym
import numpy as np

from evoes.util import validation

#: PyBullet's ids and how many coordinates of the body position each appends with ``position_in_observation``.
POSITION_AXES = {"HalfCheetahBulletEnv-v0": 1, "AntBulletEnv-v0": 2}
INSTALL_HINT = 'pip install "evoes[bullet]"'


def bullet_env_class(bullet_id: str) -> type:
    """PyBullet's env class for ``bullet_id``; ``ImportError`` naming the extra if it is not installed."""
    bullet_id = validation.one_of("bullet_id", bullet_id, tuple(POSITION_AXES))
    try:
        import pybullet_envs_gymnasium  # noqa: F401  (registers the Bullet ids with gymnasium)
    except ImportError as error:
        raise ImportError(f"{bullet_id} needs pybullet and pybullet-envs-gymnasium: {INSTALL_HINT}") from error
    return gym.envs.registration.load_env_creator(gym.spec(bullet_id).entry_point)


@contextlib.contextmanager
def _quiet_stdout():
    """Send file descriptor 1 to /dev/null: PyBullet's C code prints ``argv[0]=`` there on connecting,
    which would mix into a run's JSON lines."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


class BulletLocomotionEnv(gym.Env):
    """PyBullet's ``bullet_id`` robot with its body position in ``info``, and in the observation
    with ``position_in_observation``. An env of its own rather than a wrapper, so that
    ``unwrapped`` (what env checkers and behaviours see) is this env; PyBullet's stays reachable
    as ``bullet_env``, its robot as ``robot``."""

    def __init__(self, bullet_id: str, position_in_observation: bool = False, render_mode: str | None = None):
        self.position_in_observation = validation.boolean("position_in_observation", position_in_observation)
        self.bullet_env = bullet_env_class(bullet_id)(render_mode=render_mode)
        self.bullet_id = bullet_id
        self.axes = POSITION_AXES[bullet_id] if self.position_in_observation else 0
        space = self.bullet_env.observation_space
        if self.axes:
            space = gym.spaces.Box(
                np.append(space.low, [-np.inf] * self.axes).astype(np.float32),
                np.append(space.high, [np.inf] * self.axes).astype(np.float32),
                dtype=np.float32,
            )
        self.observation_space = space
        self.action_space = self.bullet_env.action_space
        self.metadata = self.bullet_env.metadata
        self.render_mode = render_mode

    @property
    def robot(self):
        return self.bullet_env.robot

    @property
    def dt(self) -> float:
        """Simulated seconds a step, as MuJoCo envs' ``dt`` (PyBullet's scene exists from the first reset on)."""
        if self.bullet_env.scene is None:
            raise RuntimeError(f"{self.bullet_id} has no scene before its first reset")
        return self.bullet_env.scene.dt

    def _observe(self, observation) -> tuple[np.ndarray, dict]:
        x, y, _ = self.bullet_env.robot.body_xyz
        observation = np.asarray(observation, dtype=np.float32)
        if self.axes:
            observation = np.append(observation, np.array([x, y][: self.axes], dtype=np.float32))
        return observation, {"x_position": float(x), "y_position": float(y)}

    def reset(self, *, seed=None, options=None):
        """PyBullet's reset. The first one connects and loads the robot, then saves the state that
        every later reset restores; an episode from that first load differs from the same seed's
        restored episodes in the last bits, so a throwaway reset comes first and every episode
        starts from the restored state: the same seed gives the same episode whatever came before."""
        super().reset(seed=seed)
        if self.bullet_env.physicsClientId < 0:
            with _quiet_stdout():
                self.bullet_env.reset()
        observation, _ = self.bullet_env.reset(seed=seed, options=options)
        return self._observe(observation)

    def step(self, action):
        observation, reward, terminated, truncated, _ = self.bullet_env.step(action)
        observation, info = self._observe(observation)
        return observation, float(reward), bool(terminated), bool(truncated), info

    def render(self):
        return self.bullet_env.render()

    def close(self):
        self.bullet_env.close()
