"""Checkpoints as data: a JSON description plus tensors in one safetensors file, with a checksum.

Opening a checkpoint never runs code from it. Strategies, policies and behaviours are saved by
their registered names and constructor arguments (``evoes.registered``), and rebuilt from the
registries on load; the
arrays (population, Adam moments, observation statistics, a strategy's state) are tensors in the
safetensors container, the rest is JSON. A SHA-256 over the description, the tensor table and the
tensor bytes is checked before anything is rebuilt, so a flipped bit is refused, never loaded.

Objects that are not registered can be kept only with ``allow_pickle=True`` at save, and such a
file opens only with ``allow_pickle=True`` at load: pickles run code.

A checksum proves a file whole, not honest: before anything is rebuilt, the header's size and
nesting are bounded and every field is checked (``evoes.checkpoint_fields``); the optimizer's
hyperparameters are never read from the file but from the strategy, so a file stores only the
optimizer's per-parameter state.
"""

import functools
import hashlib
import json
import os
import re
import secrets
import struct

import cloudpickle
import numpy as np
import torch
from safetensors.torch import load as load_tensors
from safetensors.torch import save as save_tensors

from evoes import checkpoint_fields, run_config, validation
from evoes.registered import Unregistered, behavior_spec, build_policy, build_strategy, policy_spec, strategy_spec

FORMAT = "evoes-checkpoint"
#: The description's format of an ``AskTell`` state, in the same container.
ASK_TELL_FORMAT = "evoes-ask-tell"
VERSION = 2
TEMP_SUFFIX = ".evoes-tmp"
HEADER_LIMIT = 100 * 2**20
#: The deepest nesting of JSON arrays and objects a header or description may have (evoes writes
#: about 8); deeper ones are refused before parsing, so no reader recurses without bound.
DEPTH_LIMIT = 64
_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')
#: Fields of the description every checkpoint must carry, and their JSON types.
REQUIRED = {
    "format": str, "version": int, "evoes_version": str, "strategy": dict, "policy": dict, "behavior": dict,
    "fitness": dict, "env": dict, "seed": int, "horizon": (int, type(None)), "block_size": int, "noise": dict,
    "observation": dict, "generation": int, "history": list, "budget": (dict, type(None)), "state": dict,
    "pickled": list,
}
STATE = ("population", "optimizer", "rng", "obs_stats", "strategy_state")
#: Plain settings and counters, kept as they are under their names in ``Trainer.state_dict()``
#: (the run's settings from ``evoes.run_config``; objects and the env are described separately).
PLAIN = tuple(dict.fromkeys([*(f.metadata["saved"][0] for f in run_config.saved_fields() if not f.metadata["named"]),
                             "noise", "generation", "bc_dim"]))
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
def _digest(description: str, table: dict, data: bytes) -> str:
    h = hashlib.sha256()
    h.update(description.encode())
    h.update(json.dumps(table, sort_keys=True).encode())
    h.update(data)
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


def _pack(description: dict, tensors: dict) -> bytes:
    text = json.dumps(description)
    if nesting(text) > DEPTH_LIMIT:
        raise ValueError(f"cannot save it: its description nests more than {DEPTH_LIMIT} levels deep, the most a checkpoint "
                         "may hold (a history record, env_kwargs or strategy state nested too deeply?)")
    tensors = {name: t.detach().cpu().contiguous().clone() for name, t in tensors.items()}
    metadata = {"format": FORMAT, "description": text}
    _, table, data = _split(save_tensors(tensors, metadata=metadata))
    metadata["sha256"] = _digest(text, table, data)
    return save_tensors(tensors, metadata=metadata)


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
        raise CheckpointError(path, "not an evoes checkpoint (a safetensors file without evoes metadata), or a corrupted one")
    text, checksum = metadata.get("description"), metadata.get("sha256")
    if not isinstance(text, str) or not isinstance(checksum, str):
        raise CheckpointError(path, "corrupted: its description or checksum is missing")
    if _digest(text, table, data) != checksum:
        raise CheckpointError(path, "corrupted: the checksum does not match its contents (a changed bit, a truncated or altered file)")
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
        blob = handle.read()
    return _unpack(path, blob)


