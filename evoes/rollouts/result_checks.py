"""Checks on what envs and behaviours hand back during rollouts, each naming where it went wrong.

A rollout fails with an ``EvaluationError`` that names the env, the generation and the sample
(and the step, for observations and rewards) rather than with the numpy error it would
otherwise cause later. Each check is one call at its site and costs a type test on the good path.
"""

import math
import numbers

import numpy as np

from evoes.util.errors import EvaluationError
from evoes.util.validation import quoted

REAL_KINDS = "biuf"  # numpy dtype kinds of real numbers: bool, int, uint, float
FAST_REALS = {float, int, np.float64, np.float32}  # skip the slower ABC test on the common rewards


def _where(env: str, generation: int, sample: int, step: int | None) -> str:
    during = "in reset" if step is None else f"in step {step}"
    return f"env {env}: {{}} {during} at generation {generation}, sample {sample}"


def observation(value, shape: tuple, env: str, generation: int, sample: int, step: int | None) -> np.ndarray:
    """The observation flattened, refused unless it is real-valued with the declared ``shape``."""
    array = value
    if type(array) is not np.ndarray:
        try:
            array = np.asarray(value)
        except (TypeError, ValueError) as error:
            raise EvaluationError(
                _where(env, generation, sample, step).format(
                    f"returned an observation that is not an array ({error}): {quoted(value)}"
                ),
                generation=generation,
                sample=sample,
            ) from None
    if array.dtype.kind not in REAL_KINDS:
        what = f"returned an observation of {array.dtype} values ({quoted(value)}), not real numbers"
        raise EvaluationError(_where(env, generation, sample, step).format(what), generation=generation, sample=sample)
    if array.shape != shape:
        what = f"returned an observation of shape {array.shape}, but its observation space declares {shape}"
        raise EvaluationError(_where(env, generation, sample, step).format(what), generation=generation, sample=sample)
    return array.reshape(-1)


def reset_result(value, env: str, generation: int, sample: int) -> tuple:
    """What ``env.reset`` returned, refused unless it is Gymnasium's ``(observation, info)``."""
    if isinstance(value, tuple) and len(value) == 2 and isinstance(value[1], dict):
        return value
    what = _api(value, 2, "(observation, info)")
    raise EvaluationError(_where(env, generation, sample, None).format(what), generation=generation, sample=sample)


def step_result(value, env: str, generation: int, sample: int, step: int) -> tuple:
    """What ``env.step`` returned, refused unless it is Gymnasium's five values, ``info`` a dict."""
    if isinstance(value, tuple) and len(value) == 5 and isinstance(value[4], dict):
        return value
    what = _api(value, 5, "(observation, reward, terminated, truncated, info)")
    raise EvaluationError(_where(env, generation, sample, step).format(what), generation=generation, sample=sample)


def _api(value, n: int, names: str) -> str:
    if not isinstance(value, tuple):
        return f"returned {quoted(value)} ({type(value).__name__}), not the tuple {names} of Gymnasium's API"
    if len(value) != n:
        return f"returned {len(value)} values, not the {n} of Gymnasium's API {names}"
    return f"returned an info that is {quoted(value[-1])} ({type(value[-1]).__name__}), not a dict"


def flag(value, name: str, env: str, generation: int, sample: int, step: int) -> bool:
    """``terminated`` or ``truncated`` as a bool, refused unless it is one (numpy's, or 0 or 1)."""
    if type(value) is bool or isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, numbers.Integral) and value in (0, 1):
        return bool(value)
    if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind == "b":
        return bool(value)
    what = f"returned {name}={quoted(value)} ({type(value).__name__}), not True or False"
    raise EvaluationError(_where(env, generation, sample, step).format(what), generation=generation, sample=sample)


def reward(value, env: str, generation: int, sample: int, step: int) -> float:
    """The reward as a float, refused unless it is one finite real number."""
    if type(value) in FAST_REALS or isinstance(value, numbers.Real):
        number = float(value)
    elif isinstance(value, np.ndarray) and value.size == 1 and value.dtype.kind in REAL_KINDS:
        number = float(value.reshape(()))
    else:
        what = f"returned a reward {quoted(value)} ({type(value).__name__}), not a real number"
        raise EvaluationError(_where(env, generation, sample, step).format(what), generation=generation, sample=sample)
    if not math.isfinite(number):
        what = f"returned a non-finite reward ({number})"
        raise EvaluationError(_where(env, generation, sample, step).format(what), generation=generation, sample=sample)
    return number


