"""What the experiments share: JSON-line output and a non-interactive matplotlib backend."""

import json
import os
import platform
import shlex
import sys

# Agg unless the user chose a backend; set before any figure is drawn, without importing matplotlib, which
# the throughput and scaling runs do not need (the lent device's wheelhouse leaves it out).
os.environ.setdefault("MPLBACKEND", "Agg")


def command_line() -> str:
    return (
        " ".join(shlex.quote(a) for a in [os.path.basename(sys.executable), "-m", *sys.orig_argv[2:]])
        if hasattr(sys, "orig_argv")
        else " ".join(sys.argv)
    )


def machine() -> dict:
    return {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()}


def emit(record: dict) -> None:
    """Print one JSON line (the benchmark's result) and flush."""
    print(json.dumps(record), flush=True)
