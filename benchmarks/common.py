"""What the experiments share: JSON-line output and a non-interactive matplotlib."""

import json
import os
import platform
import shlex
import sys

import matplotlib

matplotlib.use("Agg")


def command_line() -> str:
    return " ".join(shlex.quote(a) for a in [os.path.basename(sys.executable), "-m", *sys.orig_argv[2:]]) if hasattr(sys, "orig_argv") else " ".join(sys.argv)


def machine() -> dict:
    return {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()}


def emit(record: dict) -> None:
    """Print one JSON line (the benchmark's result) and flush."""
    print(json.dumps(record), flush=True)
