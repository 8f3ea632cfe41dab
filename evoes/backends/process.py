"""Evaluation on all cores of one machine: one worker process per core, each with its own envs."""

import contextlib
import multiprocessing as mp
import os
import traceback

import cloudpickle
import numpy as np

from evoes import checks
from evoes.backends.base import Backend
from evoes.errors import EvaluationError
from evoes.rollout import EvaluationResult, RolloutWorker


def peak_rss() -> int:
    """This process's peak resident memory in bytes (VmHWM: unlike ru_maxrss, not inherited
    from the parent across fork and exec)."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    return 0


THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _worker_main(connection, spec_bytes: bytes) -> None:
    import torch

    torch.set_num_threads(1)
    worker = None
    try:
        worker = RolloutWorker(cloudpickle.loads(spec_bytes))
        connection.send(("ready", None))
        while True:
            message = connection.recv()
            if message is None:
                break
            command, payload = message
            try:
                if command == "evaluate":
                    connection.send(("ok", worker.evaluate(*payload)))
                elif command == "peak_rss":
                    connection.send(("ok", peak_rss()))
                else:
                    raise ValueError(f"unknown worker command {command!r}")
            except Exception as error:
                connection.send(("error", _describe(error)))
    except (EOFError, KeyboardInterrupt, BrokenPipeError):
        pass
    except Exception as error:
        try:
            connection.send(("error", _describe(error)))
        except (BrokenPipeError, OSError):
            pass
    finally:
        if worker is not None:
            worker.close()


@contextlib.contextmanager
def _single_threaded_children():
    """Spawned workers inherit this environment: one BLAS/OpenMP thread each, one worker per core."""
    saved = {key: os.environ.get(key) for key in THREAD_VARIABLES}
    os.environ.update({key: "1" for key in THREAD_VARIABLES})
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _describe(error: Exception) -> dict:
    return {
        "message": str(error),
        "type": type(error).__name__,
        "generation": getattr(error, "generation", None),
        "sample": getattr(error, "sample", None),
        "traceback": traceback.format_exc(),
    }


def _raise(report: dict, worker: int):
    message = report["message"] if report["type"] == "EvaluationError" else f"{report['type']}: {report['message']}"
    raise EvaluationError(
        f"{message}\n(in worker process {worker}; its traceback follows)\n{report['traceback']}",
        generation=report["generation"],
        sample=report["sample"],
    )


class ProcessBackend(Backend):
    """``workers`` spawned processes; each generation's blocks are dealt out in contiguous shares.

    The spec (env factory, policy, extractors) is sent once at start; per generation only the
    component means and the sample descriptors travel. Workers exit when closed, and on their own
    when the driver dies (their pipe closes).
    """

    def __init__(self, spec, workers: int):
        super().__init__(spec)
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        context = mp.get_context("spawn")
        payload = cloudpickle.dumps(spec)
        self.processes, self.connections = [], []
        try:
            with _single_threaded_children():
                for _ in range(workers):
                    parent, child = context.Pipe()
                    process = context.Process(target=_worker_main, args=(child, payload), daemon=True)
                    process.start()
                    child.close()
                    self.processes.append(process)
                    self.connections.append(parent)
            for i, connection in enumerate(self.connections):
                status, report = self._receive(connection, i)
                if status == "error":
                    _raise(report, i)
        except BaseException:
            self.close()
            raise

    def _receive(self, connection, i):
        try:
            return connection.recv()
        except EOFError:
            raise EvaluationError(f"worker process {i} died (exit code {self.processes[i].exitcode})") from None

    def evaluate(self, request):
        all_blocks = self.blocks(request)
        shares = np.array_split(np.arange(len(all_blocks)), len(self.processes))
        jobs = [(c, [all_blocks[j] for j in share]) for c, share in zip(self.connections, shares) if len(share)]
        for connection, rows in jobs:
            connection.send(("evaluate", (request, rows)))
        parts, first_error = [], None
        for i, (connection, _) in enumerate(jobs):
            status, payload = self._receive(connection, i)
            if status == "error" and first_error is None:
                first_error = (payload, i)
            parts.append(payload)
        if first_error is not None:
            _raise(*first_error)
        checks.same_length([p.bc.shape[1] for p in parts], [np.concatenate(rows) for _, rows in jobs],
                           self.spec.env_name, self.spec.behavior_name, request.generation)
        return EvaluationResult.concat(parts)

    def peak_rss(self) -> list[int]:
        """Each worker's peak resident memory, in bytes."""
        for connection in self.connections:
            connection.send(("peak_rss", None))
        return [self._receive(connection, i)[1] for i, connection in enumerate(self.connections)]

    def close(self):
        for connection in self.connections:
            try:
                connection.send(None)
            except (BrokenPipeError, OSError):
                pass
        for process in self.processes:
            process.join(timeout=5)
            if process.is_alive():
                process.terminate()
                process.join(timeout=5)
        for connection in self.connections:
            connection.close()
        self.processes, self.connections = [], []
