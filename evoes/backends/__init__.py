"""Backends evaluate populations: in-process, or on worker processes."""

from evoes.backends.base import Backend
from evoes.backends.process import ProcessBackend
from evoes.backends.serial import SerialBackend

__all__ = ["Backend", "SerialBackend", "ProcessBackend"]
