"""Any Gymnasium env, stepped through its own ``env.step``: one env per sample of a block."""

import time

import numpy as np

from evoes import checks
from evoes.engines.base import Engine, StateMoments
from evoes.evaluation import Block, EvaluationResult, WorkerSpec


class GymnasiumEngine(Engine):
    """Owns up to ``block_size`` envs (built on demand, or the instances given) and steps them
    in lockstep: one batched policy forward per step, then each live env's ``step`` in turn."""

    name = "gymnasium"

    def __init__(self, spec: WorkerSpec, envs: list | None = None):
        super().__init__(spec)
        self.envs = list(envs or [])

    def _env(self, k: int):
        while len(self.envs) <= k:
            self.envs.append(checks.env_from_factory(self.spec.env_factory))
        return self.envs[k]

    def close(self) -> None:
        for env in self.envs:
            env.close()
        self.envs = []

    def run(self, block: Block) -> EvaluationResult:
        start = self._clocks()
        spec, policy = self.spec, self.spec.policy
        b = len(block)
        envs = [self._env(k) for k in range(b)]
        act = policy.bind(block.params)
        shape = policy.observation_space.shape
        obs = np.zeros((b, policy.obs_dim), dtype=np.float32)
        for k in range(b):
            try:
                observation, _ = envs[k].reset(seed=int(block.env_seeds[k]))
            except Exception as error:
                self.fail("raised in reset", block, int(block.index[k]), error)
            obs[k] = checks.observation(observation, shape, spec.env_name, block.generation, int(block.index[k]), None)

        recorder = self.recorder(block, obs)
        alive = np.ones(b, dtype=bool)
        moments = StateMoments(block.record, policy.obs_dim)
        returns = np.zeros(b)
        lengths = np.zeros(b, dtype=np.int64)
        terminated = np.zeros(b, dtype=bool)
        infos = [{} for _ in range(b)]
        horizon = spec.horizon
        physics = forward = 0.0
        t = 0
        while alive.any() and (horizon is None or t < horizon):
            live = np.flatnonzero(alive)
            self.check_finite(obs, live, block)
            moments.add(obs, live)
            tick = time.perf_counter()
            actions = act(self.inputs(obs, block))
            tock = time.perf_counter()
            forward += tock - tick
            rewards = np.zeros(len(live))
            for j, k in enumerate(live):
                try:
                    observation, reward, term, trunc, info = envs[k].step(actions[k])
                except Exception as error:
                    self.fail(f"raised in step {t}", block, int(block.index[k]), error)
                obs[k] = checks.observation(observation, shape, spec.env_name, block.generation, int(block.index[k]), t)
                rewards[j] = checks.reward(reward, spec.env_name, block.generation, int(block.index[k]), t)
                returns[k] += rewards[j]
                lengths[k] += 1
                infos[k] = info
                if term or trunc:
                    alive[k] = False
                    terminated[k] = bool(term)
            physics += time.perf_counter() - tock
            self.record(recorder, block, live, obs, rewards, lambda j: infos[live[j]])
            t += 1
        self.check_finite(obs, np.arange(b), block)

        episodes = self.episodes(obs, infos, returns, lengths, terminated, [env.unwrapped for env in envs], recorder)
        result = self.finish(block, episodes, moments)
        self._time(physics, forward, start)
        return result
