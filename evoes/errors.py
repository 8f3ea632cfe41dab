"""Errors raised while evaluating a population."""


class EvaluationError(RuntimeError):
    """An env, policy or behaviour failed or produced a non-finite value during training.

    ``generation`` and ``sample`` say where; the last saved checkpoint is left untouched.
    """

    def __init__(self, message: str, *, generation: int | None = None, sample: int | None = None):
        super().__init__(message)
        self.generation = generation
        self.sample = sample
