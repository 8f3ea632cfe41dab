"""Errors of evoes beyond the built-in ones: a failed evaluation, a run too large for the machine,
a function of the user's that raised."""


class EvaluationError(RuntimeError):
    """An env, policy or behaviour failed or produced a non-finite value during training.

    ``generation`` and ``sample`` say where; the last saved checkpoint is left untouched.

    Args:
        message: what failed, naming the env, policy or behaviour.
        generation: the generation it failed in, where known.
        sample: the sample's index in the generation, where known.
    """

    def __init__(self, message: str, *, generation: int | None = None, sample: int | None = None):
        super().__init__(message)
        self.generation = generation
        self.sample = sample


class InsufficientMemoryError(ValueError, MemoryError):
    """A run whose estimated allocation exceeds the memory this process may use: refused
    before anything is allocated, rather than failing (or swapping) after hours of rollouts."""


class UserCodeError(Exception):
    """A function the user passed (a policy factory, a ``stop`` criterion, a callback) raised.

    The message names the function; ``__cause__`` is the exception it raised, whose traceback is
    printed above this one. ``user_code_error`` makes it an instance of that exception's class
    too, so ``except ThatError`` still catches it."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""

    def __reduce__(self):
        return UserCodeError, self.args


_COMBINED: dict[type, type] = {}


def user_code_error(message: str, error: Exception) -> UserCodeError:
    """A ``UserCodeError`` with ``message`` that is also an instance of ``type(error)``; a plain
    one where that class cannot be combined (raise it ``from error``).

    Args:
        message: what the user's function was and what it raised.
        error: the exception it raised.

    Returns:
        The error to raise, not raised here.
    """
    cls = type(error)
    try:
        if cls not in _COMBINED:
            _COMBINED[cls] = type(
                cls.__name__, (UserCodeError, cls), {"__module__": cls.__module__, "__qualname__": cls.__qualname__}
            )
        combined = _COMBINED[cls]
        wrapped = combined.__new__(combined)
    except Exception:
        wrapped = UserCodeError.__new__(UserCodeError)
    wrapped.args = (message,)
    return wrapped
