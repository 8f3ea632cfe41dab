"""Argument checks shared by every public constructor, each returning the normalised value.

In the spirit of ``torch.distributions.constraints``: one small function per kind of argument,
so a hyperparameter is checked the same way wherever it appears. A wrong type raises
``TypeError``, a wrong value ``ValueError``; both name the argument, the value and what is allowed.
Numpy scalars are accepted wherever Python ones are; booleans are refused where numbers are meant.

Each check is ``check(name, value)`` (a ``Hyperparameter``'s ``check`` is one):

    Args:
        name: the argument as the error names it (``"sigma"``, ``"strategy.lr"``).
        value: what was given.

    Returns:
        The value normalised (a Python ``int``, ``float``, ``bool``, ``tuple``...).

    Raises:
        TypeError: the value is of the wrong type.
        ValueError: the value is of the right type but not allowed.
"""

import difflib
import functools
import inspect
import reprlib
import math
import numbers
import os
import tempfile
from collections.abc import Iterable, Sequence

import numpy as np


def _is_bool(value) -> bool:
    return isinstance(value, (bool, np.bool_))


def _scalar(value):
    """A 0-d numpy array or tensor as its Python number; anything else unchanged."""
    if getattr(value, "ndim", None) == 0 and hasattr(value, "item") and not isinstance(value, np.generic):
        return value.item()
    return value


def integer(name: str, value, *, minimum: int | None = None) -> int:
    """A Python or numpy integer (not a boolean), at least ``minimum``."""
    value = _scalar(value)
    if _is_bool(value) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {quoted(value)} ({type(value).__name__})")
    value = int(value)
    if minimum is not None and value < minimum:
        allowed = {0: "non-negative", 1: "positive"}.get(minimum, f"at least {minimum}")
        raise ValueError(f"{name} must be {allowed} (an integer >= {minimum}), got {value}")
    return value


def positive_int(name: str, value) -> int:
    """An integer >= 1 (see ``integer``)."""
    return integer(name, value, minimum=1)


def non_negative_int(name: str, value) -> int:
    """An integer >= 0 (see ``integer``)."""
    return integer(name, value, minimum=0)


def real(name: str, value) -> float:
    """A finite real number (Python or numpy, not a boolean) as a float."""
    value = _scalar(value)
    if _is_bool(value) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {quoted(value)} ({type(value).__name__})")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value}")
    return value


def extended_real(name: str, value) -> float:
    """A real number that may be infinite (an open end of a range), but not NaN."""
    value = _scalar(value)
    if _is_bool(value) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {quoted(value)} ({type(value).__name__})")
    value = float(value)
    if math.isnan(value):
        raise ValueError(f"{name} must be a number or ±inf, got {value}")
    return value


def finite_positive(name: str, value) -> float:
    """A finite real number > 0, as a float."""
    value = real(name, value)
    if not value > 0:
        raise ValueError(f"{name} must be positive (a finite number > 0), got {value}")
    return value


def non_negative(name: str, value) -> float:
    """A finite real number >= 0, as a float."""
    value = real(name, value)
    if not value >= 0:
        raise ValueError(f"{name} must be non-negative (a finite number >= 0), got {value}")
    return value


def probability(name: str, value) -> float:
    """A real number in [0, 1], as a float."""
    value = real(name, value)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must be a probability in [0, 1], got {value}")
    return value


def boolean(name: str, value) -> bool:
    """``True`` or ``False`` (or a numpy boolean); ``"no"``, 0 or 1 are refused, not guessed."""
    if not _is_bool(value):
        raise TypeError(f"{name} must be True or False, got {quoted(value)} ({type(value).__name__})")
    return bool(value)


