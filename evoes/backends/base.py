"""The backend interface: the only part of evoes that knows about processes or clusters."""

from evoes.rollouts.messages import EvaluationRequest, EvaluationResult, WorkerSpec, blocks


class Backend:
    """Turns an ``EvaluationRequest`` into per-sample outcomes.

    Work is cut into the fixed blocks of ``evoes.rollouts.messages.blocks``, so a backend only chooses who
    runs which block: outcomes are the same whatever the backend and the number of workers. A
    backend is configured when made (``ProcessBackend(workers=4)``) and bound to a run's
    ``WorkerSpec`` by ``start``; ``close`` stops its workers, and ``start`` may be called again.
    ``workers_lost`` counts the workers lost (and replaced) during the last ``evaluate``, and for
    the first after ``start`` those lost while ``start`` waited for them.
    """

    name = "backend"

    def __init__(self):
        self.spec: WorkerSpec | None = None
        self.workers_lost = 0

    @property
    def workers(self) -> int:
        """How many worker processes or actors evaluate (0: the driver's own process)."""
        return 0

    def start(self, spec: WorkerSpec) -> None:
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