def read(path) -> tuple[dict, dict]:
    """The description and tensors of a trainer's checkpoint, checked: never unpickles anything."""
    description, tensors = read_container(path)
    if description.get("format") == ASK_TELL_FORMAT:
        raise CheckpointError(path, "the state of an evoes.AskTell, not of a trainer: open it with evoes.AskTell.load")
    if description.get("format") != FORMAT:
        raise CheckpointError(path, "not an evoes checkpoint")
    if description.get("version") != VERSION:
        raise CheckpointError(path, f"checkpoint format version {description.get('version')!r}; this evoes reads version {VERSION}")
    for field, kind in REQUIRED.items():
        if field not in description:
            raise CheckpointError(path, f"the field {field!r} is missing")
        if isinstance(description[field], bool) or not isinstance(description[field], kind):
            raise CheckpointError(path, f"the field {field!r} has the wrong type ({type(description[field]).__name__})")
    for field in STATE:
        if field not in description["state"]:
            raise CheckpointError(path, f"the field 'state.{field}' is missing")
    return description, tensors


# -- data trees: JSON with tagged tensors, tuples, non-string keys and (if allowed) pickles -----------
class _Encoder:
    def __init__(self, allow_pickle: bool):
        self.allow_pickle = allow_pickle
        self.tensors: dict[str, torch.Tensor] = {}
        self.pickled: list[str] = []

    def tensor(self, where: str, value: torch.Tensor) -> str:
        key = where if where not in self.tensors else f"{where}#{len(self.tensors)}"
        self.tensors[key] = value
        return key

    def pickle(self, where: str, value, hint: str):
        if not self.allow_pickle:
            raise ValueError(f"cannot save {where}: {hint}; or save with allow_pickle=True (loading it then needs allow_pickle=True too)")
        self.pickled.append(where)
        blob = np.frombuffer(cloudpickle.dumps(value), dtype=np.uint8).copy()
        return {"__pickle__": self.tensor(where, torch.from_numpy(blob))}

    def __call__(self, value, where: str, depth: int = 0):
        if depth > DEPTH_LIMIT:
            raise ValueError(f"cannot save {where}: it nests more than {DEPTH_LIMIT} levels deep, the most a checkpoint may hold")
        if value is None or isinstance(value, (bool, str)):
            return value
        if isinstance(value, (int, float)) and type(value) in (int, float, np.float64):
            return float(value) if isinstance(value, np.float64) else value
        if isinstance(value, torch.Tensor):
            return {"__tensor__": self.tensor(where, value)}
        if isinstance(value, (np.ndarray, np.generic)):
            array = np.asarray(value)
            if array.dtype == object:
                return self.pickle(where, value, "an array of Python objects is not data")
            return {"__array__": self.tensor(where, torch.from_numpy(np.ascontiguousarray(array).reshape(array.shape).copy())),
                    "scalar": isinstance(value, np.generic)}
        if isinstance(value, tuple):
            return {"__tuple__": [self(v, f"{where}[{i}]", depth + 1) for i, v in enumerate(value)]}
        if isinstance(value, list):
            return [self(v, f"{where}[{i}]", depth + 1) for i, v in enumerate(value)]
        if isinstance(value, dict):
            if all(isinstance(k, str) and not k.startswith("__") for k in value):
                return {k: self(v, f"{where}.{k}", depth + 1) for k, v in value.items()}
            if all(isinstance(k, (str, int, float, bool, type(None))) for k in value):
                return {"__items__": [[k, self(v, f"{where}[{k!r}]", depth + 1)] for k, v in value.items()]}
        if callable(value):
            try:
                return {"__behavior__": behavior_spec(value, "callable")["name"]}
            except Unregistered as error:
                return self.pickle(where, value, str(error))
        return self.pickle(where, value, f"a {type(value).__name__} is not data")


def _decode(value, tensors: dict):
    if isinstance(value, list):
        return [_decode(v, tensors) for v in value]
    if not isinstance(value, dict):
        return value
    if "__tensor__" in value or "__array__" in value:
        key = value.get("__tensor__", value.get("__array__"))
        if key not in tensors:
            raise ValueError(f"the tensor {key!r} is missing")
        tensor = tensors[key]
        if "__tensor__" in value:
            return tensor
        array = tensor.numpy()
        return array[()] if value.get("scalar") else array
    if "__tuple__" in value:
        return tuple(_decode(v, tensors) for v in value["__tuple__"])
    if "__items__" in value:
        return {k: _decode(v, tensors) for k, v in value["__items__"]}
    if "__behavior__" in value:
        from evoes.behaviors import get_behavior

        return get_behavior(value["__behavior__"])
    if "__pickle__" in value:
        return cloudpickle.loads(tensors[value["__pickle__"]].numpy().tobytes())
    return {k: _decode(v, tensors) for k, v in value.items()}


