"""What a behaviour extractor sees of one finished rollout."""

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Episode:
    """One finished episode: the last observation and info, the return, the length.

    ``env`` is the (unwrapped) environment in its final state, for extractors that read the
    simulator directly; ``terminated`` says the episode ended early (an Ant falling);
    ``trajectory`` the per-step records a behaviour declared with ``evoes.trajectory`` (None
    when no behaviour of the run declared any).
    """

    observation: np.ndarray
    info: dict = field(default_factory=dict)
    total_return: float = 0.0
    length: int = 0
    terminated: bool = False
    truncated: bool = False
    env: Any = None
    trajectory: Any = None
