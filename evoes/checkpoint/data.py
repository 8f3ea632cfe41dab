"""Data trees in a checkpoint: JSON with tagged tensors, arrays, tuples, non-string keys and, only
if allowed, pickles; callables by their registered behaviour name."""

import cloudpickle
import numpy as np
import torch

from evoes.behaviors import get_behavior
from evoes.checkpoint.container import DEPTH_LIMIT, CheckpointError, read_container, write
from evoes.checkpoint.by_name import Unregistered, behavior_spec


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
            raise ValueError(
                f"cannot save {where}: {hint}; or save with allow_pickle=True (loading it then needs allow_pickle=True too)"
            )
        self.pickled.append(where)
        blob = np.frombuffer(cloudpickle.dumps(value), dtype=np.uint8).copy()
        return {"__pickle__": self.tensor(where, torch.from_numpy(blob))}

    def __call__(self, value, where: str, depth: int = 0):
        if depth > DEPTH_LIMIT:
            raise ValueError(
                f"cannot save {where}: it nests more than {DEPTH_LIMIT} levels deep, the most a checkpoint may hold"
            )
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
            return {
                "__array__": self.tensor(
                    where, torch.from_numpy(np.ascontiguousarray(array).reshape(array.shape).copy())
                ),
                "scalar": isinstance(value, np.generic),
            }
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
        raise CheckpointError(
            path, f"{format_name} version {description.get('version')!r}; this evoes reads version {version}"
        )
    if not isinstance(description.get("state"), dict) or _pickles(description["state"]):
        raise CheckpointError(path, "its 'state' is missing, or holds pickles")
    try:
        return description, _decode(description["state"], tensors)
    except Exception as error:
        raise CheckpointError(path, f"cannot read its state ({type(error).__name__}: {error})") from None
