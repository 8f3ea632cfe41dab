"""Evaluation in the driver's own process: for cheap envs, debugging, and env instances."""

from evoes.backends.base import Backend
from evoes.backends.rollout_worker import RolloutWorker
from evoes.util.threads import on_driver_threads


class SerialBackend(Backend):
    """Runs every block in this process, with the given env instances or ones built on demand."""

    name = "serial"

    def __init__(self, envs=None):
        super().__init__()
        self.envs = envs
        self.worker = None

    def start(self, spec):
        super().start(spec)
        self.worker = RolloutWorker(spec, self.envs)

    @on_driver_threads
    def evaluate(self, request):
        self.workers_lost = 0
        return self.worker.evaluate(request, self.blocks(request))

    def close(self):
        if self.worker is not None:
            self.worker.close()
            self.worker = None
