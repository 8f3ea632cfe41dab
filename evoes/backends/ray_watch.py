"""Ends the processes of a local Ray that evoes started, when the driver dies or closes it.

Ray ties the processes the driver starts (GCS, raylet, dashboard) to the driver, but the agents
the raylet starts (``ray::DashboardAgent``, ``ray::RuntimeEnvAgent``) outlive a driver killed by
SIGKILL. Run as a script (``python -I ray_watch.py DRIVER_PID MARKER``, standard library only,
Linux's /proc), this watcher keeps a list of the session's processes: those whose environment
holds ``MARKER`` (set while Ray started, so everything Ray starts inherits it) and their
descendants (the agents rewrite their environment with their title). When its driver is gone,
or its stdin closes (the driver is done with Ray), it SIGKILLs every one still running.
"""

import os
import select
import signal
import sys
import time

POLL_SECONDS = 0.5
SWEEP_SECONDS = 10.0


def _stat(pid: int) -> tuple[int, int] | None:
    """(parent pid, start time) of a live process, or None if it is gone or a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            fields = stat.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return None if fields[0] in "ZX" else (int(fields[1]), int(fields[19]))


def _marked(pid: int, marker: bytes) -> bool:
    try:
        with open(f"/proc/{pid}/environ", "rb") as environ:
            return marker in environ.read()
    except OSError:
        return False


def session(marker: bytes, known: dict[int, int], exclude: set[int], others: dict[int, int]) -> dict[int, int]:
    """The session's live processes (pid: start time): the marked ones, those already known
    (unless their pid now names another process), and the descendants of all of them.
    ``others`` remembers the processes found unmarked, whose environment is read only once;
    not the children of the driver (``exclude``), which may not have run exec with theirs yet."""
    table = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and int(entry) not in exclude:
            stat = _stat(int(entry))
            if stat is not None:
                table[int(entry)] = stat
    found = {}
    for pid, (parent, start) in table.items():
        if known.get(pid) == start or (others.get(pid) != start and _marked(pid, marker)):
            found[pid] = start
        elif parent not in exclude:
            others[pid] = start
    grew = True
    while grew:
        children = {pid: start for pid, (parent, start) in table.items() if parent in found and pid not in found}
        found.update(children)
        grew = bool(children)
    return found


def sweep(marker: bytes, known: dict[int, int], exclude: set[int], others: dict[int, int]) -> None:
    """SIGKILL the session's processes until none is left (or ``SWEEP_SECONDS`` have passed)."""
    deadline = time.monotonic() + SWEEP_SECONDS
    while time.monotonic() < deadline:
        known = session(marker, known, exclude, others)
        if not known:
            return
        for pid in known:
            try:
                os.kill(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        time.sleep(0.1)


def main(driver: int, marker: bytes) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the driver's; we end when it does
    exclude = {os.getpid(), driver}
    known: dict[int, int] = {}
    others: dict[int, int] = {}
    while os.getppid() == driver:
        readable, _, _ = select.select([sys.stdin], [], [], POLL_SECONDS)
        if readable and not os.read(sys.stdin.fileno(), 1024):
            break
        known = session(marker, known, exclude, others)
    sweep(marker, known, exclude, others)


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2].encode())
