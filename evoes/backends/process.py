"""Evaluation on all cores of one machine: one worker process per core, each with its own envs."""

import multiprocessing as mp
import traceback

import cloudpickle
import numpy as np

from evoes.backends.base import Backend
from evoes.errors import EvaluationError
from evoes.rollout import EvaluationResult, RolloutWorker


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
            request, rows = message
            try:
                connection.send(("ok", worker.evaluate(request, rows)))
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
            connection.send((request, rows))
        parts, first_error = [], None
        for i, (connection, _) in enumerate(jobs):
            status, payload = self._receive(connection, i)
            if status == "error" and first_error is None:
                first_error = (payload, i)
            parts.append(payload)
        if first_error is not None:
            _raise(*first_error)
        return EvaluationResult.concat(parts)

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
