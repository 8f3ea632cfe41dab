"""The worker process of ``ProcessBackend``: a fresh interpreter that never imports the user's ``__main__``.

It starts as ``python -c BOOT`` rather than through multiprocessing's spawn, which re-runs the
user's main module in every child: a script without ``if __name__ == "__main__":``, a program
piped to ``python -`` and a notebook cell all train with workers, because everything a worker needs
comes in the pickled spec. It dies with its driver, even in the middle of a block.

A worker imports the rollout code only (numpy, Gymnasium, MuJoCo), never torch unless the user's
policy or behaviour does: ``import evoes`` is lazy, so starting a worker costs its imports of the
env and not torch's few seconds.
"""

import ctypes
import os
import signal
import sys
import threading
import time
import traceback

BOOTSTRAP_VARIABLE = "EVOES_WORKER_BOOTSTRAP"
BOOT = (
    "import json, os, sys; boot = json.loads(os.environ.pop({var!r})); sys.path[:] = boot['sys_path']; "
    "from evoes.backends.worker_process import main; main(boot)"
).format(var=BOOTSTRAP_VARIABLE)
PARENT_POLL_SECONDS = 0.25
PR_SET_PDEATHSIG = 1


def memory_status() -> dict:
    """This process's resident memory by kind, in bytes, from /proc/self/status: private
    (RssAnon), file-backed, shared (RssShmem, where a Ray node's object store shows up), all of it
    (VmRSS) and the peak (VmHWM: unlike ru_maxrss, not inherited across fork and exec)."""
    fields = {"RssAnon": "anon", "RssFile": "file", "RssShmem": "shmem", "VmRSS": "rss", "VmHWM": "peak"}
    status = {}
    with open("/proc/self/status") as lines:
        for line in lines:
            key = line.split(":")[0]
            if key in fields:
                status[fields[key]] = int(line.split()[1]) * 1024
    return status


def peak_rss() -> int:
    """This process's peak resident memory in bytes (0 where the kernel does not say)."""
    return memory_status().get("peak", 0)


def describe(error: BaseException) -> dict:
    """An exception as plain data, with its traceback, to be raised again on the driver."""
    return {
        "message": str(error),
        "type": type(error).__name__,
        "generation": getattr(error, "generation", None),
        "sample": getattr(error, "sample", None),
        "traceback": "".join(traceback.format_exception(error)),
    }


def die_with_parent(parent: int, use_pdeathsig: bool) -> None:
    """Exit when the driver process ``parent`` is gone: the kernel's parent-death signal where it
    applies (the driver's main thread spawned us), and a thread that watches the parent pid."""
    if use_pdeathsig and sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:
        os._exit(1)

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_SECONDS)
        os._exit(1)

    threading.Thread(target=watch, name="evoes-parent-watch", daemon=True).start()


def main(boot: dict) -> None:
    """Handshake (hello → spec → ready), then run blocks until told to stop or the pipe closes."""
    from multiprocessing.connection import Connection

    die_with_parent(boot["parent"], boot["pdeathsig"])
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the driver's to handle; it stops us.
    os.set_inheritable(boot["fd"], False)  # a subprocess of an env must not keep our pipe open
    connection = Connection(boot["fd"])
    worker = None
    try:
        connection.send(("hello", os.getpid()))
        import cloudpickle

        from evoes.backends.rollout_worker import RolloutWorker

        worker = RolloutWorker(cloudpickle.loads(connection.recv_bytes()))
        if "torch" in sys.modules:  # a user's policy or behaviour brought it: one thread, as workers share the cores
            sys.modules["torch"].set_num_threads(1)
        connection.send(("ready", None))
        _serve(connection, worker)
    except (EOFError, BrokenPipeError, ConnectionResetError):
        pass
    except BaseException as error:
        try:
            connection.send(("error", describe(error)))
        except OSError:
            pass
        sys.exit(1)
    finally:
        if worker is not None:
            worker.close()


def _serve(connection, worker) -> None:
    request = None
    while True:
        message = connection.recv()
        if message is None:
            return
        command, payload = message
        if command == "evaluate":
            new_request, blocks = payload
            request = new_request if new_request is not None else request
            for position, block in blocks:
                try:
                    result = worker.evaluate(request, [block])
                except Exception as error:
                    connection.send(("error", describe(error)))
                    break
                connection.send(("block", (position, result)))
        elif command == "peak_rss":
            connection.send(("peak_rss", peak_rss()))
        else:
            connection.send(("error", describe(ValueError(f"unknown worker command {command!r}"))))
