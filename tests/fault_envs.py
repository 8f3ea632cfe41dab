"""An env that injects faults on demand, for the fault-recovery tests (importable by workers)."""

import os
import signal
import time

import numpy as np

from helpers import FaultyEnv

FAULTS = ("kill", "stop", "exit", "raise")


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
                if self._claim(fault):
                    self._do(fault)
        deadline = time.perf_counter() + self.spin
        while time.perf_counter() < deadline:
            pass
        obs = self.np_random.normal(size=3).astype(np.float32) + np.float32(0.1) * np.append(action, 0.0).astype(np.float32)
        return obs, float(np.sum(action) - obs[0]), False, self.t >= self.length, {}

    def _claim(self, fault: str) -> bool:
        path = os.path.join(self.triggers, fault)
        if os.path.exists(path + "-always"):
            return True
        try:
            os.rename(path, f"{path}.claimed-by-{os.getpid()}")
            return True
        except FileNotFoundError:
            return False

    @staticmethod
    def _do(fault: str) -> None:
        if fault == "raise":
            raise RuntimeError("simulator exploded")
        if fault == "exit":
            os._exit(3)
        os.kill(os.getpid(), {"kill": signal.SIGKILL, "stop": signal.SIGSTOP}[fault])
