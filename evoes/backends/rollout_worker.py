"""The worker every backend runs its blocks on, in the driver's process, a worker process or a
Ray actor: it rebuilds a block's parameters from the noise table and hands the block to its engine."""

import numpy as np

from evoes.rollouts import result_checks
from evoes.engines import make_engine
from evoes.rollouts.messages import Block, EvaluationRequest, EvaluationResult, WorkerSpec
from evoes.search.noise_table import NoiseTable


class RolloutWorker:
    """Evaluates blocks of samples with the engine ``spec.engine`` names; ``envs`` (env instances,
    for the gymnasium engine) and ``noise`` (a table already built) are optional."""

    def __init__(self, spec: WorkerSpec, envs: list | None = None, noise: NoiseTable | None = None):
        self.spec = spec
        self.noise = noise if noise is not None else NoiseTable(spec.noise_size, spec.noise_seed)
        self.engine = make_engine(spec, envs)

    def close(self) -> None:
        self.engine.close()

    def evaluate(self, request: EvaluationRequest, rows: list[np.ndarray]) -> EvaluationResult:
        before = dict(self.engine.timings)
        parts = [self.engine.run(self.block(request, index)) for index in rows]
        result_checks.same_length(
            [p.bc.shape[1] for p in parts], rows, self.spec.behavior_name, self.spec.env_name, request.generation
        )
        result = EvaluationResult.concat(parts)
        result.timings = {name: self.engine.timings[name] - before[name] for name in before}
        return result

    def block(self, request: EvaluationRequest, index: np.ndarray) -> Block:
        """The engine's view of samples ``index`` of ``request``: their parameters, seeds and flags."""
        samples = request.samples.subset(index)
        noise = self.noise.block(samples.noise_index, samples.sign, request.centers.shape[1])
        return Block(
            generation=request.generation,
            index=index,
            params=request.centers[samples.component] + np.float32(request.sigma) * noise,
            env_seeds=request.env_seeds[index],
            record=request.record[index],
            normalization=request.normalization,
        )
