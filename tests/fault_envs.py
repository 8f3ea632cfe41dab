"""An env that injects faults on demand, for the fault-recovery tests (importable by workers)."""

import os
import signal
import time

import numpy as np

from helpers import FaultyEnv

FAULTS = ("kill", "stop", "exit", "raise")
START_FAULTS = ("start-kill", "start-exit")


def claim(triggers: str, fault: str) -> bool:
    """Whether this process takes on ``fault``: a file ``NAME-always`` in ``triggers`` says every
    time; a file ``NAME`` (or ``NAME#1``, ``NAME#2``... one claim each) is renamed away by the
    first process to claim it."""
    if os.path.exists(os.path.join(triggers, fault + "-always")):
        return True
    for name in sorted(os.listdir(triggers)):
        if (name == fault or name.startswith(fault + "#")) and ".claimed-by-" not in name:
            try:
                os.rename(os.path.join(triggers, name), os.path.join(triggers, f"{name}.claimed-by-{os.getpid()}"))
                return True
            except FileNotFoundError:
                continue
    return False


def do(fault: str) -> None:
    """Do ``fault`` to this process (``start-`` faults as their plain kind)."""
    fault = fault.removeprefix("start-")
    if fault == "raise":
        raise RuntimeError("simulator exploded")
    if fault == "exit":
        os._exit(3)
    os.kill(os.getpid(), {"kill": signal.SIGKILL, "stop": signal.SIGSTOP}[fault])


class TriggeredFaultEnv(FaultyEnv):
    """A short continuous-control episode whose dynamics depend only on the seed and the actions.

    At step ``fault_step`` the env looks in the folder ``triggers`` for a file named after a fault
    and does it to its own process: ``kill`` (SIGKILL), ``stop`` (SIGSTOP: a hung worker),
    ``exit`` (exit code 3), or ``raise`` (a deterministic env error). The first env to rename the
    file away claims that one fault; a file ``NAME-always`` makes every env fault while it exists.
    ``spin`` seconds of busy work per step make episodes long.
    """

    def __init__(self, triggers, fault_step=3, length=10, spin=0.0):
        super().__init__(fault=None, fault_step=fault_step)
        self.triggers, self.length, self.spin = triggers, length, spin

    def step(self, action):
        self.t += 1
        if self.t == self.fault_step:
            for fault in FAULTS:
                if claim(self.triggers, fault):
                    do(fault)
        deadline = time.perf_counter() + self.spin
        while time.perf_counter() < deadline:
            pass
        obs = self.np_random.normal(size=3).astype(np.float32) + np.float32(0.1) * np.append(action, 0.0).astype(
            np.float32
        )
        return obs, float(np.sum(action) - obs[0]), False, self.t >= self.length, {}


class StartFaultFactory:
    """Makes ``TriggeredFaultEnv(triggers, **kwargs)``. A process that unpickles it (a worker, while
    it starts) first claims a start fault from ``triggers``: ``start-kill`` (SIGKILL) or
    ``start-exit`` (exit code 3), so the first k starts of workers can be made to fail."""

    def __init__(self, triggers, **kwargs):
        self.triggers, self.kwargs = str(triggers), kwargs

    def __call__(self):
        return TriggeredFaultEnv(self.triggers, **self.kwargs)

    def __reduce__(self):
        return _unpickled_while_starting, (self.triggers, self.kwargs)


def _unpickled_while_starting(triggers, kwargs):
    for fault in START_FAULTS:
        if claim(triggers, fault):
            do(fault)
    return StartFaultFactory(triggers, **kwargs)
