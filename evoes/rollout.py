"""Rolling out blocks of perturbed policies in lockstep: the inner loop of every backend."""

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from evoes.episode import Episode
from evoes.errors import EvaluationError
from evoes.noise_table import NoiseTable
from evoes.policies import Policy
from evoes.populations import Samples


@dataclass
class WorkerSpec:
    """Everything a worker needs once, at start: how to build envs, the policy, the extractors."""

    env_factory: Callable
    env_name: str
    policy: Policy
    behavior: Callable
    behavior_name: str
    fitness: Callable
    fitness_name: str
    noise_size: int
    noise_seed: int
    horizon: int | None = None
    block_size: int = 8


@dataclass
class EvaluationRequest:
    """One generation's work: the component means, σ, the sample descriptors, the fixed stats."""

    generation: int
    centers: np.ndarray
    sigma: float
    samples: Samples
    env_seeds: np.ndarray
    record: np.ndarray
    obs_mean: np.ndarray
    obs_std: np.ndarray
    obs_clip: float


@dataclass
class EvaluationResult:
    """Per-sample outcomes; ``moments`` maps a recorded sample to its (count, mean, var) of states."""

    bc: np.ndarray
    fitness: np.ndarray
    length: np.ndarray
    moments: dict = field(default_factory=dict)

    @staticmethod
    def concat(parts: list["EvaluationResult"]) -> "EvaluationResult":
        """Results of consecutive pieces of work, joined in order."""
        dims = {part.bc.shape[1] for part in parts}
        if len(dims) > 1:
            raise EvaluationError(f"the behaviour returned {sorted(dims)} values for different samples; it must be of fixed length")
        moments = {}
        for part in parts:
            moments.update(part.moments)
        return EvaluationResult(
            np.concatenate([p.bc for p in parts]),
            np.concatenate([p.fitness for p in parts]),
            np.concatenate([p.length for p in parts]),
            moments,
        )


def blocks(n: int, block_size: int) -> list[np.ndarray]:
    """The fixed partition of sample indices into blocks: the unit of work, whatever the workers."""
    return [np.arange(start, min(start + block_size, n)) for start in range(0, n, block_size)]


def _flat(observation) -> np.ndarray:
    return np.asarray(observation, dtype=np.float32).reshape(-1)


def _as_vector(value, where: str, generation: int, sample: int) -> np.ndarray:
    try:
        vector = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise EvaluationError(f"{where} returned {value!r}: not numeric", generation=generation, sample=sample) from error
    if vector.ndim > 1:
        raise EvaluationError(
            f"{where} must return a 1-D array, got shape {vector.shape}", generation=generation, sample=sample
        )
    return vector.reshape(-1)


