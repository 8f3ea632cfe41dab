"""What every population shares: noise descriptors instead of parameter matrices."""

from dataclasses import dataclass

import numpy as np
import torch


def check_finite(name: str, values: torch.Tensor) -> None:
    """Refuse a population's initial mean(s) unless every value is finite (in float32)."""
    bad = int((~torch.isfinite(values)).sum())
    if bad:
        raise ValueError(f"{name} must be finite, got {bad} non-finite values of {values.numel()}")


@dataclass(frozen=True)
class Samples:
    """N perturbations, each described by a noise-table offset, a sign and a component.

    Sample i has parameters ``centers[component[i]] + sigma * sign[i] * table[noise_index[i]:][:d]``.
    """

    noise_index: np.ndarray
    sign: np.ndarray
    component: np.ndarray

    def __len__(self) -> int:
        return len(self.noise_index)

    def subset(self, rows) -> "Samples":
        return Samples(self.noise_index[rows], self.sign[rows], self.component[rows])


class Population:
    """A search distribution over flat parameter vectors, in the style of ``torch.distributions``.

    Subclasses hold their learnable tensors in ``parameters()``, draw ``Samples`` from a numpy
    ``Generator`` and give a ``log_prob`` whose gradient needs only the descriptors.
    """

    sigma: float
    noise: "NoiseTable"  # noqa: F821

    @property
    def dim(self) -> int:
        raise NotImplementedError

    @property
    def mean(self) -> torch.Tensor:
        raise NotImplementedError

    @property
    def components(self) -> int:
        """How many centres ``centers()`` holds: 1, unless the population is a mixture. What every
        "is this a mixture?" asks."""
        return 1

    def centers(self) -> np.ndarray:
        """The component means as a float32 array of shape (K, dim); what workers receive."""
        raise NotImplementedError

    def parameters(self) -> list[torch.Tensor]:
        raise NotImplementedError

    def sample(self, n: int, rng: np.random.Generator) -> Samples:
        raise NotImplementedError

    def log_prob(self, samples: Samples) -> torch.Tensor:
        raise NotImplementedError

    def parameters_of(self, samples: Samples) -> np.ndarray:
        """Dense parameters of a few samples, shape (len(samples), dim): for inspection and tests."""
        centers = self.centers()
        noise = self.noise.block(samples.noise_index, samples.sign, self.dim)
        return centers[samples.component] + np.float32(self.sigma) * noise

    def _draw_noise(self, n: int, rng: np.random.Generator, mirrored: bool) -> tuple[np.ndarray, np.ndarray]:
        high = self.noise.max_index(self.dim)
        if mirrored:
            if n % 2:
                raise ValueError(f"mirrored sampling needs an even population size, got {n}")
            index = np.repeat(rng.integers(0, high, n // 2), 2)
            sign = np.tile(np.array([1.0, -1.0], dtype=np.float32), n // 2)
        else:
            index = rng.integers(0, high, n)
            sign = np.ones(n, dtype=np.float32)
        return index.astype(np.int64), sign
