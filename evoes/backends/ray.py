"""Evaluation on Ray actors: on a local Ray started for the run, or on an existing cluster.

The noise table is put in the object store once and each actor reads it there without a copy
(one copy per node, shared by the node's actors). Per generation the request is put once and
shared by all actors; each call carries only the positions and sample indices of its blocks.
A lost actor (killed, its node gone, or silent for ``worker_timeout`` seconds) is replaced and its
unfinished blocks run again, with the same results: the scheduling is ``evoes.backends.pool``'s,
this module only starts, calls and kills the actors.
"""

import math
import os
import re
import shlex
import shutil
import signal
import sys
import tempfile
import time

import numpy as np

from evoes.util import validation
from evoes.backends import exits
from evoes.backends.pool import DEFAULT_WORKER_TIMEOUT, PoolBackend
from evoes.backends.ray_session import CLUSTER_DASHBOARD, DEFAULT_CONNECT_TIMEOUT, Session, check_address, import_ray
from evoes.backends.rollout_worker import RolloutWorker
from evoes.backends.worker_process import describe, memory_status, peak_rss
from evoes.util.errors import EvaluationError
from evoes.search.noise_table import NoiseTable

NOTE_WAIT_SECONDS = 2.0


class RolloutActor:
    """A ``RolloutWorker`` in a Ray actor. ``noise_values`` arrives resolved from the object store:
    a read-only view of the node's shared copy, which the table keeps without copying."""

    def __init__(self, spec, noise_values: np.ndarray):
        import torch

        torch.set_num_threads(1)
        self.worker = RolloutWorker(spec, noise=NoiseTable.from_values(noise_values, spec.noise_seed))

    def where(self) -> dict:
        import ray

        return {"pid": os.getpid(), "node": ray.get_runtime_context().get_node_id()}

    def evaluate(self, request, chunk):
        """Run the chunk's blocks; ("ok", [(position, result)]) or ("error", report)."""
        results = []
        for position, block in chunk:
            try:
                results.append((position, self.worker.evaluate(request, [block])))
            except Exception as error:
                return "error", describe(error)
        return "ok", results

    def memory(self) -> dict:
        table = self.worker.noise.values
        return dict(
            memory_status(),
            table_bytes=table.nbytes,
            table_owns_data=bool(table.flags.owndata),
            table_writeable=bool(table.flags.writeable),
        )

    def peak_rss(self) -> int:
        return peak_rss()

    def close(self) -> None:
        self.worker.close()


def driver_code_paths() -> list[str]:
    """The driver's import paths that hold user code (the script's folder, the working directory,
    added folders), without the interpreter's own and its site-packages: actors on this machine
    import what the driver imports, and a node with another Python is not handed this one's packages."""
    prefixes = {os.path.realpath(p) for p in (sys.prefix, sys.base_prefix, sys.exec_prefix, sys.base_exec_prefix)}
    paths = []
    for entry in sys.path:
        path = os.path.realpath(entry or os.getcwd())
        inside = any(os.path.commonpath([path, prefix]) == prefix for prefix in prefixes)
        if os.path.isdir(path) and not inside and "site-packages" not in path and path not in paths:
            paths.append(path)
    return paths


class _Slot:
    """One actor position: the actor now filling it, what it holds, and when it last answered."""

    def __init__(self, number: int, actor):
        self.number, self.actor, self.pid, self.node, self.started = number, actor, None, None, False
        self.place = actor.where.remote()  # runs before any block: known even if the actor hangs later
        self.call = None
        self.positions: list[int] = []
        self.heard = time.monotonic()

    @property
    def name(self) -> str:
        return f"Ray actor {self.number}" + (f" (pid {self.pid})" if self.pid else "")


