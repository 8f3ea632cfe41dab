"""The engine: how one block of episodes is stepped, whatever backend runs the block.

``Engine.run`` is the one loop every engine shares, over the block's batch of envs
(``evoes.engines.batch``); an engine only says which batch that is (``envs_for``).
"""

import time

import numpy as np

from evoes.rollouts import result_checks
from evoes.engines.batch import RowError
from evoes.rollouts.episode import Episode
from evoes.util.errors import EvaluationError
from evoes.rollouts.messages import Block, EvaluationResult, WorkerSpec
from evoes.policies.base import ActionError
from evoes.rollouts.trajectory import BadInfo, MissingInfo, Recorder, needs_of


class StateMoments:
    """Per-rollout sums of the states a recorded rollout visits, for the observation statistics."""

    def __init__(self, record: np.ndarray, obs_dim: int):
        self.record = np.asarray(record, dtype=bool).copy()
        self.sums = np.zeros((len(record), obs_dim))
        self.squares = np.zeros((len(record), obs_dim))
        self.counts = np.zeros(len(record), dtype=np.int64)
        self.any = bool(self.record.any())

    def add(self, obs: np.ndarray, live: np.ndarray) -> None:
        if self.any:
            rec = live[self.record[live]]
            self.sums[rec] += obs[rec]
            self.squares[rec] += np.square(obs[rec], dtype=np.float64)
            self.counts[rec] += 1

    def of(self, k: int):
        """Rollout k's (count, mean, var), or None if it recorded nothing."""
        if not self.counts[k]:
            return None
        mean = self.sums[k] / self.counts[k]
        return int(self.counts[k]), mean, np.maximum(self.squares[k] / self.counts[k] - mean**2, 0.0)


