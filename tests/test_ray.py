"""The Ray backend on a 2-node cluster simulated on this machine: same runs, lost actors survived."""

import functools
import ipaddress
import json
import logging
import os
import re
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
import uuid
from concurrent import futures

import pytest
import ray
import torch
from ray.cluster_utils import Cluster

from evoes import Trainer
from evoes.backends import ray_session
from evoes.strategies import MaxEnt, MaxVar
from fault_envs import StartFaultFactory, TriggeredFaultEnv

psutil = pytest.importorskip("psutil")  # Ray's own copy (ray/thirdparty_files), on the path once ray is imported


# -- the address probe and ray_connect_timeout: tiny fake servers on loopback, no Ray started ---------
# (these run before the module's cluster exists: a connect needs Ray not yet initialised)
SETTINGS_FRAME = bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])


class FakeHttp2Server:
    """On 127.0.0.1: answers each connection's HTTP/2 preface with a SETTINGS frame, as any gRPC
    server does, then says nothing more (``close=True``: hangs up). Stops itself after ``seconds``."""

    def __init__(self, close=False, seconds=30.0):
        self.socket = socket.create_server(("127.0.0.1", 0))
        self.socket.settimeout(0.1)
        self.port, self.close, self.deadline = self.socket.getsockname()[1], close, time.monotonic() + seconds
        self.connections = []
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        while time.monotonic() < self.deadline:
            try:
                connection, _ = self.socket.accept()
            except (TimeoutError, OSError):
                continue
            connection.settimeout(5.0)
            try:
                connection.recv(24)
                connection.sendall(SETTINGS_FRAME)
            except OSError:
                pass
            if self.close:
                connection.close()
            else:
                self.connections.append(connection)
        for connection in self.connections:
            connection.close()
        self.socket.close()

    def stop(self):
        self.deadline = 0.0
        self.thread.join(2.0)


def _refused_within(address, timeout, *words):
    """``fit`` on ``address`` fails with a ConnectionError naming it and ``words``, within ``timeout`` + 1 s."""
    assert not ray.is_initialized()
    trainer = Trainer(
        MaxVar(population_size=4, sigma=0.1),
        "evoes/InterferencePattern-v0",
        init_params=[1.0],
        backend="ray",
        ray_address=address,
        ray_connect_timeout=timeout,
    )
    start = time.monotonic()
    with pytest.raises(ConnectionError) as caught:
        trainer.fit(1, progress=False)
    seconds = time.monotonic() - start
    message = str(caught.value)
    assert (
        f"no Ray cluster answers at ray_address {address!r} (" in message
        and f"ray_connect_timeout {timeout:g} s" in message
    )
    for word in words:
        assert word in message, message
    assert seconds < timeout + 1.0 and not ray.is_initialized() and trainer.generation == 0
    return message


@pytest.mark.parametrize("scheme", ["", "ray://"])
def test_an_http2_server_that_is_not_ray_is_refused_within_the_timeout(monkeypatch, scheme):
    """Any gRPC server answers the HTTP/2 preface with SETTINGS; only a Ray GCS gives its cluster
    id, only a Ray Client server answers a PING: the probe asks that, within ray_connect_timeout."""
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    server = FakeHttp2Server()
    try:
        _refused_within(f"{scheme}127.0.0.1:{server.port}", 2, "timed out")
    finally:
        server.stop()
    hangs_up = FakeHttp2Server(close=True)
    try:
        _refused_within(f"{scheme}127.0.0.1:{hangs_up.port}", 2, "UNAVAILABLE")
    finally:
        hangs_up.stop()


@pytest.mark.parametrize("scheme,kind", [("", "Ray GCS"), ("ray://", "Ray Client server")])
def test_a_grpc_service_that_is_not_ray_is_refused_at_once(monkeypatch, scheme, kind):
    import grpc

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    server = grpc.server(futures.ThreadPoolExecutor(2))
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    try:
        _refused_within(f"{scheme}127.0.0.1:{port}", 5, f"a gRPC server answers, but not as a {kind}")
    finally:
        server.stop(0)


