"""Evaluation on the cores of one machine: worker processes, each with its own envs, that may die.

Workers are fresh interpreters (``evoes.backends.worker``), so they never import the user's
``__main__``. Blocks are dealt out as workers become free and joined in block order; a worker that
dies (killed, crashed, or silent for ``worker_timeout`` seconds), while it starts too, is replaced
and its unfinished blocks are run again, so a lost worker costs time, not results.
"""

import json
import os
import socket
import subprocess
import sys
import threading
import time
from multiprocessing.connection import Connection, wait

import cloudpickle

from evoes import resources, validation
from evoes.backends.base import Backend
from evoes.backends.exits import describe_exit
from evoes.backends.ledger import BlockLedger, StartLosses, logger
from evoes.backends.worker import BOOT, BOOTSTRAP_VARIABLE
from evoes.errors import EvaluationError

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
DEFAULT_WORKER_TIMEOUT = 600.0
START_TIMEOUT = 120.0  # a worker's start (imports, envs) may take longer than worker_timeout's blocks
CLOSE_GRACE_SECONDS = 2.0


def raise_report(report: dict, where: str):
    """Raise on the driver an error a worker sent as ``describe(error)``, with its traceback."""
    message = report["message"] if report["type"] == "EvaluationError" else f"{report['type']}: {report['message']}"
    raise EvaluationError(
        f"{message}\n(in {where}; its traceback follows)\n{report['traceback']}",
        generation=report["generation"],
        sample=report["sample"],
    )


class WorkerProcess:
    """One worker: its process, the driver's end of their socket pair, and what it holds."""

    def __init__(self, number: int, spec_bytes: bytes):
        self.number, self.spec_bytes = number, spec_bytes
        ours, theirs = socket.socketpair()
        boot = {
            "fd": theirs.fileno(),
            "parent": os.getpid(),
            "pdeathsig": threading.current_thread() is threading.main_thread(),
            "sys_path": sys.path,
        }
        env = dict(os.environ, **{key: "1" for key in THREAD_VARIABLES}, **{BOOTSTRAP_VARIABLE: json.dumps(boot)})
        try:
            self.process = subprocess.Popen(
                [sys.executable, "-c", BOOT], env=env, pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL
            )
        finally:
            theirs.close()
        self.connection = Connection(ours.detach())
        self.state = "starting"  # → loading (spec sent) → ready
        self.positions: list[int] = []
        self.generation = None
        self.heard = time.monotonic()

    @property
    def name(self) -> str:
        return f"worker process {self.number} (pid {self.process.pid})"

    def send(self, message) -> bool:
        try:
            self.connection.send(message)
            return True
        except OSError:
            return False

    def receive(self):
        """The next message, or None if the worker is gone. Advances the start-up handshake."""
        try:
            message = self.connection.recv()
        except (EOFError, OSError):
            return None
        self.heard = time.monotonic()
        if message[0] == "hello":
            self.state = "loading"
            try:
                self.connection.send_bytes(self.spec_bytes)
            except OSError:
                return None
        elif message[0] == "ready":
            self.state = "ready"
        return message

    def kill(self) -> int:
        """SIGKILL (a stopped process dies too), reap, and return the exit status."""
        if self.process.poll() is None:
            try:
                self.process.kill()
            except ProcessLookupError:
                pass
        self.process.wait()
        self.connection.close()
        return self.process.returncode

    def cause(self) -> str:
        """Why this worker is gone, once it is: its real exit code or signal."""
        self.kill()
        return describe_exit(self.process.returncode)


