"""The Ray session a ``RayBackend`` runs on: one already initialised, a cluster at a checked
address reached within a timeout, or a local Ray started for the run.

A local Ray that evoes starts listens on loopback only (Ray's single-machine mode, which its
Linux builds leave off: nodes then bind 127.0.0.1 instead of all interfaces), starts no dashboard
unless asked, and ends with the driver, even a driver killed by SIGKILL (``ray_watch``).
"""

import contextlib
import ctypes
import ipaddress
import json
import logging
import os
import re
import secrets
import subprocess
import sys
import threading
import time

#: Ray's own log level in the driver: its warnings and errors, not a line at every start.
QUIET = logging.WARNING

INSTALL_HINT = 'backend="ray" needs Ray, which is not installed: pip install "evoes[ray]"'
DEFAULT_CONNECT_TIMEOUT = 30.0
ADDRESS_FORMS = (
    "'auto' (the cluster `ray start` made on this machine), 'HOST:PORT' (a head's GCS port, e.g. "
    "'10.0.0.1:6379') or 'ray://HOST:PORT' (Ray Client, e.g. 'ray://10.0.0.1:10001')"
)
START_HINT = (
    "start a cluster with `ray start --head --port=6379` on the head (and `ray start --address=HEAD_IP:6379` "
    "on the other nodes), or leave ray_address and RAY_ADDRESS unset for a local Ray for this run"
)
CLUSTER_DASHBOARD = "its dashboard is the head's (`ray start --head --include-dashboard=true`)"
MARKER_VARIABLE = "EVOES_RAY_SESSION"
SINGLE_MACHINE_VARIABLE = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
WATCH_SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "ray_watch.py")
WATCH_CLOSE_SECONDS = 15.0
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


def reach(name: str, address: str, timeout: float, seconds: float | None = None) -> None:
    """Fail within ``seconds`` (by default ``timeout``, the ``ray_connect_timeout`` named),
    naming ``address``, unless what answers there is a Ray GCS (it gives its cluster id) or, at
    ``ray://``, a Ray Client server (it answers a PING). Ray itself retries a closed port, or a
    port of another service, for minutes; any gRPC server speaks HTTP/2, so only a question of
    Ray's own tells a Ray cluster from another service. The channel is Ray's (its TLS and token
    settings); a GCS that refuses the token is let through, for ``ray.init`` to say why."""
    import grpc
    from ray.exceptions import AuthenticationError

    host, port = _host_port(address)
    target = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
    client, seconds = address.startswith("ray://"), timeout if seconds is None else max(seconds, 0.0)
    try:
        try:
            reason = _asked(target, client, seconds, token=True)
        except AuthenticationError:  # token authentication is on and this machine has no token: ask without one
            reason = _asked(target, client, seconds, token=False)
    except grpc.RpcError as error:
        code = error.code()
        if code == grpc.StatusCode.UNAUTHENTICATED:
            return
        if code == grpc.StatusCode.DEADLINE_EXCEEDED:
            reason = "timed out"
        elif code == grpc.StatusCode.UNIMPLEMENTED:
            reason = f"a gRPC server answers, but not as a {_kind(address)} ({_shorten(error.details())})"
        else:
            reason = f"{code.name}: {_shorten(error.details())}"
    if reason is not None:
        raise ConnectionError(
            f"no Ray cluster answers at {name} {address!r} ({reason}; ray_connect_timeout {timeout:g} s): {START_HINT}"
        )


def _asked(target: str, client: bool, seconds: float, token: bool) -> str | None:
    """``_not_ray`` over a channel to ``target`` as Ray makes one (TLS where ``RAY_USE_TLS``
    says, its token where ``token``) or, without ``token``, the same channel without the token."""
    import grpc
    from ray._private.grpc_utils import init_grpc_channel

    if token:
        channel = init_grpc_channel(target)
    elif os.environ.get("RAY_USE_TLS", "0").lower() in ("1", "true"):
        from ray._common.tls_utils import load_certs_from_env

        chain, key, ca = load_certs_from_env()
        channel = grpc.secure_channel(
            target, grpc.ssl_channel_credentials(root_certificates=ca, private_key=key, certificate_chain=chain)
        )
    else:
        channel = grpc.insecure_channel(target)
    try:
        return _not_ray(channel, client, seconds)
    finally:
        channel.close()


def _not_ray(channel, client: bool, timeout: float) -> str | None:
    """Why the server behind ``channel`` is not a Ray GCS (or, ``client``, a Ray Client server),
    or ``None`` if it is; an ``RpcError`` where it does not answer the question."""
    if client:
        from ray.core.generated import ray_client_pb2, ray_client_pb2_grpc

        ping = ray_client_pb2.ClusterInfoRequest(type=ray_client_pb2.ClusterInfoType.PING)
        reply = ray_client_pb2_grpc.RayletDriverStub(channel).ClusterInfo(ping, timeout=timeout)
        try:
            answer = json.loads(reply.json)
        except ValueError:
            answer = None
        return (
            None
            if isinstance(answer, dict)
            else f"its answer to a PING is {_shorten(reply.json)!r}, not a Ray Client server's"
        )
    from ray.core.generated import gcs_service_pb2, gcs_service_pb2_grpc

    reply = gcs_service_pb2_grpc.NodeInfoGcsServiceStub(channel).GetClusterId(
        gcs_service_pb2.GetClusterIdRequest(), timeout=timeout
    )
    if reply.status.code != 0 or not reply.cluster_id:
        return f"it gives no cluster id (status {reply.status.code}: {_shorten(reply.status.message)})"
    return None


def _kind(address: str) -> str:
    return "Ray Client server" if address.startswith("ray://") else "Ray GCS"