FAKE_CLUSTER = textwrap.dedent(
    """
    import json, os, sys, threading, time
    from concurrent import futures
    import grpc
    from ray.core.generated import gcs_service_pb2, ray_client_pb2
    from evoes.backends.ray_session import Session
    import ray

    stop = threading.Event()
    ANSWERS = {"/ray.rpc.NodeInfoGcsService/GetClusterId": gcs_service_pb2.GetClusterIdReply(cluster_id=b"c" * 28),
               "/ray.rpc.RayletDriver/ClusterInfo": ray_client_pb2.ClusterInfoResponse(json="{}")}

    class PassesTheProbe(grpc.GenericRpcHandler):
        # what the probe asks is answered as Ray does; every other call waits, unanswered, at most 30 s
        def service(self, details):
            if details.method in ANSWERS:
                answer = ANSWERS[details.method]
                return grpc.unary_unary_rpc_method_handler(lambda request, context: answer,
                                                           response_serializer=type(answer).SerializeToString)
            return grpc.stream_stream_rpc_method_handler(lambda requests, context: (stop.wait(30), iter(()))[1])

    server = grpc.server(futures.ThreadPoolExecutor(8), handlers=[PassesTheProbe()])
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    start = time.monotonic()
    try:
        Session.open(sys.argv[1] + f"127.0.0.1:{port}", 2.0, False)
        error = None
    except Exception as caught:
        error = f"{type(caught).__name__}: {caught}"
    print(json.dumps({"error": error, "seconds": time.monotonic() - start, "initialized": bool(ray.is_initialized())}), flush=True)
    os._exit(0)  # the abandoned ray.init may still be inside Ray's core: this process ends it
    """
)


@pytest.mark.parametrize("scheme", ["", "ray://"])
def test_ray_connect_timeout_bounds_a_ray_init_that_hangs_after_the_probe(scheme):
    """A server that passes the probe but answers nothing else: ray.init hangs, and the watchdog
    gives the answer at ray_connect_timeout (in a fresh process, without token authentication,
    so that ray.init gets as far as it can)."""
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    env.update(RAY_AUTH_MODE="disabled", PYTHONPATH=os.pathsep.join(sys.path))
    done = subprocess.run(
        [sys.executable, "-c", FAKE_CLUSTER, scheme], capture_output=True, text=True, timeout=120, env=env
    )
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    address = f"{scheme}127.0.0.1:"
    assert report["error"].startswith(
        f"ConnectionError: could not connect to the Ray cluster at ray_address '{address}"
    ), report
    assert "ray.init did not finish within ray_connect_timeout 2 s; the attempt is abandoned" in report["error"], report
    assert report["seconds"] < 3.0 and not report["initialized"], report


def test_an_attempt_past_its_deadline_is_ended_and_undone():
    """The watchdog itself: an attempt still running at its deadline is abandoned, ended as soon
    as it runs Python code again, and what it set up is undone; one that finishes in time is kept."""
    undone = []

    def retries_forever():
        while True:
            time.sleep(0.01)

    attempt = ray_session.Attempt(retries_forever, lambda: undone.append("late"))
    attempt.start()
    assert attempt.wait(0.2) is False
    attempt.join(2.0)
    assert not attempt.is_alive() and undone == ["late"]

    attempt = ray_session.Attempt(lambda: time.sleep(0.5), lambda: undone.append("slow"))  # in C past the deadline
    attempt.start()
    assert attempt.wait(0.1) is False
    attempt.join(2.0)
    assert not attempt.is_alive() and undone == ["late", "slow"]

    attempt = ray_session.Attempt(lambda: None, lambda: undone.append("in time"))
    attempt.start()
    assert attempt.wait(2.0) is True
    attempt.join(2.0)
    assert undone == ["late", "slow"] and attempt.error is None

    failing = ray_session.Attempt(lambda: 1 / 0, lambda: undone.append("failed"))
    failing.start()
    assert failing.wait(2.0) is True and isinstance(failing.error, ZeroDivisionError) and undone == ["late", "slow"]


def test_a_connect_waits_for_the_attempt_an_earlier_one_abandoned(monkeypatch):
    """Two ray.init at once would race: a connect after a timed-out one lets the abandoned attempt end first."""
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    assert not ray.is_initialized()
    calls = []

    def init(**kwargs):
        calls.append("init")
        while len(calls) == 1:  # the first call hangs, in Python, until it is ended
            time.sleep(0.01)

    monkeypatch.setattr(ray_session, "reach", lambda *args: None)
    monkeypatch.setattr(ray, "init", init)
    monkeypatch.setattr(ray, "shutdown", lambda: calls.append("shutdown"))
    start = time.monotonic()
    with pytest.raises(
        ConnectionError, match=r"ray.init did not finish within ray_connect_timeout 0.5 s; the attempt is abandoned"
    ):
        ray_session.Session._connect(ray, "ray_address", "127.0.0.1:6379", 0.5)
    assert time.monotonic() - start < 1.0
    ray_session.Session._connect(ray, "ray_address", "127.0.0.1:6379", 2.0)
    assert calls == ["init", "shutdown", "init"] and ray_session.Session.abandoned is None


@pytest.fixture(scope="module")
def cluster():
    """One Ray session for the module: a head and a second node of 2 logical CPUs each."""
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 2, "include_dashboard": False})
    cluster.add_node(num_cpus=2)
    cluster.wait_for_nodes()
    ray.init(address=cluster.address)
    yield cluster
    ray.shutdown()
    cluster.shutdown()


