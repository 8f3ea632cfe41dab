"""Reading a file a user points at, with a bound on what is read: a config, a JSON-lines history,
an ``.npz`` archive. A path may name ``/dev/zero``, a FIFO or a file of gigabytes; each read is
refused past its limit, naming the file and the limit, before memory runs out."""

import io
import os
import zipfile

#: A config is a few kB of YAML; this leaves room for long inline lists (init_params).
CONFIG_BYTES = 16 * 2**20
#: One history record: BC statistics of a few thousand dimensions, several times over.
LINE_BYTES = 64 * 2**20


class TooLarge(ValueError):
    """A file (or a line of it) longer than what evoes reads of it."""


def _size(size: int) -> str:
    return f"{size / 2**20:g} MiB" if size >= 2**20 else f"{size:,} bytes"


def read_bytes(path, limit: int, what: str) -> bytes:
    """The bytes of ``path``, at most ``limit`` of them: more (a file or a device that never ends)
    is a ``TooLarge`` naming ``path``."""
    with open(path, "rb") as handle:
        blob = handle.read(limit + 1)
    if len(blob) > limit:
        raise TooLarge(f"{os.fspath(path)} is larger than the {_size(limit)} {what} may have")
    return blob


def lines(handle: io.TextIOBase, limit: int, path):
    """(number, line) of a text file, each at most ``limit`` characters: a longer one (or a file
    without newlines) is a ``TooLarge`` naming ``path`` and the line."""
    number = 0
    while True:
        line = handle.readline(limit + 1)
        if not line:
            return
        number += 1
        if len(line) > limit:
            raise TooLarge(f"{os.fspath(path)}: line {number} is longer than the {_size(limit)} a line may have")
        yield number, line


def check_archive(path, limit: int) -> None:
    """Refuse an ``.npz`` (a zip) whose members unpack to more than ``limit`` bytes in all, by
    what its directory declares (which the reader holds each member to): a compression bomb is
    refused before it is unpacked."""
    try:
        with zipfile.ZipFile(path) as archive:
            total = sum(info.file_size for info in archive.infolist())
    except (zipfile.BadZipFile, OSError):
        return  # not a zip: the caller's reader says what it is
    if total > limit:
        raise TooLarge(f"{os.fspath(path)} unpacks to {_size(total)}, more than the {_size(limit)} it may hold")