class ProcessBackend(Backend):
    """``workers`` worker processes (default: one per core) on this machine.

    The spec (env factory, policy, extractors) is sent once to each worker; per generation only
    the request (component means, σ, sample descriptors, observation statistics) and the positions
    of each worker's blocks travel. A worker silent for ``worker_timeout`` seconds while it holds
    work is treated as lost. Workers exit when closed, and on their own within a second of the
    driver's death.
    """

    name = "process"

    def __init__(self, workers: int | None = None, *, worker_timeout: float = DEFAULT_WORKER_TIMEOUT):
        super().__init__()
        workers = resources.available_cpus() if workers is None else validation.integer("workers", workers)
        if workers < 1:
            raise ValueError(f"the process backend needs workers >= 1, got {workers!r}")
        self._workers = workers
        self.worker_timeout = validation.finite_positive("worker_timeout", worker_timeout)
        self.pool: list[WorkerProcess] = []
        self._started = 0
        self._lost_at_start = 0

    @property
    def workers(self) -> int:
        return self._workers

    @property
    def processes(self) -> list[subprocess.Popen]:
        """The current workers' processes."""
        return [worker.process for worker in self.pool]

    def pids(self) -> list[int]:
        """The process ids of the current workers."""
        return [worker.process.pid for worker in self.pool]

    # -- lifecycle -----------------------------------------------------------------------------
    def start(self, spec):
        super().start(spec)
        self._spec_bytes = cloudpickle.dumps(spec)
        self._failed_starts = StartLosses()
        try:
            self.pool = [self._spawn() for _ in range(self._workers)]
            while any(w.state != "ready" for w in self.pool):
                self._collect(None)
            self._lost_at_start = len(self._failed_starts.failed)  # counted in the next generation's workers_lost
        except BaseException:
            self.close()
            raise

    def _spawn(self) -> WorkerProcess:
        self._started += 1
        return WorkerProcess(self._started - 1, self._spec_bytes)

    def close(self):
        for worker in self.pool:
            worker.send(None)
        deadline = time.monotonic() + CLOSE_GRACE_SECONDS
        for worker in self.pool:
            try:
                worker.process.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
            worker.kill()
        self.pool = []

    # -- evaluation ----------------------------------------------------------------------------
    def evaluate(self, request):
        """Deal the blocks out, replace lost workers, join the results in block order. On an
        error the workers are stopped (``start`` brings fresh ones)."""
        if not self.pool:
            raise RuntimeError("the process backend is not started: call start(spec) first")
        ledger = BlockLedger(request, self.blocks(request), self.spec.env_name, self.spec.behavior_name)
        lost_at_start, self._lost_at_start, self._failed_starts = self._lost_at_start, 0, StartLosses()
        self.workers_lost = 0
        try:
            for worker in list(self.pool):
                if worker.process.poll() is not None:
                    self._replace(worker, ledger, f"{worker.cause()} between generations")
            while not ledger.finished:
                self._deal(ledger, request)
                self._collect(ledger)
        except BaseException:
            self.close()
            raise
        finally:
            self.workers_lost = lost_at_start + ledger.workers_lost
        return ledger.result()

    def _deal(self, ledger, request) -> None:
        for worker in self.pool:
            if worker.state == "ready" and not worker.positions:
                chunk = ledger.deal(len(self.pool))
                if not chunk:
                    return
                fresh = worker.generation is not request
                if worker.send(("evaluate", (request if fresh else None, chunk))):
                    worker.generation = request
                worker.positions = [position for position, _ in chunk]
                worker.heard = time.monotonic()

    def _collect(self, ledger: BlockLedger | None) -> None:
        """Wait for the next messages, or for a worker holding work (or starting) to fall silent
        for too long. Without a ledger, the backend is starting its workers."""
        holding = [w for w in self.pool if w.positions or w.state != "ready"]
        ready = wait([w.connection for w in self.pool], timeout=self._wait_time(holding))
        for worker in list(self.pool):
            if worker.connection in ready:
                self._handle(worker, worker.receive(), ledger)
            elif (worker.positions or worker.state != "ready") and self._overdue(worker):
                limit = "worker_timeout" if worker.state == "ready" else "start timeout"
                worker.kill()
                self._replace(worker, ledger, f"silent for {self._limit(worker):g} s ({limit}), killed")

    def _limit(self, worker) -> float:
        """How long ``worker`` may stay silent: ``worker_timeout``, or longer while it starts."""
        return self.worker_timeout if worker.state == "ready" else max(self.worker_timeout, START_TIMEOUT)

    def _overdue(self, worker) -> bool:
        return time.monotonic() - worker.heard >= self._limit(worker)

    def _wait_time(self, workers) -> float | None:
        if not workers:
            return None
        return max(0.0, min(w.heard + self._limit(w) for w in workers) - time.monotonic())

    def _handle(self, worker, message, ledger) -> None:
        if message is None:
            self._replace(worker, ledger, worker.cause())
        elif message[0] == "block":
            position, result = message[1]
            ledger.done(position, result)
            worker.positions.remove(position)
        elif message[0] == "error":
            worker.kill()
            raise_report(message[1], worker.name if worker.state == "ready" else f"{worker.name}, while starting")

    def _replace(self, worker, ledger, cause: str) -> None:
        """Start a worker in the place of ``worker``, lost (``cause``) with its unfinished blocks;
        one lost while starting counts against ``MAX_FAILED_STARTS``."""
        if worker.state != "ready":
            cause = f"{cause} while starting"
            self._failed_starts.add(worker.name, cause, None if ledger is None else ledger.request.generation)
        if ledger is not None:
            ledger.lost(worker.positions, worker.name, cause)
        self.pool[self.pool.index(worker)] = self._spawn()

    def peak_rss(self) -> list[int]:
        """Each worker's peak resident memory, in bytes."""
        for worker in self.pool:
            worker.send(("peak_rss", None))
        sizes = []
        for worker in self.pool:
            message = worker.receive()
            if message is None or message[0] != "peak_rss":
                raise EvaluationError(f"{worker.name} did not report its memory ({describe_exit(worker.process.poll())})")
            sizes.append(message[1])
        return sizes


__all__ = ["ProcessBackend", "logger"]
