"""What each field of a loaded checkpoint may hold, checked before anything is rebuilt from it.

A checkpoint's checksum proves only that the file is whole, not that its writer was evoes: a
description edited and re-checksummed must not change a run silently. Every value is checked here
against the form ``Trainer.state_dict`` gives it (type, shape, dtype, range, finiteness) and
against the invariants of a run (one optimizer step and one history record per generation). A
failed check raises ``TypeError`` or ``ValueError`` whose message starts with "the field 'NAME'",
which ``evoes.checkpoint`` reports with the file's path.
"""

import math
import numbers

import numpy as np
import torch

from evoes import run_config, validation
from evoes.budget import LIMITS, Budget

#: Optimizer state entries that are running averages of squares: never negative.
SQUARES = ("exp_avg_sq", "max_exp_avg_sq")
RNG_KEYS = {"bit_generator", "state", "has_uint32", "uinteger"}
BUDGET_KEYS = {f for f in Budget.__dataclass_fields__ if not f.startswith("_")}


def _field(name: str) -> str:
    return f"the field {name!r}"


def _check(check, name: str, value, *args, **kwargs):
    """``check`` from ``evoes.validation``, its message naming the field."""
    return check(_field(name), value, *args, **kwargs)


def _kind(name: str, value, kind, what: str):
    if isinstance(value, bool) or not isinstance(value, kind):
        raise TypeError(f"{_field(name)} must be {what}, got {type(value).__name__}")
    return value


def _keys(name: str, value: dict, keys: set) -> None:
    _kind(name, value, dict, "a mapping")
    if set(value) != keys:
        raise ValueError(f"{_field(name)} must have the keys {sorted(keys)}, got {sorted(map(str, value))}")