def sequence(name: str, value, check, *, length: int | None = None) -> tuple:
    """A list, tuple or other sequence (a 1-D array too, not a string) whose items each pass
    ``check``, named ``name[i]``, as a tuple."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = list(value)
    if not isinstance(value, Sequence) or isinstance(value, (str, bytes)):
        raise TypeError(f"{name} must be a list or tuple, got {quoted(value)} ({type(value).__name__})")
    if length is not None and len(value) != length:
        raise ValueError(f"{name} must have {length} values, got {len(value)}: {_short(value)}")
    return tuple(check(f"{name}[{i}]", item) for i, item in enumerate(value))


def optional(check, name: str, value):
    """``None``, or what ``check`` accepts."""
    return None if value is None else check(name, value)


#: What other libraries (SB3, evosax, EvoTorch, gymnasium) call what evoes names otherwise.
ALIASES = {
    "total_timesteps": "env_steps",
    "n_timesteps": "env_steps",
    "timesteps": "env_steps",
    "max_steps": "env_steps",
    "num_generations": "generations",
    "n_generations": "generations",
    "iterations": "generations",
    "n_iter": "generations",
    "popsize": "population_size",
    "pop_size": "population_size",
    "population": "population_size",
    "n_samples": "population_size",
    "learning_rate": "lr",
    "lrate": "lr",
    "sigma_init": "sigma",
    "std": "sigma",
    "noise_std": "sigma",
    "stdev_init": "sigma",
    "weight_decay": "l2",
    "l2_coeff": "l2",
    "antithetic": "mirrored",
    "n_workers": "workers",
    "num_workers": "workers",
    "n_envs": "workers",
    "num_envs": "workers",
    "num_actors": "workers",
    "max_episode_steps": "horizon",
    "episode_length": "horizon",
    "random_state": "seed",
    "rng": "seed",
    "n_eval_episodes": "n_episodes",
    "num_episodes": "n_episodes",
    "verbose": "progress",
}


def suggestion(value, known: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for what another library's name is called here, or the closest
    known names, or nothing."""
    known = [str(k) for k in known]
    alias = ALIASES.get(str(value))
    close = [alias] if alias in known else difflib.get_close_matches(str(value), known, n=3, cutoff=0.6)
    if not close:
        return ""
    return "; did you mean " + " or ".join(repr(c) for c in close) + "?"


def keyword_hints(function):
    """``function`` whose unknown keyword arguments are refused, as Python refuses them, with the
    closest of its own keywords (``fit(total_timesteps=...)``: did you mean 'env_steps'?)."""
    signature = inspect.signature(function)
    if any(p.kind is p.VAR_KEYWORD for p in signature.parameters.values()):
        return function

    @functools.wraps(function)
    def checked(*args, **kwargs):
        for name in kwargs:
            if name not in signature.parameters:
                owner = function.__qualname__.removesuffix(".__init__")
                raise TypeError(
                    f"{owner}() got an unexpected keyword argument {name!r}{suggestion(name, signature.parameters)}"
                )
        return function(*args, **kwargs)

    return checked


def unknown(kind: str, value, known: Iterable[str]) -> ValueError:
    """The error for a name that is not registered: the known names, and the closest of them."""
    known = sorted(known)
    return ValueError(
        f"unknown {kind} {quoted(value)}{suggestion(value, known)} (known: {', '.join(map(repr, known)) or 'none'})"
    )


def one_of(name: str, value, choices: Iterable[str]) -> str:
    """One of the string ``choices``."""
    choices = tuple(choices)
    if not isinstance(value, str):
        raise TypeError(
            f"{name} must be one of {', '.join(map(repr, choices))}; got {quoted(value)} ({type(value).__name__})"
        )
    if value not in choices:
        raise ValueError(
            f"{name} must be one of {', '.join(map(repr, choices))}; got {quoted(value)}{suggestion(value, choices)}"
        )
    return value


def text(name: str, value) -> str:
    """A string."""
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a string, got {quoted(value)} ({type(value).__name__})")
    return value


def callable_or_name(name: str, value, what: str = "a registered name") -> str:
    """A string (to resolve in a registry later) or a callable."""
    if not (isinstance(value, str) or callable(value)):
        raise TypeError(f"{name} must be {what} or a callable, got {quoted(value)} ({type(value).__name__})")
    return value


def mapping(name: str, value) -> dict:
    if not isinstance(value, dict):
        raise TypeError(f"{name} must be a dict, got {quoted(value)} ({type(value).__name__})")
    return dict(value)


def path(name: str, value) -> str | os.PathLike:
    """A file-system path: a string or ``os.PathLike``."""
    if not isinstance(value, (str, os.PathLike)) or value == "":
        raise TypeError(
            f"{name} must be a path (a non-empty str or os.PathLike), got {quoted(value)} ({type(value).__name__})"
        )
    return value