class Engine:
    """Steps one block of episodes in lockstep and returns the block's ``EvaluationResult``.

    An engine never knows which backend runs it: a block's result depends only on the block,
    so any backend at any worker count gives the same run. ``run`` steps the batch of envs that
    a subclass's ``envs_for`` gives: per step one forward of the block's policies
    (``Policy.actor``), then the live rows' step, until every episode ends or the horizon; the
    errors name the env, generation and sample.

    ``timings`` accumulates the seconds spent stepping the envs (``physics``), in the policy
    (input normalisation and forward) and in all of ``run`` (``total``), and the process's CPU
    seconds in ``run`` (``cpu``), for the throughput benchmark's split.
    """

    name = ""

    def __init__(self, spec: WorkerSpec):
        self.spec = spec
        self.timings = {"physics": 0.0, "policy": 0.0, "total": 0.0, "cpu": 0.0}
        self.needs = needs_of(spec.behavior, spec.fitness)

    def recorder(self, block: Block, obs: np.ndarray) -> Recorder:
        """The per-step recorder of a block whose reset observations are ``obs``."""
        recorder = Recorder(self.needs, len(block), obs.shape[1])
        recorder.start(obs)
        return recorder

    def record(self, recorder: Recorder, block: Block, rows, obs, reward, info_of) -> None:
        """``recorder.step``, its missing info keys failing as the env's, naming the sample."""
        if not recorder.needs:
            return
        try:
            recorder.step(rows, obs, reward, info_of)
        except MissingInfo as error:
            self.fail(str(error), block, int(block.index[error.row]))

    @staticmethod
    def _clocks() -> tuple[float, float]:
        return time.perf_counter(), time.process_time()

    def _time(self, physics: float, policy: float, start: tuple[float, float]) -> None:
        self.timings["physics"] += physics
        self.timings["policy"] += policy
        self.timings["total"] += time.perf_counter() - start[0]
        self.timings["cpu"] += time.process_time() - start[1]

    def envs_for(self, block: Block):
        """The batch of envs whose rows 0..len(block)-1 run the block's episodes."""
        raise NotImplementedError

    def close(self) -> None:
        pass

    def run(self, block: Block) -> EvaluationResult:
        start = self._clocks()
        policy, b = self.spec.policy, len(block)
        envs = self.envs_for(block)
        physics_before = envs.physics_seconds
        try:
            act = policy.actor(block.params, block.normalization)
        except Exception as error:
            self.policy_failed(error, block, None)
        everyone = np.arange(b)
        obs = np.zeros((b, policy.obs_dim), dtype=np.float32)
        try:
            obs[:] = envs.reset(everyone, block.env_seeds)
        except RowError as error:
            self.fail("raised in reset", block, int(block.index[error.row]), error.cause)

        recorder = self.recorder(block, obs)
        alive = np.ones(b, dtype=bool)
        moments = StateMoments(block.record, policy.obs_dim)
        returns = np.zeros(b)
        lengths = np.zeros(b, dtype=np.int64)
        terminated = np.zeros(b, dtype=bool)
        infos = [{} for _ in range(b)]
        horizon = self.spec.horizon
        forward = 0.0
        t = 0
        while alive.any() and (horizon is None or t < horizon):
            live = np.flatnonzero(alive)
            rows = slice(0, b) if len(live) == b else live
            self.check_finite(obs, live, block)
            moments.add(obs, live)
            tick = time.perf_counter()
            try:
                actions = act(obs)
            except Exception as error:
                self.policy_failed(error, block, t)
            forward += time.perf_counter() - tick
            try:
                observation, reward, term, trunc, terms = envs.step(actions[rows], live)
            except RowError as error:
                self.fail(f"raised in step {t}", block, int(block.index[error.row]), error.cause)
            obs[rows] = observation
            returns[rows] += reward
            lengths[rows] += 1
            self.record(recorder, block, live, obs, reward, lambda j: envs.info(live[j], terms, j))
            done = term | trunc
            if done.any():
                for j in np.flatnonzero(done):
                    infos[live[j]] = envs.info(live[j], terms, j)
                alive[live[done]] = False
                terminated[live[done]] = term[done]
            t += 1
        for j, k in enumerate(live if t else []):
            if alive[k]:
                infos[k] = envs.info(k, terms, j)
        self.check_finite(obs, everyone, block)

        try:
            trajectories = [recorder.trajectory(k) for k in range(b)]
        except BadInfo as error:
            self.fail(str(error), block, int(block.index[error.row]))
        episodes = self.episodes(
            obs, infos, returns, lengths, terminated, [envs.view(k) for k in range(b)], trajectories
        )
        result = self.finish(block, episodes, moments)
        self._time(envs.physics_seconds - physics_before, forward, start)
        return result

    def fail(self, what: str, block: Block, sample: int, error: Exception | None = None):
        message = f"env {self.spec.env_name}: {what} at generation {block.generation}, sample {sample}"
        if error is not None:
            message += f": {type(error).__name__}: {error}"
        raise EvaluationError(message, generation=block.generation, sample=sample) from error

    def policy_failed(self, error: Exception, block: Block, step: int | None):
        """Raise, naming the policy, the step and the block's samples (its forward acts on them all
        at once), what the policy's forward raised or returned wrongly."""
        if isinstance(error, EvaluationError):
            raise error
        what = str(error) if isinstance(error, ActionError) else f"raised {type(error).__name__}: {error}"
        during = "when bound to the block's parameters" if step is None else f"in step {step}"
        message = (
            f"env {self.spec.env_name}: policy {type(self.spec.policy).__name__} {what} ({during} at generation "
            f"{block.generation}, {result_checks.sample_names(block.index)})"
        )
        raise EvaluationError(message, generation=block.generation, sample=int(block.index[0])) from error

    def check_finite(self, obs: np.ndarray, rows: np.ndarray, block: Block) -> None:
        if not np.isfinite(obs[rows]).all():
            bad = rows[~np.isfinite(obs[rows]).all(axis=1)][0]
            self.fail("returned a non-finite observation", block, int(block.index[bad]))

    @staticmethod
    def episodes(obs, infos, returns, lengths, terminated, envs, trajectories: list) -> list[Episode]:
        """The block's finished episodes from its per-row arrays; ``envs[k]`` is what extractors read."""
        return [
            Episode(
                observation=obs[k].copy(),
                info=infos[k],
                total_return=float(returns[k]),
                length=int(lengths[k]),
                terminated=bool(terminated[k]),
                truncated=not terminated[k],
                env=envs[k],
                trajectory=trajectories[k],
            )
            for k in range(len(obs))
        ]

    def finish(self, block: Block, episodes: list[Episode], moments: StateMoments) -> EvaluationResult:
        """The block's behaviours, fitnesses, lengths and recorded state moments."""
        spec = self.spec
        bcs, fitness, lengths, result_moments = [], np.zeros(len(block)), np.zeros(len(block), dtype=np.int64), {}
        for k, episode in enumerate(episodes):
            sample = int(block.index[k])
            bcs.append(self._extract(spec.behavior, spec.behavior_name, episode, block.generation, sample))
            fitness[k] = self._extract(
                spec.fitness, spec.fitness_name, episode, block.generation, sample, result_checks.fitness
            )
            lengths[k] = episode.length
            recorded = moments.of(k)
            if recorded is not None:
                result_moments[sample] = recorded
        result_checks.same_length(
            [len(v) for v in bcs], block.index, spec.behavior_name, spec.env_name, block.generation
        )
        return EvaluationResult(np.stack(bcs), fitness, lengths, result_moments)

    def _extract(self, fn, name, episode, generation, sample, check=result_checks.behavior):
        kind = "fitness" if check is result_checks.fitness else "behaviour"
        where = f"env {self.spec.env_name}: {kind} {name!r} at generation {generation}, sample {sample}"
        try:
            value = fn(episode)
        except EvaluationError:
            raise
        except Exception as error:
            raise EvaluationError(
                f"{where} raised {type(error).__name__}: {error}", generation=generation, sample=sample
            ) from error
        return check(value, where, generation, sample)
