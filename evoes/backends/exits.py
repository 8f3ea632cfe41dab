"""How a process ended, in words, and a launcher that writes it down for a Ray actor.

Ray does not pass on a dead actor's exit status (``ActorDiedError`` says only that its worker
process died), and only a parent can learn it. Run as a script (``python -I exits.py CMD...``,
Ray's ``py_executable``), this file is that parent: it starts the actor's worker process, waits
for it, writes "killed by signal SIGKILL" or "exited with code 3" into the folder
``$EVOES_EXIT_NOTES`` under the worker's pid, and ends the same way. It imports only the
standard library, so it costs a few MB, not an interpreter with torch.
"""

import os
import signal
import subprocess
import sys

NOTES_VARIABLE = "EVOES_EXIT_NOTES"


def describe_exit(returncode: int | None) -> str:
    """A process's end in words: its exit code, or the signal that killed it."""
    if returncode is None:
        return "still running"
    if returncode < 0:
        try:
            return f"killed by signal {signal.Signals(-returncode).name}"
        except ValueError:
            return f"killed by signal {-returncode}"
    return f"exited with code {returncode}"


def read_note(folder: str, pid: int) -> str | None:
    """What the launcher wrote about process ``pid`` in ``folder``, if it did."""
    try:
        with open(os.path.join(folder, str(pid))) as note:
            return note.read().strip() or None
    except OSError:
        return None


def main(command: list[str]) -> None:
    """Run ``command``, pass SIGTERM on to it, note how it ended, and end the same way."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    child = subprocess.Popen(command)
    signal.signal(signal.SIGTERM, lambda *_: child.send_signal(signal.SIGTERM))
    returncode = child.wait()
    folder = os.environ.get(NOTES_VARIABLE)
    if folder:
        try:
            os.makedirs(folder, exist_ok=True)
            with open(os.path.join(folder, f"{child.pid}.part"), "w") as note:
                note.write(describe_exit(returncode))
            os.replace(os.path.join(folder, f"{child.pid}.part"), os.path.join(folder, str(child.pid)))
        except OSError:
            pass
    if returncode < 0:
        if -returncode not in (signal.SIGKILL, signal.SIGSTOP):
            signal.signal(-returncode, signal.SIG_DFL)
        os.kill(os.getpid(), -returncode)
    sys.exit(returncode if returncode >= 0 else 1)


if __name__ == "__main__":
    main(sys.argv[1:])
