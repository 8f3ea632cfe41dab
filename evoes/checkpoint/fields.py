"""What each field of a loaded checkpoint may hold, checked before anything is rebuilt from it.

A checkpoint's checksum proves only that the file is whole, not that its writer was evoes: a
description edited and re-checksummed must not change a run silently. Every value is checked here
against the form ``Trainer.state_dict`` gives it (type, shape, dtype, range, finiteness) and
against the invariants of a run (one optimizer step and one history record per generation). A
failed check raises ``TypeError`` or ``ValueError`` whose message starts with "the field 'NAME'",
which ``evoes.checkpoint`` reports with the file's path.
"""

import importlib.util
import math
import numbers
import os

import numpy as np
import torch

from evoes.run import run_config
from evoes.util import validation
from evoes.run.budget import LIMITS, Budget

#: Optimizer state entries that are running averages of squares: never negative.
SQUARES = ("exp_avg_sq", "max_exp_avg_sq")
RNG_KEYS = {"bit_generator", "state", "has_uint32", "uinteger"}
BUDGET_KEYS = {f for f in Budget.__dataclass_fields__ if not f.startswith("_")}


def _field(name: str) -> str:
    return f"the field {name!r}"


def _check(check, name: str, value, *args, **kwargs):
    """``check`` from ``evoes.util.validation``, its message naming the field."""
    return check(_field(name), value, *args, **kwargs)


def _kind(name: str, value, kind, what: str):
    if isinstance(value, bool) or not isinstance(value, kind):
        raise TypeError(f"{_field(name)} must be {what}, got {type(value).__name__}")
    return value


def _keys(name: str, value: dict, keys: set) -> None:
    _kind(name, value, dict, "a mapping")
    if set(value) != keys:
        raise ValueError(f"{_field(name)} must have the keys {sorted(keys)}, got {_short(sorted(map(str, value)))}")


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
        raise ValueError(
            f"{_field(name)} must have {' or '.join(map(str, ndim))} dimensions, got shape {tuple(value.shape)}"
        )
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
    for key in ("behavior", "fitness"):
        spec = state[key]
        if not isinstance(spec, dict) or not ("pickled" in spec or isinstance(spec.get("name"), str)):
            raise TypeError(f"{_field(key)} must be a mapping with a registered name, got {_short(spec)}")
    if state["env_id"] is not None:
        _kind("env.id", state["env_id"], str, "a Gymnasium id")
    _kind("env.kwargs", state["env_kwargs"], dict, "a mapping")
    generation = _check(validation.non_negative_int, "generation", state["generation"])
    _history(state["history"], generation)
    _bc_dim(state["bc_dim"], state["history"], generation)
    if state["budget"] is not None:
        _budget(state["budget"], generation)
    _rng(state["rng"])
    _obs_stats(state["obs_stats"])
    _population(state["population"], state["noise"]["size"])
    _kind("state.strategy_state", state["strategy_state"], dict, "a mapping")
    _finite_tree("state.strategy_state", state["strategy_state"])


def _history(history, generation: int, name: str = "history") -> None:
    _kind(name, history, list, "a list")
    for i, record in enumerate(history):
        _kind(f"{name}[{i}]", record, dict, "a mapping (one generation's record)")
        if "generation" in record and record["generation"] != i:
            raise ValueError(
                f"{_field(f'{name}[{i}].generation')} is {_short(record['generation'])}, but it is record {i} (one record a generation)"
            )
    if len(history) != generation:
        raise ValueError(
            f"{_field(name)} has {len(history)} records, but the run is at generation {generation} (one record a generation)"
        )


def _bc_dim(bc_dim, history: list, generation: int, name: str = "bc_dim") -> None:
    """``None`` before the first generation (and in an ask/tell run told no BCs), then the BC
    width the last record describes."""
    if bc_dim is None:
        if generation > 0 and "bc_mean" in history[-1]:
            raise ValueError(
                f"{_field(name)} is null, but the run is at generation {generation} (its BCs have a width)"
            )
        return
    _check(validation.positive_int, name, bc_dim)
    if generation == 0:
        raise ValueError(f"{_field(name)} is {bc_dim}, but no generation has run (no BCs told yet): it must be null")
    described = history[-1].get("bc_mean")
    if isinstance(described, list) and len(described) != bc_dim:
        raise ValueError(f"{_field(name)} is {bc_dim}, but the last record's BCs have {len(described)} values")


def _short(value, limit: int = validation.QUOTE_LIMIT) -> str:
    return validation.quoted(value, limit)


def _budget(budget, generation: int) -> None:
    _keys("budget", budget, BUDGET_KEYS)
    for key in ("generations", "env_steps"):
        if budget[key] is not None:
            _check(validation.positive_int, f"budget.{key}", budget[key])
    if budget["seconds"] is not None:
        _check(validation.finite_positive, "budget.seconds", budget["seconds"])
    spent = _check(validation.non_negative_int, "budget.spent_generations", budget["spent_generations"])
    if spent > generation:
        raise ValueError(
            f"{_field('budget.spent_generations')} is {spent}, more than the run's {generation} generations"
        )
    _check(validation.non_negative_int, "budget.spent_env_steps", budget["spent_env_steps"])
    _check(validation.non_negative, "budget.spent_seconds", budget["spent_seconds"])
    if budget["stopped_by"] is not None:
        _check(validation.one_of, "budget.stopped_by", budget["stopped_by"], (*LIMITS, "stop"))


