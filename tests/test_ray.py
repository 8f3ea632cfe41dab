"""The Ray backend on a 2-node cluster simulated on this machine: same runs, lost actors survived."""

import functools
import ipaddress
import logging
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
import uuid

import numpy as np
import pytest
import ray
import torch
from ray.cluster_utils import Cluster

from evoes import Trainer
from evoes.strategies import MaxEnt, MaxVar
from fault_envs import StartFaultFactory, TriggeredFaultEnv

psutil = pytest.importorskip("psutil")  # Ray's own copy (ray/thirdparty_files), on the path once ray is imported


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


def _run(env, generations=2, **kwargs):
    strategy = MaxEnt(population_size=8, sigma=0.05)
    with Trainer(strategy, env, horizon=20, seed=11, block_size=2, **kwargs) as trainer:
        history = trainer.fit(generations, progress=False)
        places = trainer.backend.locations() if trainer.backend.name == "ray" else None
        return [{k: v for k, v in r.items() if k != "seconds"} for r in history], trainer.population.mean.detach().clone(), places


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
    assert all(re.fullmatch(r"evoes: Ray actor \d+ \(pid \d+\) was lost at generation 1 \(killed by signal SIGKILL\); [1-9]\d* block\(s\) re-run", w)
               for w in warnings[:2]), warnings
    assert re.fullmatch(r"evoes: Ray actor \d+.* was lost at generation 2 \(silent for 5 s \(worker_timeout\), killed\); [1-9]\d* block\(s\) re-run",
                        warnings[2]), warnings


def test_actors_lost_while_starting_are_replaced_with_their_exit_code_or_signal_and_the_run_is_unchanged(cluster, tmp_path, caplog):
    """One actor SIGKILLed while it starts, another exits (code 3) while it starts: both are
    replaced before the first generation, their ends named."""
    make = functools.partial(Trainer, MaxVar(population_size=16, sigma=0.1, lr=0.05), StartFaultFactory(tmp_path), seed=4, block_size=2)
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
    causes = sorted(re.fullmatch(r"evoes: Ray actor \d+ \(pid \d+\) was lost \((.*)\); another is started in its place", w).group(1) for w in lost)
    assert causes == ["exited with code 3 while starting", "killed by signal SIGKILL while starting"], lost


def test_actors_read_the_noise_table_from_the_object_store_without_a_copy(cluster):
    """The default HalfCheetah table is 2^25 float32 (128 MiB): an actor holds a read-only view of
    the node's shared copy, and its memory is that of an actor with a 2^17-value table."""

    def actor_memory(**kwargs):
        with Trainer(MaxEnt(population_size=4, sigma=0.02), "evoes/HalfCheetah-v5", horizon=5, backend="ray", workers=1, **kwargs) as t:
            t.fit(1, progress=False)
            return t.backend.memory()[0]

    large, small = actor_memory(), actor_memory(noise_table_size=2**17)
    assert large["table_bytes"] == 2**25 * 4 and small["table_bytes"] == 2**17 * 4
    assert not large["table_owns_data"] and not large["table_writeable"]
    for kind in ("anon", "peak"):
        assert large[kind] - small[kind] < large["table_bytes"] / 4, (kind, large, small)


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
        listening = [(p.name(), c.laddr.ip, c.laddr.port) for p in processes for c in p.net_connections("inet")
                     if c.status == psutil.CONN_LISTEN]
        assert "raylet" in names and "ray::DashboardAgent" in names and "ray::RolloutActor" in names, names
        assert listening and all(_loopback(ip) for _, ip, _ in listening), listening
        assert not [n for n in names if n.startswith("ray-dashboard")] and 8265 not in [port for _, _, port in listening]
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