#: Enough noise for HalfCheetah's default MLP, quick to build and to put in the object store (the
#: default table is 2**25 values).
SMALL_TABLE = 400_000


def _run(env, generations=2, **kwargs):
    strategy = MaxEnt(population_size=8, sigma=0.05)
    with Trainer(strategy, env, horizon=20, seed=11, block_size=2, noise_table_size=SMALL_TABLE, **kwargs) as trainer:
        history = trainer.fit(generations, progress=False)
        places = trainer.backend.locations() if trainer.backend.name == "ray" else None
        return (
            [{k: v for k, v in r.items() if k != "seconds"} for r in history],
            trainer.population.mean.detach().clone(),
            places,
        )


@pytest.mark.parametrize("env", ["evoes/HalfCheetah-v5", "CartPole-v1"])
def test_same_run_serial_process_and_ray_with_1_and_3_actors_across_2_nodes(cluster, env):
    serial = _run(env, workers=0)
    process = _run(env, workers=2)
    one = _run(env, backend="ray", workers=1)
    three = _run(env, backend="ray", workers=3, ray_address=cluster.address)
    for other in (process, one, three):
        assert other[0] == serial[0] and torch.equal(other[1], serial[1])
    assert len(three[2]) == 3 and len({place["node"] for place in three[2]}) == 2  # actors spread over both nodes


def test_lost_actors_are_replaced_and_the_run_is_unchanged(cluster, tmp_path, caplog):
    """An actor SIGKILLed by its pid while idle, one killed in the middle of a block, one stopped
    (SIGSTOP) until ``worker_timeout``: the run equals the undisturbed one."""
    env = functools.partial(TriggeredFaultEnv, triggers=str(tmp_path))
    make = functools.partial(Trainer, MaxVar(population_size=16, sigma=0.1, lr=0.05), env, seed=4, block_size=2)
    with make(workers=0) as trainer:
        undisturbed = trainer.fit(4, progress=False), trainer.population.mean.detach().clone()

    def inject(trainer, record):
        if record["generation"] == 0:
            os.kill(trainer.backend.locations()[0]["pid"], signal.SIGKILL)
            (tmp_path / "kill").touch()
        elif record["generation"] == 1:
            (tmp_path / "stop").touch()

    with caplog.at_level(logging.WARNING, logger="evoes"), make(backend="ray", workers=2, worker_timeout=5) as trainer:
        history = trainer.fit(4, progress=False, callback=inject)
        mean = trainer.population.mean.detach().clone()
    strip = lambda h: [{k: v for k, v in r.items() if k not in ("seconds", "workers_lost")} for r in h]  # noqa: E731
    assert strip(history) == strip(undisturbed[0]) and torch.equal(mean, undisturbed[1])
    assert [r["workers_lost"] for r in history] == [0, 2, 1, 0]
    warnings = [r.getMessage() for r in caplog.records if "was lost" in r.getMessage()]
    assert len(warnings) == 3
    assert all(
        re.fullmatch(
            r"evoes: Ray actor \d+ \(pid \d+\) was lost at generation 1 \(killed by signal SIGKILL\); [1-9]\d* block\(s\) re-run",
            w,
        )
        for w in warnings[:2]
    ), warnings
    assert re.fullmatch(
        r"evoes: Ray actor \d+.* was lost at generation 2 \(silent for 5 s \(worker_timeout\), killed\); [1-9]\d* block\(s\) re-run",
        warnings[2],
    ), warnings


def test_actors_lost_while_starting_are_replaced_with_their_exit_code_or_signal_and_the_run_is_unchanged(
    cluster, tmp_path, caplog
):
    """One actor SIGKILLed while it starts, another exits (code 3) while it starts: both are
    replaced before the first generation, their ends named."""
    make = functools.partial(
        Trainer, MaxVar(population_size=16, sigma=0.1, lr=0.05), StartFaultFactory(tmp_path), seed=4, block_size=2
    )
    with make(workers=0) as trainer:
        undisturbed = trainer.fit(2, progress=False), trainer.population.mean.detach().clone()
    for name in ("start-kill#1", "start-exit#1"):
        (tmp_path / name).touch()
    with caplog.at_level(logging.WARNING, logger="evoes"), make(backend="ray", workers=2) as trainer:
        history = trainer.fit(2, progress=False)
        mean = trainer.population.mean.detach().clone()
    strip = lambda h: [{k: v for k, v in r.items() if k not in ("seconds", "workers_lost")} for r in h]  # noqa: E731
    assert strip(history) == strip(undisturbed[0]) and torch.equal(mean, undisturbed[1])
    assert sum(r["workers_lost"] for r in history) == 2
    lost = [r.getMessage() for r in caplog.records if "was lost" in r.getMessage()]
    causes = sorted(
        re.fullmatch(r"evoes: Ray actor \d+ \(pid \d+\) was lost \((.*)\); another is started in its place", w).group(1)
        for w in lost
    )
    assert causes == ["exited with code 3 while starting", "killed by signal SIGKILL while starting"], lost


