"""MuJoCo locomotion envs stepped below gymnasium's Python layer, a block at a time."""

import time

import numpy as np
from mujoco.batch import SimulationError

from evoes.engines.base import Engine, StateMoments
from evoes.engines.mujoco_batch_env import MujocoBatchEnv, ResetError
from evoes.evaluation import Block, EvaluationResult, WorkerSpec


class MujocoEngine(Engine):
    """Runs a block as the rows of one ``MujocoBatchEnv``: per step one batched policy forward,
    one C call that steps every live simulation ``frame_skip`` substeps, and numpy for the
    block's observations, rewards and terminations, each equal to what the block's gymnasium
    envs would give. ``Episode.env`` is a ``SimulationView`` of the episode's simulation.
    """

    name = "mujoco"

    def __init__(self, spec: WorkerSpec, nthread: int = 1):
        super().__init__(spec)
        self.nthread = nthread
        env = spec.env_factory()
        try:
            self.simulations = MujocoBatchEnv(env, spec.block_size, nthread)
        finally:
            env.close()
        if self.simulations.task.obs_dim != spec.policy.obs_dim:
            raise ValueError(
                f"the policy takes {spec.policy.obs_dim} inputs but {spec.env_name} observes {self.simulations.task.obs_dim}"
            )
        self._env_factory = spec.env_factory

    def _simulations_for(self, n: int) -> MujocoBatchEnv:
        if self.simulations.nsim < n:
            env = self._env_factory()
            try:
                self.simulations = MujocoBatchEnv(env, n, self.nthread)
            finally:
                env.close()
        return self.simulations

    def run(self, block: Block) -> EvaluationResult:
        start = self._clocks()
        spec, policy = self.spec, self.spec.policy
        b = len(block)
        sims = self._simulations_for(b)
        physics_before = sims.physics_seconds
        act = policy.bind(block.params)
        everyone = np.arange(b)
        obs = np.zeros((b, policy.obs_dim), dtype=np.float32)
        try:
            obs[:] = sims.reset(everyone, block.env_seeds)
        except ResetError as error:
            self.fail("raised in reset", block, int(block.index[error.row]), error.cause)

        recorder = self.recorder(block, obs)
        alive = np.ones(b, dtype=bool)
        moments = StateMoments(block.record, policy.obs_dim)
        returns = np.zeros(b)
        lengths = np.zeros(b, dtype=np.int64)
        terminated = np.zeros(b, dtype=bool)
        infos = [{} for _ in range(b)]
        horizon = spec.horizon
        forward = 0.0
        t = 0
        while alive.any() and (horizon is None or t < horizon):
            live = np.flatnonzero(alive)
            rows = slice(0, b) if len(live) == b else live
            self.check_finite(obs, live, block)
            moments.add(obs, live)
            tick = time.perf_counter()
            actions = act(self.inputs(obs, block))
            forward += time.perf_counter() - tick
            try:
                observation, reward, term, trunc, terms = sims.step(actions[rows], live)
            except SimulationError as error:
                self.fail(f"raised in step {t}", block, int(block.index[error.ids[0]]), error)
            obs[rows] = observation
            returns[rows] += reward
            lengths[rows] += 1
            self.record(recorder, block, live, obs, reward, lambda j: sims.info(live[j], terms, j))
            done = term | trunc
            if done.any():
                for j in np.flatnonzero(done):
                    infos[live[j]] = sims.info(live[j], terms, j)
                alive[live[done]] = False
                terminated[live[done]] = term[done]
            t += 1
        for j, k in enumerate(live if t else []):
            if alive[k]:
                infos[k] = sims.info(k, terms, j)
        self.check_finite(obs, everyone, block)

        episodes = self.episodes(obs, infos, returns, lengths, terminated, [sims.view(k) for k in range(b)], recorder)
        result = self.finish(block, episodes, moments)
        self._time(sims.physics_seconds - physics_before, forward, start)
        return result
