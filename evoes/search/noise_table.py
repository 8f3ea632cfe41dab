"""A shared table of Gaussian noise: perturbations are described by an offset into it."""

from functools import lru_cache

import numpy as np

from evoes.util import validation


def table_size(given: int | None, num_params: int) -> int:
    """``given``, else the default table: 1,000 values a parameter within [2**20, 2**25], and at
    least 4 a parameter; refused if smaller than the parameters."""
    size = given or max(min(max(1000 * num_params, 2**20), 2**25), 4 * num_params)
    if size < num_params:
        raise ValueError(f"noise_table_size must be at least the policy's {num_params} parameters, got {size}")
    return size


@lru_cache(maxsize=2)
def _values(size: int, seed: int) -> np.ndarray:
    """The table's values for (``size``, ``seed``), built once a process and read-only, so every
    table of the same (size, seed) shares one array: the default 2**25 values take 1-2 s to draw
    and 128 MiB to hold. The two most recent tables are kept."""
    values = np.random.default_rng(seed).standard_normal(size, dtype=np.float32)
    values.setflags(write=False)
    return values


class NoiseTable:
    """``size`` standard-normal float32 values generated from ``seed``.

    A perturbation of dimension d is the slice ``table[index : index + d]`` (times a sign), as in
    Salimans et al.: every process that knows (seed, size) rebuilds the same table, so only
    integers travel between the driver and the workers. ``values`` is read-only and shared by every
    table of the same (size, seed) in the process.

    Args:
        size: how many values the table holds (a positive int).
        seed: the seed they are generated from (a non-negative int).

    Raises:
        TypeError: ``size`` or ``seed`` is not an integer.
        ValueError: ``size`` is not positive or ``seed`` is negative.
    """

    def __init__(self, size: int, seed: int):
        self.size = validation.positive_int("noise table size", size)
        self.seed = validation.non_negative_int("noise table seed", seed)
        self.values = _values(self.size, self.seed)

    @classmethod
    def from_values(cls, values: np.ndarray, seed: int) -> "NoiseTable":
        """The table over existing ``values`` (no copy): for instance a read-only array that a
        Ray actor reads from its node's shared object store, one copy for all the node's actors.

        Args:
            values: the table's values, a non-empty 1-D float32 array.
            seed: the seed they were generated from, kept for pickling the table.

        Returns:
            A ``NoiseTable`` whose ``values`` is ``values`` itself.

        Raises:
            ValueError: ``values`` is not a non-empty 1-D float32 array.
        """
        values = np.asarray(values)
        if values.dtype != np.float32 or values.ndim != 1 or len(values) < 1:
            raise ValueError(
                f"noise values must be a non-empty 1-D float32 array, got {values.dtype} of shape {values.shape}"
            )
        table = cls.__new__(cls)
        table.size, table.seed, table.values = len(values), int(seed), values
        return table

    def max_index(self, dim: int) -> int:
        """How many offsets start a slice of ``dim`` values (offsets ``0 .. size - dim``).

        Raises:
            ValueError: the table holds fewer than ``dim`` values.
        """
        if dim > self.size:
            raise ValueError(f"noise table of {self.size} values is smaller than the {dim} parameters")
        return self.size - dim + 1

    def get(self, index: int, dim: int) -> np.ndarray:
        """The perturbation at offset ``index``: a view of ``dim`` values, no copy.

        Args:
            index: its offset into the table.
            dim: its length, the policy's parameter count.

        Returns:
            ``values[index : index + dim]``.
        """
        return self.values[index : index + dim]

    def block(self, indices: np.ndarray, signs: np.ndarray, dim: int) -> np.ndarray:
        """Stacked perturbations, shape (len(indices), dim), float32.

        Args:
            indices: each perturbation's offset into the table.
            signs: each one's sign (+1 or -1; a mirrored pair shares an offset).
            dim: their length, the policy's parameter count.

        Returns:
            Row i is ``signs[i] * values[indices[i] : indices[i] + dim]``.
        """
        out = np.empty((len(indices), dim), dtype=np.float32)
        for row, (index, sign) in enumerate(zip(indices, signs)):
            np.multiply(self.values[index : index + dim], sign, out=out[row])
        return out

    def weighted_sum(self, indices: np.ndarray, weights: np.ndarray, dim: int) -> np.ndarray:
        """Σᵢ wᵢ · table[indᵢ : indᵢ + d] in float64, visiting each distinct offset once.

        Args:
            indices: each perturbation's offset into the table.
            weights: each one's weight (a sign folded in).
            dim: their length d.

        Returns:
            The (d,) float64 sum.
        """
        unique, inverse = np.unique(indices, return_inverse=True)
        coefficients = np.zeros(len(unique), dtype=np.float64)
        np.add.at(coefficients, inverse, weights)
        total = np.zeros(dim, dtype=np.float64)
        for index, coefficient in zip(unique, coefficients):
            if coefficient != 0.0:
                total += coefficient * self.values[index : index + dim]
        return total

    def squared_norms(self, indices: np.ndarray, dim: int) -> np.ndarray:
        """‖table[indᵢ : indᵢ + d]‖² for each index, in float64, visiting each distinct offset once.

        Args:
            indices: each perturbation's offset into the table.
            dim: their length d.

        Returns:
            One squared norm per index, (N,) float64.
        """
        unique, inverse = np.unique(np.asarray(indices, dtype=np.int64), return_inverse=True)
        norms = np.array([np.dot(self.values[i : i + dim], self.values[i : i + dim]) for i in unique], dtype=np.float64)
        return norms[inverse]

    def dots(self, indices: np.ndarray, vectors: np.ndarray) -> np.ndarray:
        """table[indᵢ : indᵢ + d] · v_k for each index and each row of ``vectors`` (K, d): (N, K) float64.

        Args:
            indices: each perturbation's offset into the table (N of them).
            vectors: the (K, d) rows to take dot products with; d is the perturbations' length.

        Returns:
            The (N, K) float64 dot products.
        """
        dim = vectors.shape[1]
        unique, inverse = np.unique(np.asarray(indices, dtype=np.int64), return_inverse=True)
        products = np.array([vectors @ self.values[i : i + dim] for i in unique], dtype=np.float64).reshape(
            len(unique), -1
        )
        return products[inverse]

    def __getstate__(self):
        return {"size": self.size, "seed": self.seed}

    def __setstate__(self, state):
        self.__init__(state["size"], state["seed"])
