"""The checkpoint container: JSON and tensors in one safetensors file, checksummed, written atomically.

Format only, as stable-baselines3's ``save_util``: what a description means is its writer's
(``evoes.checkpoint`` for a trainer, ``evoes.search.ask_tell`` for an ``AskTell``). A SHA-256 over the
description, the tensor table and the tensor bytes is checked before anything is parsed further,
the header's size and nesting are bounded, and ``torch.save`` pickles are recognised and refused.
"""

import hashlib
import json
import os
import re
import secrets
import stat
import struct

import numpy as np
import torch
from safetensors.torch import load as load_tensors
from safetensors.torch import save as save_tensors

from evoes.run import resources
from evoes.util import validation

FORMAT = "evoes-checkpoint"
TEMP_SUFFIX = ".evoes-tmp"
HEADER_LIMIT = 100 * 2**20
#: The deepest nesting of JSON arrays and objects a header or description may have (evoes writes
#: about 8); deeper ones are refused before parsing, so no reader recurses without bound.
DEPTH_LIMIT = 64
_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')
PICKLE_HINT = "only if you trust where it came from, open it with allow_pickle=True (pickles can run any code)"


class CheckpointError(ValueError):
    """A file that is not a loadable evoes checkpoint; the message names the path and the problem."""

    def __init__(self, path, problem: str):
        path = os.fspath(path)
        while problem.startswith(f"{path}: "):  # the path once, however often the problem was wrapped
            problem = problem[len(path) + 2 :]
        super().__init__(f"{path}: {problem}")
        self.path = path
        self.problem = problem


class PickleRefused(CheckpointError):
    """A checkpoint that holds pickles (or is one), opened without ``allow_pickle=True``."""


# -- the container ---------------------------------------------------------------------------------
def _digest(description: str, table: dict, *data) -> str:
    """The checksum of a file: its description, its tensor table and its data region (``data``:
    the region, or its parts in order)."""
    h = hashlib.sha256()
    h.update(description.encode())
    h.update(json.dumps(table, sort_keys=True).encode())
    for part in data:
        h.update(part)
    return h.hexdigest()


def nesting(text: str) -> int:
    """How deeply JSON ``text`` nests arrays and objects, counted in chunks without recursion
    (brackets inside strings do not count); stops counting past ``DEPTH_LIMIT``."""
    codes = np.frombuffer(_JSON_STRING.sub('""', text).encode(), dtype=np.uint8)
    depth = deepest = 0
    for start in range(0, len(codes), 2**20):
        chunk = codes[start : start + 2**20]
        step = np.isin(chunk, (ord("["), ord("{"))).astype(np.int64) - np.isin(chunk, (ord("]"), ord("}")))
        running = depth + np.cumsum(step)
        if running.size:
            deepest, depth = max(deepest, int(running.max())), int(running[-1])
        if deepest > DEPTH_LIMIT:
            break
    return deepest


def _json(text: str, what: str):
    """``json.loads`` of ``text``, refused first if it nests deeper than ``DEPTH_LIMIT``."""
    if nesting(text) > DEPTH_LIMIT:
        raise ValueError(f"its {what} nests arrays or objects more than {DEPTH_LIMIT} deep")
    return json.loads(text)


def _split(blob: bytes) -> tuple[dict, dict, bytes]:
    """(metadata, tensor table, data region) of a safetensors byte string."""
    if len(blob) < 8:
        raise ValueError("too short for a safetensors header")
    (size,) = struct.unpack("<Q", blob[:8])
    if size > len(blob) - 8:
        raise ValueError("its header is longer than the file")
    if size > HEADER_LIMIT:
        raise ValueError(f"its header is {size} bytes, more than the {HEADER_LIMIT} a checkpoint may have")
    header = _json(blob[8 : 8 + size].decode("utf-8"), "header")
    if not isinstance(header, dict):
        raise ValueError("its header is not a JSON object")
    metadata = header.pop("__metadata__", None)
    return metadata if isinstance(metadata, dict) else {}, header, blob[8 + size :]


#: safetensors' order of the data region: by dtype, in this order, then by name (its ``Dtype`` ordering, reversed).
_DTYPE_ORDER = ("U64", "I64", "F64", "F32", "U32", "I32", "BF16", "F16", "U16", "I16", "I8", "U8", "BOOL")
_DTYPES = {
    torch.uint64: "U64",
    torch.int64: "I64",
    torch.float64: "F64",
    torch.float32: "F32",
    torch.uint32: "U32",
    torch.int32: "I32",
    torch.bfloat16: "BF16",
    torch.float16: "F16",
    torch.uint16: "U16",
    torch.int16: "I16",
    torch.int8: "I8",
    torch.uint8: "U8",
    torch.bool: "BOOL",
}


def _table(tensors: dict) -> tuple[dict, list] | None:
    """The tensor table safetensors writes for ``tensors`` and their bytes in its data order, or
    ``None`` for a dtype this does not place (the container then asks safetensors itself)."""
    if any(t.dtype not in _DTYPES for t in tensors.values()):
        return None
    order = sorted(tensors, key=lambda name: (_DTYPE_ORDER.index(_DTYPES[tensors[name].dtype]), name))
    table, parts, offset = {}, [], 0
    for name in order:
        tensor = tensors[name]
        raw = tensor.reshape(-1).view(torch.uint8).numpy()
        table[name] = {
            "dtype": _DTYPES[tensor.dtype],
            "shape": list(tensor.shape),
            "data_offsets": [offset, offset + raw.nbytes],
        }
        parts.append(raw)
        offset += raw.nbytes
    return table, parts


