"""The Ray session a ``RayBackend`` runs on: one already initialised, a cluster at a checked
address reached within a timeout, or a local Ray started for the run.

A local Ray that evoes starts listens on loopback only (Ray's single-machine mode, which its
Linux builds leave off: nodes then bind 127.0.0.1 instead of all interfaces), starts no dashboard
unless asked, and ends with the driver, even a driver killed by SIGKILL (``ray_watch``).
"""

import contextlib
import ipaddress
import logging
import os
import re
import secrets
import socket
import subprocess
import sys

#: Ray's own log level in the driver: its warnings and errors, not a line at every start.
QUIET = logging.WARNING

INSTALL_HINT = 'backend="ray" needs Ray, which is not installed: pip install "evoes[ray]"'
DEFAULT_CONNECT_TIMEOUT = 30.0
ADDRESS_FORMS = ("'auto' (the cluster `ray start` made on this machine), 'HOST:PORT' (a head's GCS port, e.g. "
                 "'10.0.0.1:6379') or 'ray://HOST:PORT' (Ray Client, e.g. 'ray://10.0.0.1:10001')")
START_HINT = ("start a cluster with `ray start --head --port=6379` on the head (and `ray start --address=HEAD_IP:6379` "
              "on the other nodes), or leave ray_address and RAY_ADDRESS unset for a local Ray for this run")
CLUSTER_DASHBOARD = "its dashboard is the head's (`ray start --head --include-dashboard=true`)"
MARKER_VARIABLE = "EVOES_RAY_SESSION"
SINGLE_MACHINE_VARIABLE = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
WATCH_SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "ray_watch.py")
WATCH_CLOSE_SECONDS = 15.0
HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])  # and an empty SETTINGS frame
HTTP2_SETTINGS = 4
_HOST = re.compile(r"[A-Za-z0-9]([A-Za-z0-9.\-]*[A-Za-z0-9])?")


def import_ray():
    """The ``ray`` module, or an ImportError that says which extra brings it."""
    try:
        import ray
    except ImportError as error:
        raise ImportError(INSTALL_HINT) from error
    return ray


def check_address(name: str, address) -> str | None:
    """A Ray address of a form Ray accepts (``None`` and ``"local"``: a local Ray for the run),
    refused by evoes's own words rather than by Ray's, or by a hang."""
    if address is None:
        return None
    if not isinstance(address, str):
        raise TypeError(f"{name} must be a string, {ADDRESS_FORMS}; got {address!r} ({type(address).__name__})")
    if address in ("auto", "local"):
        return address
    hostport = address.removeprefix("ray://")
    match = re.fullmatch(r"(\[[0-9A-Fa-f:.]+\]|[^\[\]:/]+):(\d{1,5})", hostport)
    if match is None or not 1 <= int(match.group(2)) <= 65535 or not _valid_host(match.group(1)):
        raise ValueError(f"{name} must be {ADDRESS_FORMS}, with a port in 1-65535; got {address!r}")
    return address


def _valid_host(host: str) -> bool:
    try:
        ipaddress.ip_address(host.strip("[]"))
        return True
    except ValueError:
        return not host.startswith("[") and _HOST.fullmatch(host) is not None and len(host) <= 253


def _host_port(address: str) -> tuple[str, int]:
    host, port = address.removeprefix("ray://").rsplit(":", 1)
    return host.strip("[]"), int(port)


def reach(name: str, address: str, timeout: float) -> None:
    """Fail within about ``timeout`` seconds, naming ``address``, unless a gRPC server (a Ray GCS
    or Ray Client server) answers there: Ray itself retries a closed port, or a port of another
    service, for minutes. Without TLS the server must answer HTTP/2's opening SETTINGS frame."""
    host, port = _host_port(address)
    try:
        with socket.create_connection((host, port), timeout=timeout) as connection:
            if os.environ.get("RAY_USE_TLS", "0") in ("", "0"):
                connection.sendall(HTTP2_PREFACE)
                header = connection.recv(9, socket.MSG_WAITALL)
                if len(header) < 9 or header[3] != HTTP2_SETTINGS:
                    raise ConnectionError("what answers there is not a gRPC server")
    except OSError as error:
        reason = "timed out" if isinstance(error, TimeoutError) else (error.strerror or str(error))
        raise ConnectionError(f"no Ray cluster answers at {name} {address!r} ({reason}; ray_connect_timeout "
                              f"{timeout:g} s): {START_HINT}") from None