def writable_file(name: str, value) -> str:
    """The absolute path of a file that can be created or replaced: not a directory, under
    directories that exist or can be made, one of which takes a new file now. Tried by creating
    (and removing) a file there, since permission bits say nothing for root or a read-only mount."""
    target = os.path.abspath(os.fspath(path(name, value)))
    if os.path.isdir(target):
        raise ValueError(f"{name} {target} is a directory; name a file inside it")
    existing = os.path.dirname(target)
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise ValueError(f"{name} {target} lies under {existing}, which is a file, not a directory")
    try:
        fd, probe = tempfile.mkstemp(prefix=".evoes-probe-", dir=existing)
        os.close(fd)
        os.unlink(probe)
    except OSError as error:
        raise ValueError(
            f"{name} {target} cannot be written: no file can be created in {existing} ({error.strerror})"
        ) from None
    if os.path.exists(target) and not os.access(target, os.W_OK):
        raise ValueError(f"{name} {target} is not writable")
    return target


def _numbers(name: str, value) -> np.ndarray:
    """An array-like of real numbers (lists, numpy and JAX arrays, tensors) as a numpy array."""
    if hasattr(value, "detach"):
        value = value.detach().cpu().numpy()
    if isinstance(value, (str, bytes)) or value is None:
        raise TypeError(f"{name} must be an array of real numbers, got {quoted(value)} ({type(value).__name__})")
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as error:
        raise TypeError(f"{name} must be an array of real numbers, got {quoted(value)}: {error}") from None
    if array.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be an array of real numbers, got {array.dtype} values: {_short(value)}")
    return array


def real_array(name: str, value) -> np.ndarray:
    """An array-like of finite real numbers (lists, numpy arrays, tensors) as a flat float64 array."""
    array = _numbers(name, value).astype(np.float64).reshape(-1)
    if array.size and not np.isfinite(array).all():
        bad = int(np.flatnonzero(~np.isfinite(array))[0])
        raise ValueError(f"{name} must be finite, got {array[bad]} at index {bad}")
    return array


def float32_values(name: str, value) -> np.ndarray:
    """``real_array``'s values, refused unless they fit in float32 (a population's parameters)."""
    values = real_array(name, value)
    if values.size and np.abs(values).max() > np.finfo(np.float32).max:
        raise ValueError(f"{name} must fit in float32 (|x| <= 3.4e38), got {np.abs(values).max():.3g}")
    return values


def real_batch(name: str, value, shape: tuple, what: str = "values") -> np.ndarray:
    """An array of finite real numbers of ``shape`` (``None``: any positive size), as float64:
    one row per sample for ask/tell (numpy, lists, tensors, JAX arrays). ``what`` names a row."""
    array = _numbers(name, value)
    wanted = (
        "(" + ", ".join("D" if size is None else str(size) for size in shape) + ("," if len(shape) == 1 else "") + ")"
    )
    if (
        array.ndim != len(shape)
        or any(size is not None and got != size for got, size in zip(array.shape, shape))
        or 0 in array.shape
    ):
        raise ValueError(f"{name} must have shape {wanted}, {what}, got shape {array.shape}")
    array = array.astype(np.float64)
    finite = np.isfinite(array).reshape(len(array), -1).all(axis=1)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        raise ValueError(
            f"{name} must be finite, got {array[bad[0]].tolist()} for sample {bad[0]} "
            f"({len(bad)} of {len(array)} samples not finite)"
        )
    return array


#: The most characters of a user's value an error message quotes.
QUOTE_LIMIT = 200
_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxlong, _REPR.maxother = 3, QUOTE_LIMIT, 60, QUOTE_LIMIT
_REPR.maxtuple = _REPR.maxlist = _REPR.maxarray = _REPR.maxdict = _REPR.maxset = _REPR.maxfrozenset = _REPR.maxdeque = 8


def quoted(value, limit: int = QUOTE_LIMIT) -> str:
    """``repr(value)`` cut to ``limit`` characters, never built whole (``reprlib``): how an error
    message quotes a value the user gave, however large (a YAML alias bomb, a 2 GB string)."""
    text = _REPR.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _short(value, limit: int = 80) -> str:
    return quoted(value, limit)