class RayBackend(PoolBackend):
    """``actors`` Ray actors (default: one per CPU of the cluster), one CPU each, spread over the
    cluster's nodes. ``address`` (``"auto"``, ``"host:port"``, ``"ray://host:port"``, or None:
    ``RAY_ADDRESS`` if set, else a local Ray for the run, on loopback, stopped at ``close``) is
    checked, then reached within ``connect_timeout`` seconds; ``dashboard`` starts a local Ray's
    dashboard. A Ray session that is already initialised is used as it is (``evoes.backends.ray_session``)."""

    name, title = "ray", "Ray"
    queues_before_start = True

    def __init__(
        self,
        actors: int | None = None,
        *,
        address: str | None = None,
        worker_timeout: float = DEFAULT_WORKER_TIMEOUT,
        connect_timeout: float = DEFAULT_CONNECT_TIMEOUT,
        dashboard: bool = False,
    ):
        super().__init__()
        import_ray()
        actors = validation.optional(validation.integer, "workers", actors)
        if actors is not None and actors < 1:
            raise ValueError(f"the Ray backend needs workers (actors) >= 1 or None, got {actors!r}")
        self.actors, self.address = actors, check_address("ray_address", address)
        self.worker_timeout = validation.finite_positive("worker_timeout", worker_timeout)
        self.connect_timeout = validation.finite_positive("ray_connect_timeout", connect_timeout)
        self.dashboard = validation.boolean("ray_dashboard", dashboard)
        if self.dashboard and self.address not in (None, "local"):
            raise ValueError(
                f"ray_dashboard=True is for a local Ray that evoes starts, not the cluster at ray_address "
                f"{self.address!r}: {CLUSTER_DASHBOARD}"
            )
        self._uses_ray = False
        self._notes: str | None = None
        self._request_ref = None
        self._done: list = []

    @property
    def workers(self) -> int:
        return len(self.pool) if self.pool else (self.actors or 0)

    # -- lifecycle -----------------------------------------------------------------------------
    def start(self, spec):
        ray = import_ray()
        super().start(spec)
        Session.open(self.address, self.connect_timeout, self.dashboard)
        self._uses_ray = True
        try:
            self._cpus = float(ray.cluster_resources().get("CPU", 1))
            count = self.actors or max(1, int(self._cpus))
            # Asked for more actors than the cluster has CPUs, they share them, as processes would.
            self._cpus_each = min(1.0, math.floor(self._cpus / count * 1e4) / 1e4)
            self._actor_class = ray.remote(
                num_cpus=self._cpus_each,
                max_restarts=0,
                max_task_retries=0,
                scheduling_strategy="SPREAD",
                runtime_env=self._runtime_env(ray),
            )(RolloutActor)
            self._spec_ref = ray.put(spec)
            self._noise_ref = ray.put(NoiseTable(spec.noise_size, spec.noise_seed).values)
            self._start_pool(count)
        except BaseException:
            self.close()
            raise

    def _runtime_env(self, ray) -> dict | None:
        """The actors' import paths and, where every node is this machine (its paths are theirs),
        the launcher that notes how each actor's process ends (``evoes.backends.exits``)."""
        env = {}
        paths = os.pathsep.join(
            driver_code_paths() + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
        )
        if paths:
            env["env_vars"] = {"PYTHONPATH": paths}
        here = ray.util.get_node_ip_address()
        if all(node["NodeManagerAddress"] == here for node in ray.nodes() if node["Alive"]):
            self._notes = tempfile.mkdtemp(prefix="evoes-exits-")
            env.setdefault("env_vars", {})[exits.NOTES_VARIABLE] = self._notes
            env["py_executable"] = shlex.join([sys.executable, "-I", exits.__file__, sys.executable])
        return env or None

    def locations(self, timeout: float | None = None) -> list[dict]:
        """Each actor's process id and node id (waits for the actors to have started)."""
        ray = import_ray()
        places = ray.get([slot.place for slot in self.pool], timeout=timeout or self.worker_timeout)
        for slot, place in zip(self.pool, places):
            slot.pid, slot.node, slot.started = place["pid"], place["node"], True
        return places

    def memory(self) -> list[dict]:
        """Each actor's resident memory by kind (see ``evoes.backends.worker_process.memory_status``) and how it holds the table."""
        ray = import_ray()
        return ray.get([slot.actor.memory.remote() for slot in self.pool], timeout=self.worker_timeout)

    def peak_rss(self) -> list[int]:
        ray = import_ray()
        return ray.get([slot.actor.peak_rss.remote() for slot in self.pool], timeout=self.worker_timeout)

    def close(self):
        ray = import_ray()
        if self.pool and ray.is_initialized():
            try:
                ray.get([slot.actor.close.remote() for slot in self.pool], timeout=2)
            except Exception:
                pass
            for slot in self.pool:
                ray.kill(slot.actor)
        self.pool = []
        if self._notes is not None:
            shutil.rmtree(self._notes, ignore_errors=True)
            self._notes = None
        if self._uses_ray:
            self._uses_ray = False
            Session.close()

    # -- what the scheduler asks of the actors -------------------------------------------------
    def _start_worker(self, number: int) -> _Slot:
        return _Slot(number, self._actor_class.remote(self._spec_ref, self._noise_ref))

    def _open_generation(self, ledger) -> None:
        """The request goes to the object store once a generation; every call shares it."""
        self._request_ref = import_ray().put(ledger.request)

    def _close_generation(self) -> None:
        self._request_ref = None

    def _send(self, slot, request, chunk) -> None:
        slot.call = slot.actor.evaluate.remote(self._request_ref, chunk)

    def _wait(self, timeout):
        ray = import_ray()
        calls = [slot.call for slot in self.pool if slot.call is not None]
        places = [slot.place for slot in self.pool if not slot.started]
        self._done, _ = ray.wait(calls + places, num_returns=1, timeout=timeout)
        return [
            slot for slot in self.pool if self._finished_call(slot) or (not slot.started and slot.place in self._done)
        ]

    def _finished_call(self, slot) -> bool:
        return slot.call is not None and slot.call in self._done

    def _receive(self, slot):
        """What a finished call returned, else the answer of an actor that has started."""
        ray = import_ray()
        if not self._finished_call(slot):
            return self._located(slot, ray)
        call, slot.call = slot.call, None
        try:
            status, payload = ray.get(call)
        except _losses(ray) as error:
            return "lost", self._death(slot, error, ray)
        if not slot.started:  # its call ran, so it has started
            self._located(slot, ray)
        return ("error", payload) if status == "error" else ("results", payload)

    def _kill(self, slot, hung: bool) -> None:
        ray = import_ray()
        ray.kill(slot.actor)
        if hung:
            self._kill_if_local(slot, ray)

    def _silent(self, slot, ledger) -> None:
        """While the backend starts, an actor that has not started in time means the cluster lacks CPUs."""
        if ledger is None:
            raise EvaluationError(
                f"{len(self.pool)} Ray actors of {self._cpus_each:g} CPU did not all start within {self._limit(slot):g} s; "
                f"the cluster has {self._cpus:g} CPUs (ray.available_resources() tells how many are free)"
            )
        super()._silent(slot, ledger)

    def _located(self, slot, ray):
        """The actor has said where it runs: it has started, and its clock starts now; or it died on the way."""
        try:
            place = ray.get(slot.place)
        except _losses(ray) as error:
            return "lost", self._death(slot, error, ray)
        slot.pid, slot.node, slot.started, slot.heard = place["pid"], place["node"], True, time.monotonic()
        return None

    @staticmethod
    def _kill_if_local(slot, ray) -> None:
        """``ray.kill`` asks the actor to exit, which a stopped process never does: on this node,
        SIGKILL it too."""
        ready, _ = ray.wait([slot.place], timeout=0)
        if not ready:
            return
        try:
            place = ray.get(slot.place)
        except ray.exceptions.RayError:
            return
        if place["node"] == ray.get_runtime_context().get_node_id():
            try:
                os.kill(place["pid"], signal.SIGKILL)
            except ProcessLookupError:
                pass

    def _death(self, slot, error, ray) -> str:
        """How a lost actor ended: its exit code or signal, as the launcher noted it, or what Ray
        says where no note comes (a node of another machine, a process gone before it said its pid)."""
        if slot.pid is None and ray.wait([slot.place], timeout=0)[0]:
            try:
                place = ray.get(slot.place)
                slot.pid, slot.node = place["pid"], place["node"]
            except ray.exceptions.RayError:
                pass
        if slot.pid is None:  # it died starting: Ray's message names its process
            said = re.search(r"\bpid: (\d+)", str(error))
            slot.pid = int(said.group(1)) if said else None
        if self._notes is not None and slot.pid is not None:
            deadline = time.monotonic() + NOTE_WAIT_SECONDS
            while time.monotonic() < deadline:
                note = exits.read_note(self._notes, slot.pid)
                if note is not None:
                    return note
                time.sleep(0.05)
        return f"died: {type(error).__name__}, Ray does not report its exit code or signal"


def _losses(ray) -> tuple:
    """The errors of a call or an actor's start that mean the actor is gone."""
    return ray.exceptions.RayActorError, ray.exceptions.ObjectLostError
