"""The batch of envs an engine steps: the rows of one block, reset and stepped by row number.

``MujocoBatchEnv`` is one; ``GymnasiumBatchEnv`` puts a list of Gymnasium envs behind the same
interface, so that one loop (``Engine.run``) steps either. Unlike a Gymnasium ``VectorEnv`` there
is no autoreset: ``reset`` and ``step`` take the rows to act on, and a finished row waits.

A batch of envs has:
- ``reset(rows, seeds)``: the rows' observations, one per row, as ``env.reset(seed=...)`` gives;
- ``step(actions, rows)``: (observation, reward, terminated, truncated, terms), one per row, as
  ``env.step`` gives them; ``terms`` is what ``info`` reads a row's info from;
- ``info(k, terms, j)``: row k's info after the step whose ``terms`` hold it at position j;
- ``view(k)``: row k as ``Episode.env`` shows it; ``physics_seconds``: time spent stepping.
A row whose env fails raises ``RowError`` naming it.
"""

import time

import numpy as np

from evoes.rollouts import result_checks


class RowError(Exception):
    """Row ``row``'s env raised ``cause`` in ``reset`` or ``step``."""

    def __init__(self, row: int, cause: Exception):
        super().__init__(f"row {row}: {type(cause).__name__}: {cause}")
        self.row, self.cause = row, cause


class GymnasiumBatchEnv:
    """Row k is ``envs[k]``, reset and stepped in turn through its own ``reset`` and ``step``.

    Every observation and reward is checked as it comes, naming the env ``env_name`` and row
    k's sample ``index[k]`` of ``generation`` (see ``evoes.rollouts.result_checks``). What ``reset`` and ``step``
    return lives in buffers of the batch, valid until its next call.
    """

    def __init__(self, envs: list, observation_shape: tuple, env_name: str, generation: int, index: np.ndarray):
        self.envs = envs
        self.shape, self.env_name, self.generation, self.index = observation_shape, env_name, generation, index
        n = len(envs)
        self.obs = np.zeros((n, int(np.prod(observation_shape))), dtype=np.float32)
        self.reward = np.zeros(n)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        self.infos = [{} for _ in range(n)]
        self.elapsed = np.zeros(n, dtype=np.int64)
        self.physics_seconds = 0.0

    def _observation(self, value, k: int, step: int | None) -> np.ndarray:
        return result_checks.observation(value, self.shape, self.env_name, self.generation, int(self.index[k]), step)

    def reset(self, rows: np.ndarray, seeds) -> np.ndarray:
        for j, (k, seed) in enumerate(zip(rows, seeds)):
            try:
                returned = self.envs[k].reset(seed=int(seed))
            except Exception as error:
                raise RowError(int(k), error) from error
            observation, _ = result_checks.reset_result(returned, self.env_name, self.generation, int(self.index[k]))
            self.obs[j] = self._observation(observation, k, None)
            self.elapsed[k] = 0
        return self.obs[: len(rows)]

    def step(self, actions: np.ndarray, rows: np.ndarray):
        start = time.perf_counter()
        for j, k in enumerate(rows):
            t = int(self.elapsed[k])
            try:
                returned = self.envs[k].step(actions[j])
            except Exception as error:
                raise RowError(int(k), error) from error
            sample = int(self.index[k])
            observation, reward, term, trunc, info = result_checks.step_result(
                returned, self.env_name, self.generation, sample, t
            )
            self.obs[j] = self._observation(observation, k, t)
            self.reward[j] = result_checks.reward(reward, self.env_name, self.generation, sample, t)
            self.terminated[j] = result_checks.flag(term, "terminated", self.env_name, self.generation, sample, t)
            self.truncated[j] = result_checks.flag(trunc, "truncated", self.env_name, self.generation, sample, t)
            self.infos[j] = info
            self.elapsed[k] = t + 1
        self.physics_seconds += time.perf_counter() - start
        n = len(rows)
        return self.obs[:n], self.reward[:n], self.terminated[:n], self.truncated[:n], self.infos

    def info(self, k: int, terms: list, j: int) -> dict:
        return terms[j]

    def view(self, k: int):
        return self.envs[k].unwrapped