def behavior(value, where: str, generation: int, sample: int) -> np.ndarray:
    """A behaviour's (or fitness's) value as a flat float64 array: a scalar or a non-empty 1-D
    array of real numbers. ``None``, strings and complex numbers are refused, not coerced.
    Finiteness is checked for the whole generation at once, by ``finite``."""
    if type(value) is np.ndarray and value.dtype.kind in REAL_KINDS and value.ndim <= 1 and value.size:
        return value.astype(np.float64, copy=False).reshape(-1)
    if hasattr(value, "detach"):
        value = value.detach().cpu().numpy()
    if value is None or isinstance(value, (str, bytes)):
        raise EvaluationError(
            f"{where} returned {quoted(value)}, not an array of numbers", generation=generation, sample=sample
        )
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as error:
        raise EvaluationError(
            f"{where} returned {quoted(value)}, not an array of numbers ({error})", generation=generation, sample=sample
        ) from None
    if array.dtype.kind not in REAL_KINDS:
        raise EvaluationError(
            f"{where} returned {array.dtype} values ({quoted(value)}), not real numbers",
            generation=generation,
            sample=sample,
        )
    if array.ndim > 1:
        raise EvaluationError(
            f"{where} must return a 1-D array, got shape {array.shape}", generation=generation, sample=sample
        )
    if array.size == 0:
        raise EvaluationError(
            f"{where} returned an empty array; it must return at least one value", generation=generation, sample=sample
        )
    return array.astype(np.float64).reshape(-1)


def fitness(value, where: str, generation: int, sample: int) -> float:
    """One finite real number, checked as ``behaviour`` is."""
    vector = behavior(value, where, generation, sample)
    if vector.shape != (1,):
        raise EvaluationError(
            f"{where} must return a scalar, got shape {vector.shape}", generation=generation, sample=sample
        )
    return float(vector[0])


def finite(values: np.ndarray, kind: str, name: str, env: str, generation: int) -> None:
    """Refuse a generation's behaviours or fitnesses, (N, D), if any is NaN or infinite: one
    vectorised test per generation rather than one per sample."""
    bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
    if len(bad):
        sample = int(bad[0])
        raise EvaluationError(
            f"env {env}: {kind} {name!r} at generation {generation}, sample {sample} returned a non-finite value "
            f"{values[sample].tolist()}; {len(bad)} of {len(values)} samples affected",
            generation=generation,
            sample=sample,
        )


def same_length(lengths: list[int], samples: list, behavior_name: str, env: str, generation: int) -> None:
    """Refuse a behaviour whose number of values differs between pieces of work (samples, blocks
    or workers' shares): ``lengths[i]`` values were returned for the sample(s) ``samples[i]``."""
    for length, where in zip(lengths, samples):
        if length != lengths[0]:
            first = int(np.ravel(where)[0]) if np.size(where) else None
            raise EvaluationError(
                f"env {env}: behaviour {behavior_name!r} returned {length} values for {sample_names(where)} but "
                f"{lengths[0]} for {sample_names(samples[0])} at generation {generation}; a behaviour must return "
                f"the same number of values for every sample",
                generation=generation,
                sample=first,
            )


def sample_names(index) -> str:
    """Sample indices as a message names them: ``sample 3``, ``samples 0-7``, ``samples 1, 4, 6``."""
    index = np.ravel(index).astype(np.int64)
    if len(index) == 1:
        return f"sample {index[0]}"
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return f"samples {index[0]}-{index[-1]}"
    return f"samples {', '.join(map(str, index[:6]))}{', ...' if len(index) > 6 else ''}"


def same_width(bc: np.ndarray, width: int | None, behavior_name: str, env: str, generation: int) -> int:
    """The number of values per sample of ``bc``, refused unless it is the earlier generations' ``width``."""
    if width is not None and bc.shape[1] != width:
        raise EvaluationError(
            f"env {env}: behaviour {behavior_name!r} returned {bc.shape[1]} values at generation {generation}, {width} in "
            f"earlier generations; a behaviour must return the same number of values for every sample",
            generation=generation,
        )
    return bc.shape[1]