class Session:
    """The process-wide Ray session the backends share: who started it, how many use it, and
    the watcher of a local Ray evoes started."""

    by_us = False
    users = 0
    watcher: subprocess.Popen | None = None

    @classmethod
    def open(cls, address: str | None, timeout: float, dashboard: bool) -> None:
        """Use the initialised session, or connect to ``address`` (else ``RAY_ADDRESS``), or
        start a local Ray."""
        ray = import_ray()
        if not ray.is_initialized():
            if address is None and os.environ.get("RAY_ADDRESS"):
                name, address = "RAY_ADDRESS", check_address("RAY_ADDRESS", os.environ["RAY_ADDRESS"])
            else:
                name = "ray_address"
            if address in (None, "local"):
                cls._start_local(ray, dashboard)
            else:
                if dashboard:
                    raise ValueError(f"ray_dashboard=True is for a local Ray that evoes starts, not the cluster at "
                                     f"{name} {address!r}: {CLUSTER_DASHBOARD}")
                cls._connect(ray, name, address, timeout)
            cls.by_us = True
        cls.users += 1

    @classmethod
    def _connect(cls, ray, name: str, address: str, timeout: float) -> None:
        if address == "auto":
            try:
                resolved = ray._private.services.canonicalize_bootstrap_address(address)
            except (ConnectionError, ValueError) as error:
                raise ConnectionError(f"{name} {address!r} finds no Ray cluster on this machine ({error}): {START_HINT}") from None
            if resolved:
                reach(name, resolved, timeout)
        else:
            reach(name, address, timeout)
        try:
            ray.init(address=address, logging_level=QUIET)
        except (ConnectionError, RuntimeError, ValueError, TimeoutError) as error:
            raise ConnectionError(f"could not connect to the Ray cluster at {name} {address!r}: {error}; {START_HINT}") from error

    @classmethod
    def _start_local(cls, ray, dashboard: bool) -> None:
        """A Ray for this machine alone, watched from before its first process starts."""
        marker = secrets.token_hex(16)
        cls.watcher = subprocess.Popen([sys.executable, "-I", WATCH_SCRIPT, str(os.getpid()), marker], stdin=subprocess.PIPE)
        try:
            with _set_environment({MARKER_VARIABLE: marker, SINGLE_MACHINE_VARIABLE: "0"}), _single_machine(ray):
                ray.init(address="local", include_dashboard=dashboard, logging_level=QUIET)
        except BaseException:
            cls._stop_watcher()
            raise

    @classmethod
    def _stop_watcher(cls) -> None:
        """Close the watcher's stdin: it ends what is left of the session, then exits."""
        if cls.watcher is None:
            return
        watcher, cls.watcher = cls.watcher, None
        watcher.stdin.close()
        try:
            watcher.wait(timeout=WATCH_CLOSE_SECONDS)
        except subprocess.TimeoutExpired:
            watcher.kill()
            watcher.wait()

    @classmethod
    def close(cls) -> None:
        """One backend is done; the last one shuts down a session that evoes opened."""
        ray = import_ray()
        cls.users -= 1
        if cls.users == 0 and cls.by_us:
            cls.by_us = False
            ray.shutdown()
            cls._stop_watcher()


@contextlib.contextmanager
def _set_environment(values: dict):
    """``values`` in this process's environment for the block, so the processes started then inherit them."""
    saved = {key: os.environ.get(key) for key in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


@contextlib.contextmanager
def _single_machine(ray):
    """Ray's own switch for a node that serves this machine only (the default on macOS and
    Windows): its address becomes the loopback one, read when ``ray.init`` starts the node."""
    constants = ray._private.ray_constants
    saved = getattr(constants, "ENABLE_RAY_CLUSTER", True)
    constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        constants.ENABLE_RAY_CLUSTER = saved

