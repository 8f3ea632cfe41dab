"""Many copies of one gymnasium MuJoCo env as the rows of a ``mujoco.batch.Batch``: a batch of
envs (``evoes.engines.batch``) that the mujoco engine steps."""

import functools
import time

import gymnasium as gym
import mujoco
import numpy as np
from mujoco.batch import Batch, SimulationError

from evoes.engines.batch import RowError
from evoes.engines.locomotion import Kinematics, max_episode_steps, task_for

#: The state of one simulation: a row of the batch's state array.
STATE = mujoco.mjtState.mjSTATE_INTEGRATION


class SimulationView:
    """One simulation at its episode's end, standing in for the env in ``Episode.env``.

    ``data`` is an ``MjData`` holding the simulation's final integration state (``qpos``,
    ``qvel``, ``act``, ``ctrl``, ``time``, the warm start); its other fields are those of
    ``mj_forward`` at that state (gymnasium's env would still hold the last substep's
    kinematics). It is made on first access. ``model`` is the batch's model and ``unwrapped``
    the view itself, so extractors written for ``episode.env.data.qpos`` work unchanged.
    """

    def __init__(self, model: mujoco.MjModel, state: np.ndarray):
        self.model = model
        self.state = state

    @functools.cached_property
    def data(self) -> mujoco.MjData:
        data = mujoco.MjData(self.model)
        mujoco.mj_setState(self.model, data, self.state, STATE)
        mujoco.mj_forward(self.model, data)
        return data

    @property
    def unwrapped(self) -> "SimulationView":
        return self


class MujocoBatchEnv:
    """``nsim`` copies of ``env`` stepped in one C call, on ``nthread`` threads with the GIL
    released; each row's reset and step give what its own copy of ``env`` would give.

    It is a batch of envs as ``evoes.engines.batch`` describes them: no autoreset, rows named
    in each call. Observations, rewards and terminations come from ``evoes.engines.locomotion``
    (``ValueError`` for an env it does not support); the TimeLimit of ``gymnasium.make`` truncates.

    Where the reward or observation reads contact forces (Ant's contact cost), the last substep
    of each row runs on an ``MjData`` of its own followed by ``mj_rnePostConstraint``, as
    gymnasium's ``step`` does, since the batch does not keep those forces.
    """

    def __init__(self, env: gym.Env, nsim: int, nthread: int = 1):
        if isinstance(nthread, bool) or not isinstance(nthread, int) or nthread < 0:
            raise ValueError(f"nthread must be a non-negative integer (0: all CPUs), got {nthread!r}")
        self.task = task = task_for(env)
        self.max_episode_steps = max_episode_steps(env)
        self.model = model = task.model
        self.batch = batch = Batch(model, nsim, nthread=nthread)
        self.nsim = nsim
        self.qpos, self.qvel, self.ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
        self.xpos = batch.bind("xpos")
        if task.reads_contact_forces:
            self._data = mujoco.MjData(model)
            self.xpos = np.zeros((nsim, model.nbody, 3))
            self.cfrc_ext = np.zeros((nsim, model.nbody, 6))
        self.elapsed = np.zeros(nsim, dtype=np.int64)
        self.physics_seconds = 0.0

    def _select(self, rows: np.ndarray):
        """Row selector and batch ids for sorted unique ``rows``: slices where they are a range."""
        n = len(rows)
        if n == self.nsim:
            return slice(None), None
        if n and rows[-1] - rows[0] == n - 1:
            return slice(int(rows[0]), int(rows[-1]) + 1), rows.astype(np.int32)
        return rows, rows.astype(np.int32)

    def _kinematics(self, sel) -> Kinematics:
        task = self.task
        return Kinematics(
            self.qpos[sel],
            self.qvel[sel],
            self.xpos[sel] if task.reads_xpos else None,
            self.cfrc_ext[sel] if task.reads_contact_forces else None,
        )

    def reset(self, rows: np.ndarray, seeds) -> np.ndarray:
        """Reset ``rows`` as ``env.reset(seed=seeds[i])`` would; their observations, float64.
        ``RowError`` names the row whose seed could not be used."""
        rows = np.asarray(rows)
        sel, ids = self._select(rows)
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        for k, seed in zip(rows, seeds):
            try:
                self.qpos[k], self.qvel[k] = self.task.initial_state(int(seed))
            except Exception as error:
                raise RowError(int(k), error) from error
        self.batch.forward(ids)
        if self.task.reads_contact_forces:
            self.xpos[sel] = self.batch.bind("xpos")[sel]
            self.cfrc_ext[sel] = 0.0
        self.elapsed[sel] = 0
        return self.task.observation(self._kinematics(sel))

    def step(self, actions: np.ndarray, rows: np.ndarray):
        """Step ``rows`` with ``actions`` (one per row): (observation, reward, terminated,
        truncated, terms) per row, as gymnasium's ``env.step`` gives them, ``terms`` holding
        the info's reward terms per row (``info`` makes one row's info of them).
        ``RowError`` names the first row MuJoCo failed in, its cause the ``SimulationError``;
        ``physics_seconds`` adds up the time spent in MuJoCo."""
        rows = np.asarray(rows)
        sel, ids = self._select(rows)
        task = self.task
        before = task.position(self._kinematics(sel))
        self.ctrl[sel] = actions
        start = time.perf_counter()
        try:
            self._physics(ids, rows)
        except SimulationError as error:
            raise RowError(int(error.ids[0]), error) from error
        self.physics_seconds += time.perf_counter() - start
        after = self._kinematics(sel)
        reward, terminated, terms = task.outcome(before, after, actions)
        self.elapsed[sel] += 1
        if self.max_episode_steps is None:
            truncated = np.zeros(len(rows), dtype=bool)
        else:
            truncated = self.elapsed[sel] >= self.max_episode_steps
        return task.observation(after), reward, terminated, truncated, terms

    def _physics(self, ids, rows) -> None:
        frame_skip = self.task.frame_skip
        if not self.task.reads_contact_forces:
            self.batch.step(ids, nstep=frame_skip)
            return
        if frame_skip > 1:
            self.batch.step(ids, nstep=frame_skip - 1)
        model, data, state = self.model, self._data, self.batch.state
        for k in rows:
            mujoco.mj_setState(model, data, state[k], STATE)
            try:
                mujoco.mj_step(model, data)
            except mujoco.FatalError as error:
                raise SimulationError(np.array([k]), str(error)) from error
            mujoco.mj_rnePostConstraint(model, data)
            mujoco.mj_getState(model, data, state[k], STATE)
            self.xpos[k] = data.xpos
            self.cfrc_ext[k] = data.cfrc_ext

    def info(self, k: int, terms: dict, j: int) -> dict:
        """Row k's ``info`` after the step whose ``terms`` hold it at position j."""
        return self.task.info(self.qpos[k].copy(), {name: value[j] for name, value in terms.items()})

    def view(self, k: int) -> SimulationView:
        """Row k as it is now, for ``Episode.env``."""
        return SimulationView(self.model, self.batch.state[k].copy())
