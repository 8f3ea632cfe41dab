"""The backend interface: the only part of evoes that knows about processes or clusters."""

from evoes.rollout import EvaluationRequest, EvaluationResult, WorkerSpec, blocks


class Backend:
    """Turns an ``EvaluationRequest`` into per-sample outcomes.

    Work is cut into the fixed blocks of ``evoes.rollout.blocks``, so a backend only chooses who
    runs which block: outcomes are the same whatever the backend and the number of workers.
    """

    def __init__(self, spec: WorkerSpec):
        self.spec = spec

    def blocks(self, request: EvaluationRequest):
        return blocks(len(request.samples), self.spec.block_size)

    def evaluate(self, request: EvaluationRequest) -> EvaluationResult:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