def _tensor(name: str, value, *, dtype=None, ndim=None) -> torch.Tensor:
    """A tensor (or a numpy array, as tensors) of ``dtype`` and ``ndim``, all finite."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise TypeError(f"{_field(name)} must hold numbers, got {value.dtype} values")
        value = torch.from_numpy(value)
    _kind(name, value, torch.Tensor, "an array")
    if dtype is not None and value.dtype != dtype:
        raise TypeError(f"{_field(name)} must be {dtype}, got {value.dtype}")
    if ndim is not None and value.dim() not in ndim:
        raise ValueError(f"{_field(name)} must have {' or '.join(map(str, ndim))} dimensions, got shape {tuple(value.shape)}")
    if value.is_floating_point() and not torch.isfinite(value).all():
        raise ValueError(f"{_field(name)} holds non-finite values")
    return value


def _leaves(value, name: str):
    """(name, value) of each number, array and tensor in a tree of lists and dicts, without recursion."""
    stack = [(name, value)]
    while stack:
        where, node = stack.pop()
        if isinstance(node, dict):
            stack.extend((f"{where}.{k}", v) for k, v in node.items())
        elif isinstance(node, (list, tuple)):
            stack.extend((f"{where}[{i}]", v) for i, v in enumerate(node))
        else:
            yield where, node


def _finite_tree(name: str, value) -> None:
    for where, leaf in _leaves(value, name):
        if isinstance(leaf, (torch.Tensor, np.ndarray)):
            _tensor(where, leaf)
        elif isinstance(leaf, numbers.Real) and not isinstance(leaf, bool) and not math.isfinite(leaf):
            raise ValueError(f"{_field(where)} is not finite ({leaf})")


def check_settings(state: dict) -> None:
    """The settings, counters and arrays of a decoded checkpoint (``checkpoint.load``'s form)."""
    _keys("noise", state["noise"], {"size", "seed"})
    _keys("observation", state["observation"], {"probability", "clip"})
    run_config.check_saved(state, _check)
    _check(validation.non_negative_int, "noise.seed", state["noise"]["seed"])
    _check(validation.finite_positive, "population_sigma", state["population_sigma"])
    if state["bc_dim"] is not None:
        _check(validation.positive_int, "bc_dim", state["bc_dim"])
    for key in ("behavior", "fitness"):
        spec = state[key]
        if not isinstance(spec, dict) or not ("pickled" in spec or isinstance(spec.get("name"), str)):
            raise TypeError(f"{_field(key)} must be a mapping with a registered name, got {spec!r}")
    if state["env_id"] is not None:
        _kind("env.id", state["env_id"], str, "a Gymnasium id")
    _kind("env.kwargs", state["env_kwargs"], dict, "a mapping")
    generation = _check(validation.non_negative_int, "generation", state["generation"])
    _history(state["history"], generation)
    if state["budget"] is not None:
        _budget(state["budget"], generation)
    _rng(state["rng"])
    _obs_stats(state["obs_stats"])
    _population(state["population"], state["noise"]["size"])
    _kind("state.strategy_state", state["strategy_state"], dict, "a mapping")
    _finite_tree("state.strategy_state", state["strategy_state"])


def _history(history, generation: int) -> None:
    _kind("history", history, list, "a list")
    for i, record in enumerate(history):
        _kind(f"history[{i}]", record, dict, "a mapping (one generation's record)")
    if len(history) != generation:
        raise ValueError(f"{_field('history')} has {len(history)} records, but the run is at generation {generation} (one record a generation)")


def _budget(budget, generation: int) -> None:
    _keys("budget", budget, BUDGET_KEYS)
    for key in ("generations", "env_steps"):
        if budget[key] is not None:
            _check(validation.positive_int, f"budget.{key}", budget[key])
    if budget["seconds"] is not None:
        _check(validation.finite_positive, "budget.seconds", budget["seconds"])
    spent = _check(validation.non_negative_int, "budget.spent_generations", budget["spent_generations"])
    if spent > generation:
        raise ValueError(f"{_field('budget.spent_generations')} is {spent}, more than the run's {generation} generations")
    _check(validation.non_negative_int, "budget.spent_env_steps", budget["spent_env_steps"])
    _check(validation.non_negative, "budget.spent_seconds", budget["spent_seconds"])
    if budget["stopped_by"] is not None:
        _check(validation.one_of, "budget.stopped_by", budget["stopped_by"], (*LIMITS, "stop"))


def _rng(rng) -> None:
    _keys("state.rng", rng, RNG_KEYS)
    if rng["bit_generator"] != "PCG64":
        raise ValueError(f"{_field('state.rng.bit_generator')} must be 'PCG64', the trainer's generator, got {rng['bit_generator']!r}")
    _keys("state.rng.state", rng["state"], {"state", "inc"})
    for key in ("state", "inc"):
        _check(validation.integer, f"state.rng.state.{key}", rng["state"][key], minimum=0)
        if rng["state"][key] >= 2**128:
            raise ValueError(f"{_field(f'state.rng.state.{key}')} must be below 2**128, got {rng['state'][key]}")
    if _check(validation.integer, "state.rng.has_uint32", rng["has_uint32"], minimum=0) > 1:
        raise ValueError(f"{_field('state.rng.has_uint32')} must be 0 or 1, got {rng['has_uint32']}")
    if _check(validation.integer, "state.rng.uinteger", rng["uinteger"], minimum=0) >= 2**32:
        raise ValueError(f"{_field('state.rng.uinteger')} must be below 2**32, got {rng['uinteger']}")


def _obs_stats(obs) -> None:
    _keys("state.obs_stats", obs, {"mean", "var", "count"})
    mean = _tensor("state.obs_stats.mean", obs["mean"], dtype=torch.float64, ndim=(1,))
    var = _tensor("state.obs_stats.var", obs["var"], dtype=torch.float64, ndim=(1,))
    if var.shape != mean.shape:
        raise ValueError(f"{_field('state.obs_stats.var')} has shape {tuple(var.shape)}, the mean {tuple(mean.shape)}")
    if (var < 0).any():
        raise ValueError(f"{_field('state.obs_stats.var')} holds negative variances")
    _check(validation.finite_positive, "state.obs_stats.count", obs["count"])


def _population(population, noise_size: int) -> None:
    _kind("state.population", population, dict, "a mapping")
    if not population:
        raise ValueError(f"{_field('state.population')} is empty")
    for key, value in population.items():
        tensor = _tensor(f"state.population.{key}", value, dtype=torch.float32, ndim=(1, 2))
        if tensor.shape[-1] > noise_size:
            raise ValueError(f"{_field(f'state.population.{key}')} has {tensor.shape[-1]} parameters, more than the "
                             f"noise table's {noise_size} values ('noise.size')")


def check_optimizer(stored, strategy, parameters: list[torch.Tensor], generation: int) -> None:
    """The optimizer state of a checkpoint, against the state the strategy's own optimizer keeps
    for these parameters after a step: the same entries, shapes and dtypes, finite, with a step
    count equal to the generation and no negative squares. Stored hyperparameters (``param_groups``
    of older files) must be the strategy's: a run's optimizer settings come from its strategy."""
    expected = _scratch_state(strategy, parameters)
    _kind("state.optimizer", stored, dict, "a mapping")
    if not {"state", "param_groups"} <= set(stored):
        raise ValueError(f"{_field('state.optimizer')} must have the keys 'state' and 'param_groups', got {sorted(map(str, stored))}")
    _param_groups(stored["param_groups"], expected["param_groups"])
    state = _kind("state.optimizer.state", stored["state"], dict, "a mapping")
    if not state:
        if expected["state"] and generation > 0:
            raise ValueError(f"{_field('state.optimizer.state')} is empty, but the run is at generation {generation}")
        return
    if set(state) != set(expected["state"]):
        raise ValueError(f"{_field('state.optimizer.state')} is for parameters {sorted(map(str, state))}, "
                         f"the strategy's optimizer has {sorted(expected['state'])}")
    for index, entries in expected["state"].items():
        where = f"state.optimizer.state[{index}]"
        _keys(where, state[index], set(entries))
        for key, reference in entries.items():
            _entry(f"{where}.{key}", state[index][key], reference, generation)


def _scratch_state(strategy, parameters) -> dict:
    """The state_dict of the strategy's optimizer after one zero-gradient step on zero copies of
    ``parameters``: the form (not the values) that a checkpoint's optimizer state must have."""
    copies = [torch.zeros(p.shape, dtype=p.dtype, requires_grad=True) for p in parameters]
    optimizer = strategy.make_optimizer(copies)
    for copy in copies:
        copy.grad = torch.zeros_like(copy)
    optimizer.step()
    return optimizer.state_dict()


def _param_groups(stored, expected: list[dict]) -> None:
    name = "state.optimizer.param_groups"
    _kind(name, stored, list, "a list")
    if len(stored) != len(expected):
        raise ValueError(f"{_field(name)} has {len(stored)} groups, the strategy's optimizer {len(expected)}")
    for i, (group, reference) in enumerate(zip(stored, expected)):
        _kind(f"{name}[{i}]", group, dict, "a mapping")
        if list(group.get("params", ())) != reference["params"]:
            raise ValueError(f"{_field(f'{name}[{i}].params')} is {group.get('params')!r}, the strategy's optimizer has {reference['params']}")
        for key in group.keys() & reference.keys() - {"params"}:
            value, own = group[key], reference[key]
            if (list(value) if isinstance(value, tuple) else value) != (list(own) if isinstance(own, tuple) else own):
                raise ValueError(f"{_field(f'{name}[{i}].{key}')} is {value!r}, but the strategy's optimizer has {own!r}: "
                                 "a run's optimizer settings come from its strategy, not from the file")


def _entry(name: str, value, reference, generation: int) -> None:
    if reference is None:
        if value is not None:
            raise ValueError(f"{_field(name)} must be null, got {type(value).__name__}")
        return
    tensor = _tensor(name, value, dtype=reference.dtype)
    if tensor.shape != reference.shape:
        raise ValueError(f"{_field(name)} has shape {tuple(tensor.shape)}, the parameters need {tuple(reference.shape)}")
    if name.endswith(".step") and not (tensor == generation).all():
        raise ValueError(f"{_field(name)} is {tensor.tolist()}, but the run is at generation {generation} (one step a generation)")
    if name.rsplit(".", 1)[-1] in SQUARES and (tensor < 0).any():
        raise ValueError(f"{_field(name)} holds negative values (a running average of squares)")
