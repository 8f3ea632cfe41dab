"""Evaluation on the cores of one machine: worker processes, each with its own envs, that may die.

Workers are fresh interpreters (``evoes.backends.worker_process``), so they never import the user's
``__main__``. Blocks are dealt out as workers become free and joined in block order; a worker that
dies (killed, crashed, or silent for ``worker_timeout`` seconds), while it starts too, is replaced
and its unfinished blocks are run again, so a lost worker costs time, not results: the scheduling
is ``evoes.backends.pool``'s, this module only starts, messages and kills the processes.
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

from evoes.run import resources
from evoes.util import validation
from evoes.backends.exits import describe_exit
from evoes.backends.ledger import logger
from evoes.backends.pool import DEFAULT_WORKER_TIMEOUT, PoolBackend
from evoes.backends.worker_process import BOOT, BOOTSTRAP_VARIABLE
from evoes.util.errors import EvaluationError

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
CLOSE_GRACE_SECONDS = 2.0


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

    @property
    def started(self) -> bool:
        return self.state == "ready"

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


class ProcessBackend(PoolBackend):
    """``workers`` worker processes (default: one per core) on this machine.

    The spec (env factory, policy, extractors) is sent once to each worker; per generation only
    the request (component means, σ, sample descriptors, observation statistics) and the positions
    of each worker's blocks travel. A worker silent for ``worker_timeout`` seconds while it holds
    work is treated as lost. Workers exit when closed, and on their own within a second of the
    driver's death.
    """

    name = title = "process"

    def __init__(self, workers: int | None = None, *, worker_timeout: float = DEFAULT_WORKER_TIMEOUT):
        super().__init__()
        workers = resources.available_cpus() if workers is None else validation.integer("workers", workers)
        if workers < 1:
            raise ValueError(f"the process backend needs workers >= 1, got {workers!r}")
        self._workers = workers
        self.worker_timeout = validation.finite_positive("worker_timeout", worker_timeout)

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
        try:
            self._start_pool(self._workers)
        except BaseException:
            self.close()
            raise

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

    # -- what the scheduler asks of the workers ------------------------------------------------
    def _start_worker(self, number: int) -> WorkerProcess:
        return WorkerProcess(number, self._spec_bytes)

    def _open_generation(self, ledger) -> None:
        for worker in list(self.pool):
            if worker.process.poll() is not None:
                self._replace(worker, ledger, f"{worker.cause()} between generations")

    def _send(self, worker, request, chunk) -> None:
        """The request travels once a generation to each worker, with its first chunk."""
        fresh = worker.generation is not request
        if worker.send(("evaluate", (request if fresh else None, chunk))):
            worker.generation = request

    def _wait(self, timeout):
        ready = wait([worker.connection for worker in self.pool], timeout=timeout)
        return [worker for worker in self.pool if worker.connection in ready]

    def _receive(self, worker):
        message = worker.receive()
        if message is None:
            return "lost", worker.cause()
        if message[0] == "block":
            return "results", [message[1]]
        if message[0] == "error":
            worker.kill()
            return "error", message[1]
        return None

    def _kill(self, worker, hung: bool) -> None:
        worker.kill()

    def peak_rss(self) -> list[int]:
        """Each worker's peak resident memory, in bytes."""
        for worker in self.pool:
            worker.send(("peak_rss", None))
        sizes = []
        for worker in self.pool:
            message = worker.receive()
            if message is None or message[0] != "peak_rss":
                raise EvaluationError(
                    f"{worker.name} did not report its memory ({describe_exit(worker.process.poll())})"
                )
            sizes.append(message[1])
        return sizes


__all__ = ["ProcessBackend", "DEFAULT_WORKER_TIMEOUT", "logger"]
