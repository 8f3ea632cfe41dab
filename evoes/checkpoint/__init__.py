"""A trainer's checkpoint: what ``Trainer.state_dict()`` becomes on disk, and back, never running code.

Strategies, policies and behaviours are saved by their registered names and constructor arguments
(``evoes.checkpoint.by_name``) and rebuilt from the registries on load; the run's settings are those that
``evoes.run.run_config`` declares saved; arrays (population, Adam moments, observation statistics, a
strategy's state) are tensors. The file is ``evoes.checkpoint.container`` (safetensors, checksum,
atomic write) holding an ``evoes.checkpoint.data`` tree. Objects that are not registered can be
kept only with ``allow_pickle=True`` at save, and such a file opens only with ``allow_pickle=True``.

A checksum proves a file whole, not honest: every field is checked before anything is rebuilt
(``evoes.checkpoint.fields``); the optimizer's hyperparameters are never read from the file but
from the strategy, so a file stores only the optimizer's per-parameter state.
"""

import functools
import os

import cloudpickle
import torch

from evoes.run import run_config
from evoes.util import validation
from evoes.version import __version__
from evoes.checkpoint import fields
from evoes.checkpoint.container import (  # noqa: F401 (the container's names, as evoes.checkpoint has always had them)
    DEPTH_LIMIT,
    FORMAT,
    HEADER_LIMIT,
    PICKLE_HINT,
    TEMP_SUFFIX,
    CheckpointError,
    PickleRefused,
    _digest,
    _legacy,
    _looks_pickled,
    _split,
    check_path,
    nesting,
    read_container,
    write,
)
from evoes.checkpoint.data import _decode, _described, _built, _Encoder, _pickles, load_data, save_data  # noqa: F401
from evoes.checkpoint.by_name import behavior_spec, build_policy, build_strategy, policy_spec, strategy_spec

#: The description's format of an ``AskTell`` state, in the same container.
ASK_TELL_FORMAT = "evoes-ask-tell"
VERSION = 2
#: Fields of the description every checkpoint must carry, and their JSON types.
REQUIRED = {
    "format": str,
    "version": int,
    "evoes_version": str,
    "strategy": dict,
    "policy": dict,
    "behavior": dict,
    "fitness": dict,
    "env": dict,
    "seed": int,
    "horizon": (int, type(None)),
    "block_size": int,
    "noise": dict,
    "observation": dict,
    "generation": int,
    "history": list,
    "budget": (dict, type(None)),
    "state": dict,
    "pickled": list,
}
STATE = ("population", "optimizer", "rng", "obs_stats", "strategy_state")
#: Plain settings and counters, kept as they are under their names in ``Trainer.state_dict()``
#: (the run's settings from ``evoes.run.run_config``; objects and the env are described separately).
PLAIN = tuple(
    dict.fromkeys(
        [
            *(f.metadata["saved"][0] for f in run_config.saved_fields() if not f.metadata["named"]),
            "noise",
            "generation",
            "bc_dim",
        ]
    )
)


def read(path) -> tuple[dict, dict]:
    """The description and tensors of a trainer's checkpoint, checked: never unpickles anything."""
    description, tensors = read_container(path)
    if description.get("format") == ASK_TELL_FORMAT:
        raise CheckpointError(path, "the state of an evoes.AskTell, not of a trainer: open it with evoes.AskTell.load")
    if description.get("format") != FORMAT:
        raise CheckpointError(path, "not an evoes checkpoint")
    if description.get("version") != VERSION:
        raise CheckpointError(
            path, f"checkpoint format version {description.get('version')!r}; this evoes reads version {VERSION}"
        )
    for field, kind in REQUIRED.items():
        if field not in description:
            raise CheckpointError(path, f"the field {field!r} is missing")
        if isinstance(description[field], bool) or not isinstance(description[field], kind):
            raise CheckpointError(path, f"the field {field!r} has the wrong type ({type(description[field]).__name__})")
    for field in STATE:
        if field not in description["state"]:
            raise CheckpointError(path, f"the field 'state.{field}' is missing")
    return description, tensors


# -- a trainer's state ------------------------------------------------------------------------------
def save(state: dict, path, *, allow_pickle: bool = False) -> None:
    """Save ``Trainer.state_dict()``: objects by registered name, arrays as tensors, the rest JSON."""
    write(path, *encode(state, allow_pickle=allow_pickle))


def encode(state: dict, *, allow_pickle: bool = False) -> tuple[dict, dict]:
    """The (description, tensors) of ``Trainer.state_dict()``; raises if it cannot be saved. Of the
    optimizer only the per-parameter state is kept: its settings are the strategy's."""
    allow_pickle = validation.boolean("allow_pickle", allow_pickle)
    optimizer = state["optimizer"]
    state = {
        **state,
        "optimizer": {
            "state": optimizer["state"],
            "param_groups": [{"params": group["params"]} for group in optimizer["param_groups"]],
        },
    }
    data = _Encoder(allow_pickle)
    description = {
        "format": FORMAT,
        "version": VERSION,
        "evoes_version": __version__,
        "strategy": _described("strategy", state["strategy"], strategy_spec, data),
        "policy": _described("policy", state["policy"], policy_spec, data),
        "behavior": _described(
            "behaviour", state["behavior"], functools.partial(behavior_spec, role="behaviour"), data
        ),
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
        raise PickleRefused(
            path,
            f"it holds pickled objects ({', '.join(map(str, pickled)) or 'unlisted'}), saved with "
            f"allow_pickle=True; {PICKLE_HINT}",
        )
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
        fields.check_settings(parts)
        strategy = rebuilt(parts["strategy"], build_strategy, "strategy")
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
        fields.check_optimizer(
            state["optimizer"], trainer.strategy, list(trainer.population.parameters()), state["generation"]
        )
    except (TypeError, ValueError) as error:
        raise CheckpointError(path, str(error)) from None


def rebuilt(described: dict, build, field: str):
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
            raise CheckpointError(
                path, f"the field 'policy' does not build a policy ({type(error).__name__}: {error})"
            ) from None
        if built.num_params > noise_size:
            raise CheckpointError(
                path,
                f"the field 'policy' builds a policy of {built.num_params} parameters, more than the "
                f"{noise_size} values of the noise table ('noise.size') it was trained with",
            )
        return built

    return policy


def _load_legacy(path) -> dict:
    """evoes' first format: ``torch.save`` of a dict with cloudpickled objects (trusted by the caller)."""
    old = torch.load(path, map_location="cpu", weights_only=False)
    loads = lambda v: cloudpickle.loads(v) if isinstance(v, bytes) else v  # noqa: E731
    strategy = loads(old["strategy"])
    return {
        "strategy": strategy,
        "policy": loads(old["policy"]),
        "behavior": loads(old["behavior"]),
        "fitness": strategy.fitness or "episode_return",
        "env_id": old["env_id"],
        "env_kwargs": old["env_kwargs"],
        "population_sigma": strategy.sigma,
        "seed": old["seed"],
        "horizon": old["horizon"],
        "block_size": old["block_size"],
        "noise": old["noise"],
        "observation": old["obs_settings"],
        "deterministic_resets": False,
        "generation": old["generation"],
        "bc_dim": old["bc_dim"],
        "history": old["history"],
        "budget": None,
        "population": old["population"],
        "optimizer": old["optimizer"],
        "rng": old["rng"],
        "obs_stats": old["obs_stats"],
        "strategy_state": {},
    }
