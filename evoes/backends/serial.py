"""Evaluation in the driver's own process: for cheap envs, debugging, and env instances."""

from evoes.backends.base import Backend
from evoes.rollout import RolloutWorker


class SerialBackend(Backend):
    """Runs every block in this process, with the given env instances or ones built on demand."""

    def __init__(self, spec, envs=None):
        super().__init__(spec)
        self.worker = RolloutWorker(spec, envs)

    def evaluate(self, request):
        return self.worker.evaluate(request, self.blocks(request))

    def close(self):
        self.worker.close()
