"""MaxEnt Evolvability ES: maximise a kernel-density entropy estimate of behaviour (eq. 3, 20)."""

from functools import partial

import torch
from torch.utils.checkpoint import checkpoint

from evoes.util import validation
from evoes.search.expectation import expectation
from evoes.search.normalize import get_normalizer
from evoes.strategies.base import Outcome, Strategy
from evoes.strategies.hyperparameters import Hyperparameter
from evoes.strategies.maxvar import MaxVar

KERNELS = ("gaussian", "authors")


class MaxEnt(Strategy):
    """J(θ) = -E_z[log E_z'[φ(B̂(z') - B̂(z))]] with a Gaussian kernel φ on normalised BCs.

    ``kernel="gaussian"`` is φ(Δ) = exp(-‖Δ‖² / (2·kernel_std²)), the paper's; ``"authors"`` is
    exp(-‖Δ‖² / kernel_std²), the authors' code. The j = i term is included in both.

    The N×N kernel is never held whole: the inner expectation is computed for a block of rows z at
    a time, at most ``block_entries`` kernel values, and each block is recomputed in the backward
    pass instead of being kept (at N = 10,000: 20 blocks of 524 rows, 42 MB each, where one dense
    kernel is 800 MB). Value and gradients are the dense form's; ``block_entries = None`` computes
    it dense. Blocks are larger than 32 MiB, glibc's largest mmap threshold, so each is mapped and
    unmapped whole: smaller ones, freed and allocated again block after block, fragment the heap.
    """

    name = "maxent"
    reads = ("bcs",)
    kernel_std = Hyperparameter(1.0, float, validation.finite_positive, doc="the kernel's width on the normalised BCs")
    kernel = Hyperparameter(
        "gaussian",
        str,
        partial(validation.one_of, choices=KERNELS),
        doc='"gaussian" (the paper: exp(-d²/2h²)) or "authors" (their code: exp(-d²/h²))',
    )
    bc_normalizer = MaxVar.bc_normalizer
    block_entries: int | None = 5 * 2**20

    def kernel_matrix(self, b: torch.Tensor, others: torch.Tensor | None = None) -> torch.Tensor:
        """φ(B̂(z') - B̂(z)) with z along the rows of ``b`` and z' along ``others`` (default: ``b``).

        Args:
            b: (N, D) normalised BCs of the samples z.
            others: (M, D) normalised BCs of the samples z'; None for ``b`` itself.

        Returns:
            The (N, M) kernel values.
        """
        scale = 2 * self.kernel_std**2 if self.kernel == "gaussian" else self.kernel_std**2
        return torch.cdist(b, b if others is None else others).square().div_(-scale).exp_()

    def density(self, b: torch.Tensor, log_prob: torch.Tensor) -> torch.Tensor:
        """The kernel-density estimate E_z'[φ(B̂(z') - B̂(z))] at each sample z (eq. 2), block by block.

        Args:
            b: (N, D) normalised BCs.
            log_prob: (N,) the samples' log-density, through which the gradient flows.

        Returns:
            The (N,) density at each sample, differentiable through ``expectation``.
        """
        n = b.shape[0]
        rows = self.block_rows(n)
        if rows >= n:
            return self._density_at(b, b, log_prob)
        return torch.cat(
            [
                checkpoint(
                    self._density_at,
                    b[start : start + rows],
                    b,
                    log_prob,
                    use_reentrant=False,
                    preserve_rng_state=False,
                )
                for start in range(0, n, rows)
            ]
        )

    def block_rows(self, n: int) -> int:
        """Rows z of the kernel per block: ``block_entries // n`` (at least 1, at most ``n``; ``n`` when dense)."""
        entries = validation.optional(validation.positive_int, "block_entries", self.block_entries)
        return n if entries is None else min(n, max(1, entries // n))

    def _density_at(self, rows: torch.Tensor, b: torch.Tensor, log_prob: torch.Tensor) -> torch.Tensor:
        return expectation(self.kernel_matrix(rows, b), log_prob, dim=1)  # over z′, along the columns

    def loss(self, outcome: Outcome, log_prob: torch.Tensor) -> torch.Tensor:
        b = get_normalizer(self.bc_normalizer)(outcome.bc)
        return expectation(torch.log(self.density(b, log_prob)), log_prob, dim=0)

    def loss_memory(self, population_size: int, bc_dim: int) -> int:
        """A block of at most ``block_entries`` float64 kernel values, a few alive at once
        (distances, kernel, the backward's recomputed copy), beside the base's per-sample arrays;
        and per block 10 bytes a sample: each block's N-long temporaries (the likelihood ratio,
        the weighted row) leave about that much of the heap behind, fragmented (measured: 52 MB
        over 173 blocks at N = 3·10⁴; 1.56 GB over 1,924 blocks for one update at N = 10⁵)."""
        n = population_size
        rows = self.block_rows(n)
        blocks = -(-n // rows)
        return super().loss_memory(n, bc_dim) + 4 * 8 * rows * n + (10 * n * blocks if blocks > 1 else 0)