def _pickles(value) -> bool:
    if isinstance(value, list):
        return any(_pickles(v) for v in value)
    if isinstance(value, dict):
        return "__pickle__" in value or any(_pickles(v) for v in value.values())
    return False


def _described(role: str, obj, spec, data: _Encoder):
    """``spec(obj)`` encoded, or, if it cannot be named, the pickled object (when allowed)."""
    try:
        return data(spec(obj), role)
    except Unregistered as error:
        return {"pickled": data.pickle(role, obj, str(error))}


def _built(described: dict, build):
    return described["pickled"] if "pickled" in described else build(described)


# -- a trainer's state ------------------------------------------------------------------------------
def save(state: dict, path, *, allow_pickle: bool = False) -> None:
    """Save ``Trainer.state_dict()``: objects by registered name, arrays as tensors, the rest JSON."""
    write(path, *encode(state, allow_pickle=allow_pickle))


def encode(state: dict, *, allow_pickle: bool = False) -> tuple[dict, dict]:
    """The (description, tensors) of ``Trainer.state_dict()``; raises if it cannot be saved. Of the
    optimizer only the per-parameter state is kept: its settings are the strategy's."""
    from evoes import __version__

    allow_pickle = validation.boolean("allow_pickle", allow_pickle)
    optimizer = state["optimizer"]
    state = {**state, "optimizer": {"state": optimizer["state"],
                                    "param_groups": [{"params": group["params"]} for group in optimizer["param_groups"]]}}
    data = _Encoder(allow_pickle)
    description = {
        "format": FORMAT,
        "version": VERSION,
        "evoes_version": __version__,
        "strategy": _described("strategy", state["strategy"], strategy_spec, data),
        "policy": _described("policy", state["policy"], policy_spec, data),
        "behavior": _described("behaviour", state["behavior"], functools.partial(behavior_spec, role="behaviour"), data),
        "fitness": _described("fitness", state["fitness"], functools.partial(behavior_spec, role="fitness"), data),
        "env": {"id": state["env_id"], "kwargs": data(state["env_kwargs"], "env_kwargs")},
        "population_sigma": state["population_sigma"],
    }
    for key in PLAIN:
        description[key] = data(state[key], key)
    description["history"] = data(state["history"], "history")
    description["budget"] = data(state["budget"], "budget")
    description["state"] = {key: data(state[key], key) for key in STATE}
    description["pickled"] = list(data.pickled)
    return description, data.tensors


def load(path, *, allow_pickle: bool = False) -> dict:
    """Read a checkpoint into the form of ``Trainer.state_dict()`` (the policy as a factory of the
    spaces). Pickled parts are refused before anything is unpickled unless ``allow_pickle``; every
    field is checked before the strategy and policy are rebuilt, but the optimizer state, which
    ``check_optimizer`` checks against the rebuilt trainer."""
    allow_pickle = validation.boolean("allow_pickle", allow_pickle)
    try:
        with open(path, "rb") as handle:
            legacy = _looks_pickled(handle.read(8), os.fstat(handle.fileno()).st_size)
    except (OSError, TypeError):
        legacy = False
    if legacy:
        if not allow_pickle:
            raise _legacy(path)
        return _load_legacy(path)
    description, tensors = read(path)
    pickled = description["pickled"]
    if (pickled or _pickles(description)) and not allow_pickle:
        raise PickleRefused(path, f"it holds pickled objects ({', '.join(map(str, pickled)) or 'unlisted'}), saved with "
                                    f"allow_pickle=True; {PICKLE_HINT}")
    try:
        parts = {
            **{key: _decode(description[key], tensors) for key in ("strategy", "policy", "behavior", "fitness")},
            "env_id": description["env"].get("id"),
            "env_kwargs": _decode(description["env"].get("kwargs", {}), tensors),
            "population_sigma": description.get("population_sigma"),
            **{key: _decode(description.get(key), tensors) for key in (*PLAIN, "history", "budget")},
            **{key: _decode(description["state"][key], tensors) for key in STATE},
        }
    except CheckpointError:
        raise
    except Exception as error:
        raise CheckpointError(path, f"cannot rebuild it ({type(error).__name__}: {error})") from None
    try:
        checkpoint_fields.check_settings(parts)
        strategy = _rebuilt(parts["strategy"], build_strategy, "strategy")
    except (TypeError, ValueError) as error:
        raise CheckpointError(path, str(error)) from None
    return {
        **parts,
        "strategy": strategy,
        "policy": _built(parts["policy"], functools.partial(_policy_factory, path, parts["noise"]["size"])),
        "behavior": _built(parts["behavior"], lambda d: d["name"]),
        "fitness": _built(parts["fitness"], lambda d: d["name"]),
    }


