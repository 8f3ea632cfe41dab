"""What crosses between the driver, the backends and the engines, and nothing that runs it.

The worker spec (sent once), a generation's request and its per-sample result, the observation
normalisation its policies see, the block an engine is given, the fixed cut of a generation into blocks, and an env's execution plan (engine,
block size, whether it runs in the driver's process). A leaf: it imports nothing of evoes but its
errors, so engines, backends and the trainer all build on it without a circle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np


if TYPE_CHECKING:
    from evoes.policies import Policy
    from evoes.populations import Samples


@dataclass(frozen=True, eq=False)
class ObservationNormalization:
    """What a policy's inputs are, fixed for a generation: ``clip((obs - mean) / std, ±clip)``.

    ``mean`` and ``std`` are float32 arrays of the observation's width (from
    ``ObservationStatistics.normalization``, or an exported policy's file); ``clip`` is the bound
    in standard deviations. Requests, blocks, ``Policy.actor`` and mean policies all carry this
    one value.
    """

    mean: np.ndarray
    std: np.ndarray
    clip: float

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` (N, obs_dim) as the policy sees it."""
        return np.clip((obs - self.mean) / self.std, -self.clip, self.clip)


@dataclass
class WorkerSpec:
    """Everything a worker needs once, at start: how to build envs, the policy, the extractors,
    and the engine that steps a block (``"gymnasium"`` or ``"mujoco"``, with ``engine_threads``
    threads of its MuJoCo batch)."""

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
    engine: str = "gymnasium"
    engine_threads: int = 1


@dataclass
class EvaluationRequest:
    """One generation's work: the component means, σ, the sample descriptors, the seeds, which
    rollouts to record, and the observation normalisation fixed for the generation."""

    generation: int
    centers: np.ndarray
    sigma: float
    samples: Samples
    env_seeds: np.ndarray
    record: np.ndarray
    normalization: ObservationNormalization


@dataclass
class EvaluationResult:
    """Per-sample outcomes; ``moments`` maps a recorded sample to its (count, mean, var) of states;
    ``timings`` the engine seconds spent on it (physics, policy, total; cpu: process CPU time),
    summed over workers."""

    bc: np.ndarray
    fitness: np.ndarray
    length: np.ndarray
    moments: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    @staticmethod
    def concat(parts: list[EvaluationResult]) -> EvaluationResult:
        """Results of consecutive pieces of work, joined in order (their behaviours' widths are
        checked equal by whoever joins them, ``result_checks.same_length``, naming samples and env)."""
        moments, timings = {}, {}
        for part in parts:
            moments.update(part.moments)
            for name, seconds in part.timings.items():
                timings[name] = timings.get(name, 0.0) + seconds
        return EvaluationResult(
            np.concatenate([p.bc for p in parts]),
            np.concatenate([p.fitness for p in parts]),
            np.concatenate([p.length for p in parts]),
            moments,
            timings,
        )


@dataclass
class Block:
    """One block of samples to roll out: all an engine is given besides the worker's spec.

    ``params`` holds the block's policy parameters, (B, num_params) float32; ``record`` marks the
    rollouts whose states feed the observation statistics; the policy sees its observations
    through ``normalization``.
    """

    generation: int
    index: np.ndarray
    params: np.ndarray
    env_seeds: np.ndarray
    record: np.ndarray
    normalization: ObservationNormalization

    def __len__(self) -> int:
        return len(self.index)


@dataclass(frozen=True)
class ExecutionPlan:
    """How a run's env is executed, decided once when the env is resolved
    (``evoes.engines.execution_plan``): the engine that steps its blocks and their size, and
    ``envs``, the env instances the run was given (None for an id or a factory). An instance is
    one object in the driver's process, so its episodes run there (the serial backend), one at
    a time (blocks of one), on the gymnasium engine."""

    engine: str
    block_size: int
    envs: list | None = None
    reason: str = ""
    #: Whether the env is a MuJoCo locomotion env that a different ``env`` would run on the mujoco engine.
    faster_elsewhere: bool = False


def default_block_size(population: int) -> int:
    """Samples per block when none is given: ``population // 16`` within [8, 32].

    Larger blocks spread an engine's per-step Python work over more rollouts; at least 16 blocks
    (once past 128 samples) keep every worker busy to the end of a generation. It depends on the
    population only, never on the workers; the built-in policies and engines give the same
    episodes whatever the block size.
    """
    return min(32, max(8, population // 16))


def blocks(n: int, block_size: int) -> list[np.ndarray]:
    """The fixed partition of sample indices into blocks: the unit of work, whatever the workers."""
    return [np.arange(start, min(start + block_size, n)) for start in range(0, n, block_size)]
