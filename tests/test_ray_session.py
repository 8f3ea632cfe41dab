"""Ray sessions: the forms ray_address may take, the Ray options, and an address where no cluster
answers, each refused before any work or within ray_connect_timeout."""

import re

import numpy as np
import pytest

from evoes import Trainer
from refusals import tiny

ENV = "evoes/InterferencePattern-v0"
NAN, INF = float("nan"), float("inf")


RAY_FORMS = "'auto' (the cluster `ray start` made on this machine), 'HOST:PORT'"


@pytest.mark.parametrize(
    "address",
    [
        "garbage!!",
        "10.0.0.1",
        "10.0.0.1:0",
        "10.0.0.1:65536",
        "10.0.0.1:",
        ":6379",
        "ray://",
        "ray://10.0.0.1",
        "http://10.0.0.1:6379",
        "head node:6379",
        "[::1:6379",
        "10.0.0.1:6379/x",
        "-head:6379",
        "",
    ],
)
def test_ray_address_of_a_form_ray_does_not_accept(address):
    with pytest.raises(
        ValueError,
        match=re.escape(f"ray_address must be {RAY_FORMS}")
        + r".*with a port in 1-65535; got "
        + re.escape(repr(address)),
    ):
        Trainer(tiny(), ENV, init_params=[1.0], backend="ray", ray_address=address)


@pytest.mark.parametrize("address", [6379, b"10.0.0.1:6379", ["auto"]])
def test_ray_address_of_a_wrong_type(address):
    with pytest.raises(
        TypeError, match=re.escape(f"ray_address must be a string, {RAY_FORMS}") + r".*got " + re.escape(repr(address))
    ):
        Trainer(tiny(), ENV, init_params=[1.0], backend="ray", ray_address=address)


@pytest.mark.parametrize(
    "address", ["auto", "local", "10.0.0.1:6379", "head-1.cluster.local:6379", "[::1]:6379", "ray://10.0.0.1:10001"]
)
def test_ray_address_of_each_accepted_form_is_accepted(address):
    assert Trainer(tiny(), ENV, init_params=[1.0], backend="ray", ray_address=address).workers == 0


@pytest.mark.parametrize("value", ["yes", 1, 0, None, "False"])
def test_ray_dashboard_must_be_a_bool(value):
    with pytest.raises(TypeError, match=re.escape(f"ray_dashboard must be True or False, got {value!r}")):
        Trainer(tiny(), ENV, init_params=[1.0], backend="ray", ray_dashboard=value)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"backend": "process", "ray_dashboard": True}, "ray_dashboard is for backend='ray', not 'process'"),
        (
            {"backend": "ray", "ray_dashboard": True, "ray_address": "10.0.0.1:6379"},
            "ray_dashboard=True is for a local Ray that evoes starts, not the cluster at ray_address '10.0.0.1:6379'",
        ),
        (
            {"backend": "ray", "ray_connect_timeout": 0},
            "ray_connect_timeout must be positive (a finite number > 0), got 0.0",
        ),
        (
            {"backend": "ray", "ray_connect_timeout": -3.0},
            "ray_connect_timeout must be positive (a finite number > 0), got -3.0",
        ),
        ({"backend": "ray", "ray_connect_timeout": NAN}, "ray_connect_timeout must be a finite number, got nan"),
        ({"backend": "ray", "ray_connect_timeout": INF}, "ray_connect_timeout must be a finite number, got inf"),
    ],
)
def test_bad_ray_options(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        Trainer(tiny(), ENV, init_params=[1.0], **kwargs)


def test_ray_connect_timeout_of_a_wrong_type():
    with pytest.raises(TypeError, match=re.escape("ray_connect_timeout must be a real number, got '5' (str)")):
        Trainer(tiny(), ENV, init_params=[1.0], backend="ray", ray_connect_timeout="5")
    assert Trainer(tiny(), ENV, init_params=[1.0], backend="ray", ray_connect_timeout=np.float32(2.5)).workers == 0


@pytest.mark.parametrize("address", ["127.0.0.1:1", "ray://127.0.0.1:1", "silent", "not-grpc"])
def test_ray_address_where_no_cluster_answers_fails_within_the_timeout(monkeypatch, address):
    """A closed port, a port that accepts and stays silent, and one that answers but not as gRPC:
    each refused within ray_connect_timeout, naming the address and how to start a cluster."""
    import socket
    import threading
    import time

    ray = pytest.importorskip("ray")
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    assert not ray.is_initialized()
    server = socket.create_server(("127.0.0.1", 0))
    if address in ("silent", "not-grpc"):
        reply = b"HTTP/1.1 400 Bad Request\r\n\r\n" if address == "not-grpc" else b""
        address = f"127.0.0.1:{server.getsockname()[1]}"
        accepted = []

        def answer():
            connection, _ = server.accept()
            accepted.append(connection)
            connection.sendall(reply)

        threading.Thread(target=answer, daemon=True).start()
    trainer = Trainer(tiny(), ENV, init_params=[1.0], backend="ray", ray_address=address, ray_connect_timeout=2)
    start = time.monotonic()
    with pytest.raises(
        ConnectionError,
        match=re.escape(f"no Ray cluster answers at ray_address {address!r} (")
        + r".*ray_connect_timeout 2 s\): start a cluster with `ray start --head --port=6379`",
    ):
        trainer.fit(1, progress=False)
    assert time.monotonic() - start < 2 + 1.0 and not ray.is_initialized()
    assert trainer.generation == 0
    server.close()


@pytest.mark.parametrize("value", ["garbage!!", "10.0.0.1", "ray://10.0.0.1:99999"])
def test_ray_address_variable_of_a_bad_form_is_named(monkeypatch, value):
    ray = pytest.importorskip("ray")
    monkeypatch.setenv("RAY_ADDRESS", value)
    assert not ray.is_initialized()
    trainer = Trainer(tiny(), ENV, init_params=[1.0], backend="ray")
    with pytest.raises(
        ValueError, match=re.escape(f"RAY_ADDRESS must be {RAY_FORMS}") + r".*got " + re.escape(repr(value))
    ):
        trainer.fit(1, progress=False)
    assert not ray.is_initialized() and trainer.generation == 0
