"""Backends evaluate populations: in-process (``serial``), on worker processes (``process``) or on
Ray actors (``ray``), each block on a ``RolloutWorker`` (``rollout_worker``). The process and Ray
backends share one scheduler (``pool``) over the generation's ``ledger``; ``make_backend`` picks
one for a run, within what the env's ``ExecutionPlan`` allows."""

from evoes.util import validation
from evoes.backends.base import Backend
from evoes.backends.process import DEFAULT_WORKER_TIMEOUT, ProcessBackend
from evoes.backends.ray import RayBackend
from evoes.backends.ray_session import DEFAULT_CONNECT_TIMEOUT, check_address
from evoes.backends.serial import SerialBackend
from evoes.rollouts.messages import ExecutionPlan

NAMES = ("serial", "process", "ray")
#: A generation of fewer policy-steps than this runs in the driver's process unless a backend or
#: workers are asked for: starting worker processes (each imports torch and builds the noise
#: table, seconds apiece) would cost more than they save.
IN_PROCESS_STEPS = 20_000


def check_backend(name: str, value):
    """A backend name (one of ``NAMES``), a ``Backend`` instance or None: a ``TypeError`` or
    ``ValueError`` naming ``name`` otherwise, where the setting is read."""
    if value is not None and not isinstance(value, (str, Backend)):
        raise TypeError(
            f"{name} must be one of {', '.join(map(repr, NAMES))} or a Backend instance, "
            f"got {validation.quoted(value)} ({type(value).__name__})"
        )
    if isinstance(value, str) and value not in NAMES:
        raise ValueError(
            f"{name} must be one of {', '.join(map(repr, NAMES))} or a Backend instance, got {validation.quoted(value)}"
            f"{validation.suggestion(value, NAMES)}"
        )
    return value


def make_backend(
    backend=None,
    workers: int | None = None,
    *,
    plan: ExecutionPlan | None = None,
    ray_address: str | None = None,
    worker_timeout: float = DEFAULT_WORKER_TIMEOUT,
    ray_connect_timeout: float = DEFAULT_CONNECT_TIMEOUT,
    ray_dashboard: bool = False,
    generation_steps: int | None = None,
) -> Backend:
    """The backend a ``Trainer`` asked for: a name, or an instance passed through as it is.

    ``plan`` is the env's ``ExecutionPlan``: one that runs in the driver's process (an env
    instance) allows the serial backend only, and is its default. Without a name: ``"serial"``
    too for ``workers=0`` and, when no ``workers`` are given either, a generation of fewer than
    ``IN_PROCESS_STEPS`` policy-steps (``generation_steps``, population × episode limit, when
    known); ``"process"`` otherwise. ``workers`` is the number of processes or Ray actors (None:
    one per core or per CPU of the Ray cluster); ``ray_address`` (or ``RAY_ADDRESS``) picks a Ray
    cluster, reached within ``ray_connect_timeout`` seconds; ``ray_dashboard`` starts the
    dashboard of a local Ray.
    """
    check_backend("backend", backend)
    envs = plan.envs if plan is not None else None
    ray_address = check_address("ray_address", ray_address)
    ray_connect_timeout = validation.finite_positive("ray_connect_timeout", ray_connect_timeout)
    ray_dashboard = validation.boolean("ray_dashboard", ray_dashboard)
    if isinstance(backend, Backend):
        if workers is not None or ray_address is not None or ray_dashboard:
            raise ValueError(
                "a Backend instance is configured when made: pass workers/ray_address/ray_dashboard to it, "
                "not to the Trainer"
            )
        return backend
    if backend is not None and backend not in NAMES:
        raise ValueError(f"backend must be one of {', '.join(map(repr, NAMES))} or a Backend instance, got {backend!r}")
    if envs is not None and (backend not in (None, "serial") or workers not in (None, 0)):
        raise ValueError(
            "an env instance is evaluated in this process: pass workers=0 (backend='serial'), "
            "or an env id or factory to use worker processes or Ray"
        )
    if backend is None:
        small = workers is None and generation_steps is not None and generation_steps < IN_PROCESS_STEPS
        backend = "serial" if envs is not None or workers == 0 or small else "process"
    if backend != "ray" and (ray_address is not None or ray_dashboard):
        raise ValueError(
            f"{'ray_address' if ray_address is not None else 'ray_dashboard'} is for backend='ray', not {backend!r}"
        )
    if backend == "serial":
        if workers not in (None, 0):
            raise ValueError(f"backend='serial' evaluates in this process: workers must be 0 or None, got {workers!r}")
        return SerialBackend(envs)
    if backend == "process":
        return ProcessBackend(workers, worker_timeout=worker_timeout)
    return RayBackend(
        workers,
        address=ray_address,
        worker_timeout=worker_timeout,
        connect_timeout=ray_connect_timeout,
        dashboard=ray_dashboard,
    )


__all__ = [
    "Backend",
    "SerialBackend",
    "ProcessBackend",
    "RayBackend",
    "make_backend",
    "check_backend",
    "DEFAULT_WORKER_TIMEOUT",
    "IN_PROCESS_STEPS",
    "DEFAULT_CONNECT_TIMEOUT",
]