def check_optimizer(path, state: dict, trainer) -> None:
    """The optimizer state of a loaded checkpoint, against ``trainer``'s strategy and parameters."""
    try:
        checkpoint_fields.check_optimizer(state["optimizer"], trainer.strategy, list(trainer.population.parameters()), state["generation"])
    except (TypeError, ValueError) as error:
        raise CheckpointError(path, str(error)) from None


def _rebuilt(described: dict, build, field: str):
    try:
        return _built(described, build)
    except (TypeError, ValueError, KeyError, OverflowError, MemoryError) as error:
        raise ValueError(f"the field {field!r} does not build a {field} ({type(error).__name__}: {error})") from None


def _policy_factory(path, noise_size: int, spec: dict):
    """The policy of ``spec`` as a factory of the spaces, refusing (naming ``path``) arguments that
    do not build one, or build one larger than the noise table (never so in a file evoes wrote)."""
    build = build_policy(spec)

    def policy(observation_space, action_space):
        try:
            built = build(observation_space, action_space)
        except (TypeError, ValueError, OverflowError, MemoryError) as error:
            raise CheckpointError(path, f"the field 'policy' does not build a policy ({type(error).__name__}: {error})") from None
        if built.num_params > noise_size:
            raise CheckpointError(path, f"the field 'policy' builds a policy of {built.num_params} parameters, more than the "
                                        f"{noise_size} values of the noise table ('noise.size') it was trained with")
        return built

    return policy


def _load_legacy(path) -> dict:
    """evoes' first format: ``torch.save`` of a dict with cloudpickled objects (trusted by the caller)."""
    old = torch.load(path, map_location="cpu", weights_only=False)
    loads = lambda v: cloudpickle.loads(v) if isinstance(v, bytes) else v  # noqa: E731
    strategy = loads(old["strategy"])
    return {
        "strategy": strategy, "policy": loads(old["policy"]), "behavior": loads(old["behavior"]),
        "fitness": strategy.fitness or "episode_return", "env_id": old["env_id"], "env_kwargs": old["env_kwargs"],
        "population_sigma": strategy.sigma, "seed": old["seed"], "horizon": old["horizon"], "block_size": old["block_size"],
        "noise": old["noise"], "observation": old["obs_settings"], "generation": old["generation"], "bc_dim": old["bc_dim"],
        "history": old["history"], "budget": None, "population": old["population"], "optimizer": old["optimizer"],
        "rng": old["rng"], "obs_stats": old["obs_stats"], "strategy_state": {},
    }


# -- other evoes states in the same container (``AskTell``) ------------------------------------------
def save_data(path, description: dict, tree: dict) -> None:
    """Save ``description`` (JSON) with ``tree`` (tensors, arrays, numbers, lists and dicts: data
    only, never pickles) under its ``"state"``, atomically."""
    data = _Encoder(allow_pickle=False)
    write(path, {**description, "state": data(tree, "state")}, data.tensors)


def load_data(path, format_name: str, version: int) -> tuple[dict, dict]:
    """The description and decoded ``"state"`` of a file that ``save_data`` wrote as ``format_name``."""
    description, tensors = read_container(path)
    if description.get("format") != format_name:
        raise CheckpointError(path, f"not an {format_name} file (its format is {description.get('format')!r})")
    if description.get("version") != version:
        raise CheckpointError(path, f"{format_name} version {description.get('version')!r}; this evoes reads version {version}")
    if not isinstance(description.get("state"), dict) or _pickles(description["state"]):
        raise CheckpointError(path, "its 'state' is missing, or holds pickles")
    try:
        return description, _decode(description["state"], tensors)
    except Exception as error:
        raise CheckpointError(path, f"cannot read its state ({type(error).__name__}: {error})") from None
