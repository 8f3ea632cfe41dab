"""Errors of evoes beyond the built-in ones: a failed evaluation, a run too large for the machine."""


class EvaluationError(RuntimeError):
    """An env, policy or behaviour failed or produced a non-finite value during training.

    ``generation`` and ``sample`` say where; the last saved checkpoint is left untouched.
    """

    def __init__(self, message: str, *, generation: int | None = None, sample: int | None = None):
        super().__init__(message)
        self.generation = generation
        self.sample = sample


class InsufficientMemoryError(ValueError, MemoryError):
    """A run whose estimated allocation exceeds the memory this process may use: refused
    before anything is allocated, rather than failing (or swapping) after hours of rollouts."""