def test_actors_read_the_noise_table_from_the_object_store_without_a_copy(cluster):
    """The default HalfCheetah table is 2^25 float32 (128 MiB): an actor holds a read-only view of
    the node's shared copy, and its memory is that of an actor with a 2^17-value table."""

    def actor_memory(**kwargs):
        with Trainer(
            MaxEnt(population_size=4, sigma=0.02), "evoes/HalfCheetah-v5", horizon=5, backend="ray", workers=1, **kwargs
        ) as t:
            t.fit(1, progress=False)
            return t.backend.memory()[0]

    large, small = actor_memory(), actor_memory(noise_table_size=2**17)
    assert large["table_bytes"] == 2**25 * 4 and small["table_bytes"] == 2**17 * 4
    assert not large["table_owns_data"] and not large["table_writeable"]
    for kind in ("anon", "peak"):
        assert large[kind] - small[kind] < large["table_bytes"] / 4, (kind, large, small)


def test_a_driver_connects_to_a_real_cluster_through_the_probe_and_the_watchdog(cluster, monkeypatch):
    """The probe's question is one a real GCS answers (with the cluster's token), and a ray.init run
    by the watchdog's thread gives a driver that trains; evoes disconnects what it connected."""
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    ray.shutdown()
    try:
        history, _, places = _run("CartPole-v1", generations=1, backend="ray", workers=1, ray_address=cluster.address)
        assert len(history) == 1 and len(places) == 1 and not ray.is_initialized()
    finally:
        if not ray.is_initialized():
            ray.init(address=cluster.address)


LOCAL_DRIVER = textwrap.dedent(
    """
    import time
    from evoes import Trainer
    from evoes.strategies import StandardES

    trainer = Trainer(StandardES(population_size=4, sigma=0.1), "CartPole-v1", backend="ray", workers=1, horizon=5)
    trainer.fit(1, progress=False)
    print("trained", flush=True)
    time.sleep(600)
    """
)


def _loopback(ip: str) -> bool:
    address = ipaddress.ip_address(ip.split("%")[0])
    return address.is_loopback or bool(getattr(address, "ipv4_mapped", None) and address.ipv4_mapped.is_loopback)


def _alive(processes) -> list:
    alive = []
    for process in processes:
        try:
            if process.is_running() and process.status() != psutil.STATUS_ZOMBIE:
                alive.append(process)
        except psutil.NoSuchProcess:
            pass
    return alive


def test_a_local_ray_listens_on_loopback_only_without_a_dashboard_and_ends_with_its_driver():
    """The local Ray evoes starts for a run: every socket of its processes that listens is on a
    loopback address, no dashboard runs, and all its processes (the agents the raylet starts
    included) are gone within 30 s of the driver's SIGKILL."""
    env = dict(os.environ, EVOES_TEST_RUN=uuid.uuid4().hex, PYTHONPATH=os.pathsep.join(sys.path))
    env.pop("RAY_ADDRESS", None)
    driver = subprocess.Popen([sys.executable, "-c", LOCAL_DRIVER], env=env, stdout=subprocess.PIPE, text=True)
    processes = []
    try:
        assert driver.stdout.readline().strip() == "trained"
        processes = psutil.Process(driver.pid).children(recursive=True)
        names = sorted(p.name() for p in processes)
        listening = [
            (p.name(), c.laddr.ip, c.laddr.port)
            for p in processes
            for c in p.net_connections("inet")
            if c.status == psutil.CONN_LISTEN
        ]
        assert "raylet" in names and "ray::DashboardAgent" in names and "ray::RolloutActor" in names, names
        assert listening and all(_loopback(ip) for _, ip, _ in listening), listening
        assert not [n for n in names if n.startswith("ray-dashboard")] and 8265 not in [
            port for _, _, port in listening
        ]
        driver.kill()
        driver.wait()
        deadline = time.monotonic() + 30.0
        while _alive(processes) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert [(p.pid, p.name()) for p in _alive(processes)] == []
    finally:
        driver.kill()
        driver.wait()
        for process in _alive(processes):
            process.kill()


def test_a_local_ray_run_prints_nothing_of_its_own():
    """No Ray start-up line, no MuJoCo warning forwarded from the actors, no blank actor lines."""
    code = textwrap.dedent("""
        from evoes import MaxVar, Trainer
        with Trainer(MaxVar(population_size=4), "evoes/HalfCheetah-v5", horizon=3, backend="ray", workers=1) as trainer:
            trainer.fit(1, progress=False)
        print("done")
    """)
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=240, env=env)
    assert done.returncode == 0, done.stderr
    assert done.stdout == "done\n" and done.stderr == "", (done.stdout, done.stderr)