def _shorten(text, limit: int = 200) -> str:
    text = str(text)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class ConnectAbandoned(BaseException):
    """Raised inside a ``ray.init`` that ran past ``ray_connect_timeout``, to end it (a
    ``BaseException``, so Ray's own ``except Exception`` does not swallow it)."""


class Attempt(threading.Thread):
    """``connect()`` in a thread of its own, so that the driver waits for it at most until a
    deadline: past it the attempt is abandoned, ended by ``ConnectAbandoned`` as soon as it runs
    Python code again (Ray's connect loops do between their calls into its core), and whatever it
    set up is shut down with ``disconnect()``."""

    def __init__(self, connect, disconnect):
        super().__init__(name="evoes-ray-connect", daemon=True)
        self.connect, self.disconnect = connect, disconnect
        self.lock = threading.Lock()
        self.finished = threading.Event()
        self.abandoned = False
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            try:
                self.connect()
            except Exception as error:
                self.error = error
            with self.lock:
                self.finished.set()
                abandoned = self.abandoned
            if abandoned:
                self._disconnect()
        except ConnectAbandoned:
            self.finished.set()
            self._disconnect()

    def _disconnect(self) -> None:
        try:
            self.disconnect()
        except Exception:
            pass

    def wait(self, seconds: float) -> bool:
        """Whether the attempt finished within ``seconds``; if not (or if the wait is interrupted,
        by Ctrl-C say), it is abandoned and ended."""
        try:
            finished = self.finished.wait(max(seconds, 0.0))
        except BaseException:
            self._abandon()
            raise
        return finished or not self._abandon()

    def _abandon(self) -> bool:
        """Abandon the attempt unless it has finished; whether it was abandoned."""
        with self.lock:
            if self.finished.is_set():
                return False
            self.abandoned = True
            ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self.ident), ctypes.py_object(ConnectAbandoned))
        return True


def _quiet_thread_warning(record: logging.LogRecord) -> bool:
    """Drop Ray's warning that ``ray.init`` outside the main thread sets no SIGTERM handler: the
    driver's main thread sets it (``Session._connect``)."""
    return "SIGTERM handler is not set" not in record.getMessage()


class Session:
    """The process-wide Ray session the backends share: who started it, how many use it, and
    the watcher of a local Ray evoes started."""

    by_us = False
    users = 0
    watcher: subprocess.Popen | None = None
    abandoned: Attempt | None = None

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
                    raise ValueError(
                        f"ray_dashboard=True is for a local Ray that evoes starts, not the cluster at "
                        f"{name} {address!r}: {CLUSTER_DASHBOARD}"
                    )
                cls._connect(ray, name, address, timeout)
            cls.by_us = True
        cls.users += 1

    @classmethod
    def _connect(cls, ray, name: str, address: str, timeout: float) -> None:
        """Probe ``address``, then ``ray.init`` it: both within ``timeout`` seconds, the
        ``ray.init`` in an ``Attempt`` that is ended if it runs past them."""
        deadline = time.monotonic() + timeout
        cls._wait_for_abandoned(name, address, timeout, deadline)
        if address == "auto":
            try:
                resolved = ray._private.services.canonicalize_bootstrap_address(address)
            except (ConnectionError, ValueError) as error:
                raise ConnectionError(
                    f"{name} {address!r} finds no Ray cluster on this machine ({error}): {START_HINT}"
                ) from None
            if resolved:
                reach(name, resolved, timeout, deadline - time.monotonic())
        else:
            reach(name, address, timeout, deadline - time.monotonic())
        if threading.current_thread() is threading.main_thread():
            ray._private.utils.set_sigterm_handler(lambda signum, frame: sys.exit(signum))  # what ray.init sets there
        worker_log = logging.getLogger("ray._private.worker")
        worker_log.addFilter(_quiet_thread_warning)
        attempt = Attempt(lambda: ray.init(address=address, logging_level=QUIET), ray.shutdown)
        try:
            attempt.start()
            finished = attempt.wait(deadline - time.monotonic())
        finally:
            worker_log.removeFilter(_quiet_thread_warning)
        if not finished:
            cls.abandoned = attempt
            raise ConnectionError(
                f"could not connect to the Ray cluster at {name} {address!r}: ray.init did not finish within "
                f"ray_connect_timeout {timeout:g} s; the attempt is abandoned, ended and undone as soon as "
                f"Ray's call returns; {START_HINT}"
            )
        error = attempt.error
        if isinstance(error, (ConnectionError, RuntimeError, ValueError, TimeoutError)):
            raise ConnectionError(
                f"could not connect to the Ray cluster at {name} {address!r}: {error}; {START_HINT}"
            ) from error
        if error is not None:
            raise error

    @classmethod
    def _wait_for_abandoned(cls, name: str, address: str, timeout: float, deadline: float) -> None:
        """Let an attempt abandoned by an earlier connect end (it is being ended) before another starts."""
        if cls.abandoned is None:
            return
        cls.abandoned.join(max(deadline - time.monotonic(), 0.0))
        if cls.abandoned.is_alive():
            raise ConnectionError(
                f"could not connect to the Ray cluster at {name} {address!r}: an earlier ray.init that ran past "
                f"its ray_connect_timeout has not ended yet (within ray_connect_timeout {timeout:g} s); try again"
            )
        cls.abandoned = None

    @classmethod
    def _start_local(cls, ray, dashboard: bool) -> None:
        """A Ray for this machine alone, watched from before its first process starts."""
        marker = secrets.token_hex(16)
        cls.watcher = subprocess.Popen(
            [sys.executable, "-I", WATCH_SCRIPT, str(os.getpid()), marker], stdin=subprocess.PIPE
        )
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