def _rng(rng) -> None:
    _keys("state.rng", rng, RNG_KEYS)
    if rng["bit_generator"] != "PCG64":
        raise ValueError(
            f"{_field('state.rng.bit_generator')} must be 'PCG64', the trainer's generator, got {_short(rng['bit_generator'])}"
        )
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
            raise ValueError(
                f"{_field(f'state.population.{key}')} has {tensor.shape[-1]} parameters, more than the "
                f"noise table's {noise_size} values ('noise.size')"
            )


def check_optimizer(stored, strategy, parameters: list[torch.Tensor], generation: int) -> None:
    """The optimizer state of a checkpoint, against the state the strategy's own optimizer keeps
    for these parameters after a step: the same entries, shapes and dtypes, finite, with a step
    count equal to the generation and no negative squares. Stored hyperparameters (``param_groups``
    of older files) must be the strategy's: a run's optimizer settings come from its strategy."""
    expected = _scratch_state(strategy, parameters)
    _kind("state.optimizer", stored, dict, "a mapping")
    if not {"state", "param_groups"} <= set(stored):
        raise ValueError(
            f"{_field('state.optimizer')} must have the keys 'state' and 'param_groups', got {sorted(map(str, stored))}"
        )
    _param_groups(stored["param_groups"], expected["param_groups"])
    _optimizer_state("state.optimizer.state", stored["state"], expected["state"], generation)


def check_optimizer_state(stored, strategy, parameters: list[torch.Tensor], generation: int, name: str) -> None:
    """The per-parameter optimizer state alone (what an ``AskTell`` file keeps), checked as
    ``check_optimizer`` checks a trainer's."""
    _optimizer_state(name, stored, _scratch_state(strategy, parameters)["state"], generation)


def _optimizer_state(name: str, stored, expected: dict, generation: int) -> None:
    state = _kind(name, stored, dict, "a mapping")
    if not state:
        if expected and generation > 0:
            raise ValueError(f"{_field(name)} is empty, but the run is at generation {generation}")
        return
    if generation == 0:
        raise ValueError(f"{_field(name)} holds a state, but the run is at generation 0 (no step taken)")
    if set(state) != set(expected):
        raise ValueError(
            f"{_field(name)} is for parameters {sorted(map(str, state))}, "
            f"the strategy's optimizer has {sorted(expected)}"
        )
    for index, entries in expected.items():
        where = f"{name}[{index}]"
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
            raise ValueError(
                f"{_field(f'{name}[{i}].params')} is {_short(group.get('params'))}, the strategy's optimizer has {reference['params']}"
            )
        for key in group.keys() & reference.keys() - {"params"}:
            value, own = group[key], reference[key]
            if (list(value) if isinstance(value, tuple) else value) != (list(own) if isinstance(own, tuple) else own):
                raise ValueError(
                    f"{_field(f'{name}[{i}].{key}')} is {_short(value)}, but the strategy's optimizer has {_short(own)}: "
                    "a run's optimizer settings come from its strategy, not from the file"
                )


def _entry(name: str, value, reference, generation: int) -> None:
    if reference is None:
        if value is not None:
            raise ValueError(f"{_field(name)} must be null, got {type(value).__name__}")
        return
    tensor = _tensor(name, value, dtype=reference.dtype)
    if tensor.shape != reference.shape:
        raise ValueError(
            f"{_field(name)} has shape {tuple(tensor.shape)}, the parameters need {tuple(reference.shape)}"
        )
    if name.endswith(".step") and not (tensor == generation).all():
        raise ValueError(
            f"{_field(name)} is {tensor.tolist()}, but the run is at generation {generation} (one step a generation)"
        )
    if name.rsplit(".", 1)[-1] in SQUARES and (tensor < 0).any():
        raise ValueError(f"{_field(name)} holds negative values (a running average of squares)")


# -- an AskTell's state ------------------------------------------------------------------------------
ASK_TELL_KEYS = {
    "population",
    "optimizer",
    "rng",
    "strategy_state",
    "seed",
    "noise",
    "generation",
    "history",
    "bc_dim",
    "pending",
}
PENDING_KEYS = {"noise_index", "sign", "component", "env_seeds"}
#: Env seeds are drawn below this bound (``Population.sample``).
ENV_SEED_LIMIT = 2**31 - 1


