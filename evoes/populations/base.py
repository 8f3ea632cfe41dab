"""What every population shares: noise descriptors instead of parameter matrices."""

from dataclasses import dataclass

import numpy as np
import torch


def check_finite(name: str, values: torch.Tensor) -> None:
    """Refuse a population's initial mean(s) unless every value is finite (in float32)."""
    bad = int((~torch.isfinite(values)).sum())
    if bad:
        raise ValueError(f"{name} must be finite, got {bad} non-finite values of {values.numel()}")


def group_size(mirrored: bool) -> int:
    """The samples drawn together: a mirrored pair (+ε and -ε, one component, one env seed), or one."""
    return 2 if mirrored else 1


def groups(n: int, mirrored: bool, name: str = "n") -> int:
    """How many groups ``n`` samples make; refused unless they make whole mirrored pairs."""
    if n % group_size(mirrored):
        raise ValueError(
            f"{name} must be even with mirrored sampling (mirrored pairs need an even population size), got {n}"
        )
    return n // group_size(mirrored)


@dataclass(frozen=True)
class Samples:
    """N perturbations, each described by a noise-table offset, a sign, a component and the seed
    its env is reset with (``None`` where the caller gives the seeds, as for the means).

    Sample i has parameters ``centers[component[i]] + sigma * sign[i] * table[noise_index[i]:][:d]``.
    The population draws them in groups: a mirrored pair shares its offset, component and env
    seed, with signs +1 and -1.

    Attributes:
        noise_index: (N,) int64 offsets into the noise table.
        sign: (N,) float32 signs, +1 or -1.
        component: (N,) int64 mixture components (all 0 for one Gaussian).
        env_seed: (N,) seeds the samples' envs are reset with, or None.
    """

    noise_index: np.ndarray
    sign: np.ndarray
    component: np.ndarray
    env_seed: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.noise_index)

    def subset(self, rows) -> "Samples":
        """The samples at ``rows`` (an index array, a mask or a slice), as ``Samples``."""
        env_seed = None if self.env_seed is None else self.env_seed[rows]
        return Samples(self.noise_index[rows], self.sign[rows], self.component[rows], env_seed)


class Population:
    """A search distribution over flat parameter vectors, in the style of ``torch.distributions``.

    Subclasses hold their learnable tensors in ``parameters()`` and give a ``log_prob`` whose
    gradient needs only the descriptors. The base draws the ``Samples``, and so alone decides which
    samples are mirrored pairs sharing their noise, component and env seed; a mixture adds how a
    group's component is drawn.
    """

    sigma: float
    noise: "NoiseTable"  # noqa: F821
    mirrored: bool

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

    def log_prob(self, samples: Samples) -> torch.Tensor:
        raise NotImplementedError

    def parameters_of(self, samples: Samples) -> np.ndarray:
        """Dense parameters of a few samples, shape (len(samples), dim): for inspection and tests."""
        centers = self.centers()
        noise = self.noise.block(samples.noise_index, samples.sign, self.dim)
        return centers[samples.component] + np.float32(self.sigma) * noise

    @property
    def group_size(self) -> int:
        """The samples drawn together (see ``group_size``)."""
        return group_size(self.mirrored)

    def sample(self, n: int, rng: np.random.Generator) -> Samples:
        """``n`` samples in groups (mirrored pairs, or single samples). Each group's noise offset,
        then its component, then its env seed are drawn from ``rng``, in that order.

        Args:
            n: how many samples (even where the population is mirrored).
            rng: the generator every draw is taken from.

        Returns:
            The ``n`` samples' descriptors.

        Raises:
            ValueError: ``n`` is odd and the population is mirrored.
        """
        size, count = self.group_size, groups(n, self.mirrored)
        index = rng.integers(0, self.noise.max_index(self.dim), count)
        component = self._draw_components(count, rng)
        env_seed = rng.integers(0, 2**31 - 1, count)
        sign = np.tile(np.array([1.0, -1.0][:size], dtype=np.float32), count)
        return Samples(
            np.repeat(index, size).astype(np.int64),
            sign,
            np.repeat(component, size).astype(np.int64),
            np.repeat(env_seed, size),
        )

    def sample_exactly(self, n: int, rng: np.random.Generator) -> Samples:
        """``n`` samples, any ``n``: whole groups (mirrored pairs) are drawn, the last cut short, so
        the first ``n`` are those of the next even draw (``Trainer.sample_behaviors``)."""
        size = self.group_size
        return self.sample(-(-n // size) * size, rng).subset(np.arange(n))

    def _draw_components(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """The component of each of ``count`` groups: all 0 here, drawing nothing."""
        return np.zeros(count, dtype=np.int64)
