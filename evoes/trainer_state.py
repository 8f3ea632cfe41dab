"""A trainer's state: what a generation changes, a state checked against a trainer, and a
checkpoint made a trainer again."""

import os

import numpy as np
import torch

from evoes import checkpoint, run_config, validation
from evoes.checkpoint import fields
from evoes.errors import InsufficientMemoryError


def load(cls, path, env, allow_pickle, overrides: dict):
    """``cls.load``: the trainer a checkpoint describes, built as its constructor would (the saved
    settings, then ``overrides``) but from the file's state instead of a starting population;
    every field is checked first, the optimizer state against the rebuilt trainer."""
    allow_pickle = validation.boolean("allow_pickle", allow_pickle)
    state = checkpoint.load(path, allow_pickle=allow_pickle)
    env = env if env is not None else state["env_id"]
    if env is None:
        raise ValueError(f"{os.fspath(path)} was trained on an env without an id: pass env= to Trainer.load")
    if "env_kwargs" not in overrides:
        try:
            fields.check_env_paths(env if isinstance(env, str) else None, state["env_kwargs"])
        except ValueError as error:
            raise checkpoint.CheckpointError(path, f"{error}; if you trust the file, pass the kwargs yourself "
                                                   "(Trainer.load(..., env_kwargs={...}))") from None
    settings = {**run_config.restored(state), **overrides}
    config, execution = run_config.split(settings, "Trainer.load")  # the file's values are checked: an error is the overrides'
    trainer = cls.__new__(cls)
    try:
        trainer._build(state["strategy"], env, config, execution, restoring=True)
    except checkpoint.CheckpointError:
        raise
    except InsufficientMemoryError as error:  # the machine's limit, named by the fields that size the run
        raise InsufficientMemoryError(
            f"{os.fspath(path)}: the run it describes does not fit in memory (its fields 'noise.size' {state['noise']['size']:,}, "
            f"'block_size' {state['block_size']:,}, 'strategy' population_size {state['strategy'].population_size:,}"
            f"{', with ' + _given(overrides) if overrides else ''}): {error}") from None
    except (TypeError, ValueError, OSError) as error:  # env kwargs reach the env unchecked: a bad type is the file's too
        given = f" with {_given(overrides)}" if overrides else ""
        raise checkpoint.CheckpointError(path, f"cannot build the trainer it describes (env {state['env_id']!r}, its field "
                                               f"'env.kwargs' {validation.quoted(state['env_kwargs'])}){given}: {error}") from None
    checkpoint.check_optimizer(path, state, trainer)
    try:
        trainer.load_state_dict(state)
    except (ValueError, KeyError, TypeError, RuntimeError) as error:
        raise checkpoint.CheckpointError(path, f"does not fit the trainer it describes ({error})") from None
    return trainer


def _given(overrides: dict) -> str:
    return ", ".join(f"{k}={validation.quoted(v)}" for k, v in overrides.items())


def check(trainer, state: dict) -> None:
    """Refuse a ``state_dict`` whose population or observation statistics do not fit ``trainer``."""
    current = trainer.population.state_dict()
    if set(state["population"]) != set(current):
        raise ValueError(f"population state has {sorted(state['population'])}, this population {sorted(current)}")
    for key, value in state["population"].items():
        if not isinstance(value, torch.Tensor) or value.shape != current[key].shape:
            shape = tuple(value.shape) if isinstance(value, torch.Tensor) else type(value).__name__
            raise ValueError(f"population {key} has shape {shape}, the policy's {trainer.policy.num_params} parameters "
                             f"need {tuple(current[key].shape)}")
        if not torch.isfinite(value).all():
            raise ValueError(f"population {key} is not finite")
    obs = state["obs_stats"]
    if np.shape(obs["mean"]) != trainer.obs_stats.shape or np.shape(obs["var"]) != trainer.obs_stats.shape:
        raise ValueError(f"observation statistics have shape {np.shape(obs['mean'])}, observations {trainer.obs_stats.shape}")


def run_state(trainer) -> dict:
    """What a generation changes: the RNG, population, optimizer, observation statistics,
    strategy state and BC size (part of ``state_dict``)."""
    return {
        "population": trainer.population.state_dict(),
        "optimizer": trainer.optimizer.state_dict(),
        "rng": trainer.rng.bit_generator.state,
        "obs_stats": trainer.obs_stats.state_dict(),
        "strategy_state": trainer.strategy.state_dict(),
        "bc_dim": trainer._bc_dim,
    }


def load_run_state(trainer, state: dict) -> None:
    """The inverse of ``run_state``; the optimizer keeps its settings (the strategy's) and takes
    only the per-parameter state."""
    trainer.population.load_state_dict(state["population"])
    optimizer = trainer.optimizer
    optimizer.load_state_dict({"state": state["optimizer"]["state"], "param_groups": optimizer.state_dict()["param_groups"]})
    trainer.rng.bit_generator.state = state["rng"]
    trainer.obs_stats.load_state_dict(state["obs_stats"])
    trainer.strategy.load_state_dict(state.get("strategy_state") or {})
    trainer._bc_dim = state["bc_dim"]