def check_ask_tell(state) -> None:
    """The decoded ``state`` of an ``AskTell`` file (``AskTell.state_dict``'s form), with the
    trainer's checks for every field the two share; the optimizer state and the pending samples
    are checked against the rebuilt population (``check_optimizer_state``, ``check_pending``)."""
    _keys("state", state, ASK_TELL_KEYS)
    _check(validation.non_negative_int, "state.seed", state["seed"])
    _keys("state.noise", state["noise"], {"size", "seed"})
    _check(validation.positive_int, "state.noise.size", state["noise"]["size"])
    _check(validation.non_negative_int, "state.noise.seed", state["noise"]["seed"])
    generation = _check(validation.non_negative_int, "state.generation", state["generation"])
    _history(state["history"], generation, "state.history")
    _bc_dim(state["bc_dim"], state["history"], generation, "state.bc_dim")
    _rng(state["rng"])
    _population(state["population"], state["noise"]["size"])
    _kind("state.optimizer", state["optimizer"], dict, "a mapping")
    _kind("state.strategy_state", state["strategy_state"], dict, "a mapping")
    _finite_tree("state.strategy_state", state["strategy_state"])
    if state["pending"] is not None:
        _keys("state.pending", state["pending"], PENDING_KEYS)


def check_pending(pending: dict, population, population_size: int) -> None:
    """Samples asked for and not yet told, against the population that drew them: as many as the
    strategy draws, offsets that fit the noise table, signs +1 (and -1 for a mirrored pair's
    second), components of the population, env seeds in the drawn range, and a mirrored pair's
    offset, component and env seed shared."""
    size = population.group_size
    count = -(-population_size // size) * size
    arrays = {}
    for key in ("noise_index", "component", "env_seeds", "sign"):
        name = f"state.pending.{key}"
        array = _tensor(name, pending[key], ndim=(1,)).numpy()
        if len(array) != count:
            raise ValueError(f"{_field(name)} has {len(array)} values, but the strategy draws {count} samples")
        if key != "sign" and array.dtype.kind not in "iu":
            raise TypeError(f"{_field(name)} must hold integers, got {array.dtype}")
        arrays[key] = array
    ranges = {
        "noise_index": (
            population.noise.max_index(population.dim),
            "offsets that leave a whole perturbation in "
            f"the noise table ({population.noise.size} values, {population.dim} parameters)",
        ),
        "component": (population.components, f"components of the population's {population.components}"),
        "env_seeds": (ENV_SEED_LIMIT, "env seeds as drawn"),
    }
    for key, (limit, what) in ranges.items():
        array = arrays[key]
        bad = (array < 0) | (array >= limit)
        if bad.any():
            raise ValueError(f"{_field(f'state.pending.{key}')} must hold {what}, in [0, {limit}), got {array[bad][0]}")
    signs = np.tile(np.array([1.0, -1.0][:size], dtype=np.float32), count // size)
    if not np.array_equal(arrays["sign"], signs):
        raise ValueError(
            f"{_field('state.pending.sign')} must be {'+1, -1 for each mirrored pair' if size == 2 else 'all +1'}, "
            f"got {_short(arrays['sign'].tolist())}"
        )
    for key in ("noise_index", "component", "env_seeds"):
        groups = arrays[key].reshape(-1, size)
        if (groups != groups[:, :1]).any():
            raise ValueError(f"{_field(f'state.pending.{key}')} differs within a mirrored pair (a pair shares it)")


# -- env kwargs that name files ----------------------------------------------------------------------
#: Argument names that name a file or directory (gymnasium's MuJoCo envs: ``xml_file``).
PATH_SUFFIXES = ("_file", "_path", "_dir", "_filename")


def _names_a_path(key: str, value) -> bool:
    return isinstance(value, str) and (key.endswith(PATH_SUFFIXES) or os.sep in value or value.startswith(("~", ".")))


def _package_directory(env_id: str | None) -> str | None:
    """The directory of the module that builds ``env_id`` (its assets lie under it), or None."""
    if env_id is None:
        return None
    import gymnasium as gym

    try:
        entry = gym.spec(env_id).entry_point
    except Exception:  # an id gymnasium does not know: nothing is the env's own
        return None
    if not isinstance(entry, str):
        return None
    try:
        spec = importlib.util.find_spec(entry.split(":")[0])
    except (ImportError, ValueError):
        return None
    return os.path.realpath(os.path.dirname(spec.origin)) if spec is not None and spec.origin else None


def check_env_paths(env_id: str | None, env_kwargs: dict) -> None:
    """Refuse env kwargs of a checkpoint that name a file outside the env's package (its assets):
    a checkpoint must not make the loader open any path. A plain name (``"ant.xml"``) is resolved
    by the env among its own assets, and passes."""
    root = _package_directory(env_id)
    for key, value in env_kwargs.items():
        if not _names_a_path(key, value):
            continue
        if os.sep not in value and not value.startswith(("~", ".")):
            continue  # a file of the env's own assets, by name
        resolved = os.path.realpath(os.path.expanduser(value))
        if root is None or os.path.commonpath([root, resolved]) != root:
            inside = f"outside {root}, the package of {env_id}" if root else f"and {env_id!r} has no package of its own"
            raise ValueError(
                f"{_field(f'env.kwargs.{key}')} names the path {_short(value)}, {inside}: a checkpoint may name "
                "only the env's own files"
            )