def _pack(description: dict, tensors: dict) -> bytes:
    """The safetensors bytes of ``description`` and ``tensors``, with the checksum in its metadata:
    serialised once, the checksum computed from the tensors' own bytes in the file's order (checked
    against the header written; where it differs, the file is serialised again from the header)."""
    text = json.dumps(description)
    if nesting(text) > DEPTH_LIMIT:
        raise ValueError(
            f"cannot save it: its description nests more than {DEPTH_LIMIT} levels deep, the most a checkpoint "
            "may hold (a history record, env_kwargs or strategy state nested too deeply?)"
        )
    tensors = {name: t.detach().cpu().contiguous().clone() for name, t in tensors.items()}
    metadata = {"format": FORMAT, "description": text}
    placed = _table(tensors)
    if placed is not None:
        table, parts = placed
        metadata["sha256"] = _digest(text, table, *parts)
        blob = save_tensors(tensors, metadata=metadata)
        if _header(blob) == table:
            return blob
        del metadata["sha256"]
    _, table, data = _split(save_tensors(tensors, metadata=metadata))
    metadata["sha256"] = _digest(text, table, data)
    return save_tensors(tensors, metadata=metadata)


def _header(blob: bytes) -> dict:
    """The tensor table of a safetensors byte string (without its metadata)."""
    (size,) = struct.unpack("<Q", blob[:8])
    header = json.loads(blob[8 : 8 + size].decode("utf-8"))
    header.pop("__metadata__", None)
    return header


def _looks_pickled(head: bytes, size: int) -> bool:
    """A ``torch.save`` zip archive, or a raw pickle (protocol 2-5) whose first bytes could not be
    a safetensors header length (one longer than the file)."""
    if head[:4] == b"PK\x03\x04":
        return True
    return len(head) >= 8 and head[0] == 0x80 and 2 <= head[1] <= 5 and struct.unpack("<Q", head[:8])[0] > size - 8


def _unpack(path, blob: bytes) -> tuple[dict, dict]:
    if not blob:
        raise CheckpointError(path, "the file is empty")
    if _looks_pickled(blob[:8], len(blob)):
        raise _legacy(path)
    try:
        metadata, table, data = _split(blob)
    except (ValueError, UnicodeDecodeError) as error:
        raise CheckpointError(path, f"not an evoes checkpoint, or a truncated or corrupted one ({error})") from None
    if metadata.get("format") != FORMAT:
        raise CheckpointError(
            path, "not an evoes checkpoint (a safetensors file without evoes metadata), or a corrupted one"
        )
    text, checksum = metadata.get("description"), metadata.get("sha256")
    if not isinstance(text, str) or not isinstance(checksum, str):
        raise CheckpointError(path, "corrupted: its description or checksum is missing")
    if _digest(text, table, data) != checksum:
        raise CheckpointError(
            path, "corrupted: the checksum does not match its contents (a changed bit, a truncated or altered file)"
        )
    if nesting(text) > DEPTH_LIMIT:
        raise CheckpointError(path, f"its description nests arrays or objects more than {DEPTH_LIMIT} deep")
    try:
        description = json.loads(text)
        tensors = load_tensors(blob)
    except Exception as error:  # the checksum matched, so the writer itself was wrong (or a forger)
        raise CheckpointError(path, f"unreadable contents ({error})") from None
    if not isinstance(description, dict):
        raise CheckpointError(path, "its description is not a JSON object")
    return description, tensors


def _legacy(path) -> "CheckpointError":
    return PickleRefused(
        path,
        "a checkpoint of evoes' earlier pickled format (torch.save); opening it could run code, so it is refused. "
        f"{PICKLE_HINT[0].upper() + PICKLE_HINT[1:]}, then save it again to convert it",
    )


# -- files -----------------------------------------------------------------------------------------
def check_path(path) -> str:
    """Fail now, not after the first generation, on a checkpoint path that cannot be written."""
    return validation.writable_file("checkpoint_path", path)


def _remove_leftovers(path: str) -> None:
    """Temporary files of earlier saves to ``path`` that were killed before their rename."""
    directory, name = os.path.split(path)
    for entry in os.listdir(directory):
        if entry.startswith(f".{name}.") and entry.endswith(TEMP_SUFFIX):
            try:
                os.unlink(os.path.join(directory, entry))
            except FileNotFoundError:
                pass


def write(path, description: dict, tensors: dict) -> None:
    """Write atomically: a temporary file beside ``path`` (mode from the umask), fsync, rename."""
    path = check_path(path)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    blob = _pack(description, tensors)
    _remove_leftovers(path)
    tmp = os.path.join(os.path.dirname(path), f".{os.path.basename(path)}.{secrets.token_hex(4)}{TEMP_SUFFIX}")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(blob)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def read_container(path) -> tuple[dict, dict]:
    """The description and tensors of any evoes file (a trainer's or an ``AskTell``'s), checksum
    checked: never unpickles anything."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"a checkpoint path must be a str or os.PathLike, got {path!r}")
    if not os.path.exists(path):
        raise FileNotFoundError(f"no checkpoint at {os.fspath(path)}")
    if os.path.isdir(path):
        raise CheckpointError(path, "a directory, not a checkpoint file")
    with open(path, "rb") as handle:
        status = os.fstat(handle.fileno())
        if not stat.S_ISREG(status.st_mode):
            raise CheckpointError(path, "not a regular file (a device, a pipe or a socket): a checkpoint is a file")
        available = resources.available_memory()
        if available is not None and status.st_size > available:
            raise CheckpointError(
                path,
                f"the file is {status.st_size:,} bytes, more than the {available:,} of memory available to read it",
            )
        blob = handle.read(status.st_size)
    return _unpack(path, blob)
