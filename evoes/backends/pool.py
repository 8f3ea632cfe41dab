"""The scheduler that the process and Ray backends share: a generation's blocks dealt out to a pool
of workers over the ledger, workers timed while they hold blocks or start, lost ones replaced.

A ``PoolBackend`` keeps ``pool``, one handle a worker, each with its ``name``, the ``positions``
of the blocks it holds, when it was last ``heard`` and whether it has ``started``. A subclass only
starts a worker (``_start_worker``), gives it blocks (``_send``), waits for and reads what workers
say (``_wait``, ``_receive``) and kills one (``_kill``). Each block's result depends only on the
request, so a block lost with its worker is run again by another with the same result.
"""

import time

from evoes.backends.base import Backend
from evoes.backends.ledger import BlockLedger, StartLosses
from evoes.util.errors import EvaluationError

DEFAULT_WORKER_TIMEOUT = 600.0
START_TIMEOUT = 120.0  # a worker's start (imports, envs) may take longer than worker_timeout's blocks


def raise_report(report: dict, where: str):
    """Raise on the driver an error a worker sent as ``describe(error)``, with its traceback."""
    message = report["message"] if report["type"] == "EvaluationError" else f"{report['type']}: {report['message']}"
    raise EvaluationError(
        f"{message}\n(in {where}; its traceback follows)\n{report['traceback']}",
        generation=report["generation"],
        sample=report["sample"],
    )


class PoolBackend(Backend):
    """Workers that the backend starts, messages and kills, and that may die or fall silent.

    What a worker says reaches the scheduler as an event from ``_receive``: None (a step of its
    start), ``("results", [(position, result), ...])``, ``("error", report)`` (raised on the
    driver) or ``("lost", cause)`` (it is gone; another takes its place and its blocks). A worker
    that holds blocks may stay silent ``worker_timeout`` seconds, one that starts longer
    (``START_TIMEOUT``); past that it is killed and replaced as lost.
    """

    #: How ``evaluate`` names the backend when it is not started.
    title = "pool"
    #: Whether a worker is given blocks before it has started (a Ray actor queues its calls):
    #: such a worker is timed by its blocks, one that is not by its start.
    queues_before_start = False

    def __init__(self):
        super().__init__()
        self.pool: list = []
        self._spawned = 0
        self._lost_at_start = 0
        self._failed_starts = StartLosses()

    # -- what a subclass does to its workers ---------------------------------------------------
    def _start_worker(self, number: int):
        """Start worker ``number``; its handle."""
        raise NotImplementedError

    def _send(self, worker, request, chunk: list) -> None:
        """Give ``worker`` the (position, block) pairs of ``chunk`` of ``request``."""
        raise NotImplementedError

    def _wait(self, timeout: float | None) -> list:
        """Wait up to ``timeout`` seconds (None: until one does) for workers that have something to say."""
        raise NotImplementedError

    def _receive(self, worker):
        """What ``worker`` said, as an event (see the class)."""
        raise NotImplementedError

    def _kill(self, worker, hung: bool) -> None:
        """Make sure ``worker`` is gone; ``hung``: it is alive but silent."""
        raise NotImplementedError

    def _open_generation(self, ledger: BlockLedger) -> None:
        """Before a generation's blocks are dealt out."""

    def _close_generation(self) -> None:
        """After a generation, finished or failed."""

    # -- scheduling ----------------------------------------------------------------------------
    def _spawn(self):
        self._spawned += 1
        return self._start_worker(self._spawned - 1)

    def _start_pool(self, count: int) -> None:
        """Start ``count`` workers and wait until each has started: one lost on the way is
        replaced (``StartLosses``) and counted in the next generation's ``workers_lost``."""
        self._failed_starts = StartLosses()
        self.pool = [self._spawn() for _ in range(count)]
        while not all(worker.started for worker in self.pool):
            self._collect(None)
        self._lost_at_start = len(self._failed_starts.failed)

    def evaluate(self, request):
        """Deal the blocks out, replace lost workers, join the results in block order. On an error
        the workers are stopped (``start`` brings fresh ones)."""
        if not self.pool:
            raise RuntimeError(f"the {self.title} backend is not started: call start(spec) first")
        ledger = BlockLedger(request, self.blocks(request), self.spec.env_name, self.spec.behavior_name)
        lost_at_start, self._lost_at_start, self._failed_starts = self._lost_at_start, 0, StartLosses()
        self.workers_lost = 0
        try:
            self._open_generation(ledger)
            while not ledger.finished:
                self._deal(ledger)
                self._collect(ledger)
        except BaseException:
            self.close()
            raise
        finally:
            self._close_generation()
            self.workers_lost = lost_at_start + ledger.workers_lost
        return ledger.result()

    def _deal(self, ledger: BlockLedger) -> None:
        for worker in self.pool:
            if not worker.positions and (worker.started or self.queues_before_start):
                chunk = ledger.deal(len(self.pool))
                if not chunk:
                    return
                self._send(worker, ledger.request, chunk)
                worker.positions, worker.heard = [position for position, _ in chunk], time.monotonic()

    def _collect(self, ledger: BlockLedger | None) -> None:
        """Wait for the next messages, or for a timed worker to fall silent for too long. Without
        a ledger, the backend is starting its workers."""
        timed = [worker for worker in self.pool if self._timed(worker, ledger)]
        deadline = min((worker.heard + self._limit(worker) for worker in timed), default=None)
        answered = self._wait(None if deadline is None else max(0.0, deadline - time.monotonic()))
        for worker in list(self.pool):
            if worker in answered:
                self._handle(worker, self._receive(worker), ledger)
            elif self._timed(worker, ledger) and time.monotonic() - worker.heard >= self._limit(worker):
                self._silent(worker, ledger)

    def _timed(self, worker, ledger: BlockLedger | None) -> bool:
        """Whether ``worker`` owes an answer: its blocks' results, or that it has started."""
        return bool(worker.positions) or (not worker.started and (ledger is None or not self.queues_before_start))

    def _limit(self, worker) -> float:
        """How long ``worker`` may stay silent: ``worker_timeout``, or longer while it starts."""
        return self.worker_timeout if worker.started else max(self.worker_timeout, START_TIMEOUT)

    def _handle(self, worker, event, ledger: BlockLedger | None) -> None:
        if event is None:
            return
        kind, payload = event
        if kind == "results":
            for position, result in payload:
                ledger.done(position, result)
                worker.positions.remove(position)
        elif kind == "error":
            raise_report(payload, worker.name if worker.started else f"{worker.name}, while starting")
        elif kind == "lost":
            self._replace(worker, ledger, payload)

    def _silent(self, worker, ledger: BlockLedger | None) -> None:
        """``worker`` has been silent past its limit: kill it and start another."""
        limit = "worker_timeout" if worker.started else "start timeout"
        self._replace(worker, ledger, f"silent for {self._limit(worker):g} s ({limit}), killed", hung=True)

    def _replace(self, worker, ledger: BlockLedger | None, cause: str, hung: bool = False) -> None:
        """Start a worker in the place of ``worker``, lost (``cause``) with its unfinished blocks;
        one lost while starting counts against ``MAX_FAILED_STARTS``."""
        self._kill(worker, hung)
        if not worker.started:
            cause = f"{cause} while starting"
            self._failed_starts.add(worker.name, cause, None if ledger is None else ledger.request.generation)
        if ledger is not None:
            ledger.lost(worker.positions, worker.name, cause)
        self.pool[self.pool.index(worker)] = self._spawn()