class RolloutWorker:
    """Owns up to ``block_size`` envs and evaluates blocks of samples, stepping them in lockstep."""

    def __init__(self, spec: WorkerSpec, envs: list | None = None, noise: NoiseTable | None = None):
        self.spec = spec
        self.noise = noise if noise is not None else NoiseTable(spec.noise_size, spec.noise_seed)
        self.envs = list(envs or [])

    def _env(self, k: int):
        while len(self.envs) <= k:
            self.envs.append(self.spec.env_factory())
        return self.envs[k]

    def close(self) -> None:
        for env in self.envs:
            env.close()
        self.envs = []

    def evaluate(self, request: EvaluationRequest, rows: list[np.ndarray]) -> EvaluationResult:
        return EvaluationResult.concat([self._run_block(request, index) for index in rows])

    def _block_params(self, request: EvaluationRequest, index: np.ndarray) -> np.ndarray:
        samples = request.samples.subset(index)
        noise = self.noise.block(samples.noise_index, samples.sign, request.centers.shape[1])
        return request.centers[samples.component] + np.float32(request.sigma) * noise

    def _fail(self, what: str, request, sample: int, error: Exception | None = None):
        message = f"env {self.spec.env_name}: {what} at generation {request.generation}, sample {sample}"
        if error is not None:
            message += f": {type(error).__name__}: {error}"
        raise EvaluationError(message, generation=request.generation, sample=sample) from error

    def _check_finite(self, obs, rows, request, index) -> None:
        if not np.isfinite(obs[rows]).all():
            bad = rows[~np.isfinite(obs[rows]).all(axis=1)][0]
            self._fail("returned a non-finite observation", request, int(index[bad]))

    def _run_block(self, request: EvaluationRequest, index: np.ndarray) -> EvaluationResult:
        spec, policy = self.spec, self.spec.policy
        b = len(index)
        envs = [self._env(k) for k in range(b)]
        act = policy.bind(self._block_params(request, index))
        obs = np.zeros((b, policy.obs_dim), dtype=np.float32)
        for k in range(b):
            try:
                observation, _ = envs[k].reset(seed=int(request.env_seeds[index[k]]))
            except Exception as error:
                self._fail("raised in reset", request, int(index[k]), error)
            obs[k] = _flat(observation)

        alive = np.ones(b, dtype=bool)
        record = request.record[index].copy()
        sums = np.zeros((b, policy.obs_dim))
        squares = np.zeros((b, policy.obs_dim))
        counts = np.zeros(b, dtype=np.int64)
        returns = np.zeros(b)
        lengths = np.zeros(b, dtype=np.int64)
        terminated = np.zeros(b, dtype=bool)
        infos = [{} for _ in range(b)]
        horizon = spec.horizon
        t = 0
        while alive.any() and (horizon is None or t < horizon):
            live = np.flatnonzero(alive)
            self._check_finite(obs, live, request, index)
            if record.any():
                rec = live[record[live]]
                sums[rec] += obs[rec]
                squares[rec] += np.square(obs[rec], dtype=np.float64)
                counts[rec] += 1
            inputs = obs
            if policy.uses_observations:
                inputs = np.clip((obs - request.obs_mean) / request.obs_std, -request.obs_clip, request.obs_clip)
            actions = act(inputs)
            for k in live:
                try:
                    observation, reward, term, trunc, info = envs[k].step(actions[k])
                except Exception as error:
                    self._fail(f"raised in step {t}", request, int(index[k]), error)
                obs[k] = _flat(observation)
                returns[k] += float(reward)
                lengths[k] += 1
                infos[k] = info
                if term or trunc:
                    alive[k] = False
                    terminated[k] = bool(term)
            t += 1
        self._check_finite(obs, np.arange(b), request, index)

        bcs, fitness, moments = [], np.zeros(b), {}
        for k in range(b):
            sample = int(index[k])
            episode = Episode(
                observation=obs[k].copy(),
                info=infos[k],
                total_return=float(returns[k]),
                length=int(lengths[k]),
                terminated=bool(terminated[k]),
                truncated=not terminated[k],
                env=envs[k].unwrapped,
            )
            bcs.append(self._extract(spec.behavior, spec.behavior_name, episode, request.generation, sample))
            value = self._extract(spec.fitness, spec.fitness_name, episode, request.generation, sample)
            if value.shape != (1,):
                raise EvaluationError(
                    f"env {spec.env_name}: fitness {spec.fitness_name!r} must be a scalar, got shape {value.shape} "
                    f"at generation {request.generation}, sample {sample}",
                    generation=request.generation,
                    sample=sample,
                )
            fitness[k] = value[0]
            if counts[k]:
                mean = sums[k] / counts[k]
                moments[sample] = (int(counts[k]), mean, np.maximum(squares[k] / counts[k] - mean**2, 0.0))
        dims = {v.shape for v in bcs}
        if len(dims) > 1:
            first = next(k for k, v in enumerate(bcs) if v.shape != bcs[0].shape)
            raise EvaluationError(
                f"env {spec.env_name}: behaviour {spec.behavior_name!r} returned shape {bcs[first].shape} for sample "
                f"{int(index[first])} but {bcs[0].shape} for sample {int(index[0])} at generation {request.generation}; "
                f"a behaviour must have a fixed length",
                generation=request.generation,
                sample=int(index[first]),
            )
        return EvaluationResult(np.stack(bcs), fitness, lengths, moments)

    def _extract(self, fn, name, episode, generation, sample) -> np.ndarray:
        where = f"env {self.spec.env_name}: behaviour {name!r} at generation {generation}, sample {sample}"
        try:
            value = fn(episode)
        except EvaluationError:
            raise
        except Exception as error:
            raise EvaluationError(f"{where} raised {type(error).__name__}: {error}", generation=generation, sample=sample) from error
        return _as_vector(value, where, generation, sample)
