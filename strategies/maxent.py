"""MaxEnt Evolvability ES: maximise a kernel-density entropy estimate of behaviour (eq. 3, 20)."""

import torch

from evoes import validation
from evoes.expectation import expectation
from evoes.normalize import NORMALIZERS, get_normalizer
from evoes.strategies.base import Outcome, Strategy

KERNELS = ("gaussian", "authors")
KERNEL_BLOCK_ROWS = 1024  # rows of the N×N kernel held at once


class MaxEnt(Strategy):
    """J(θ) = -E_z[log E_z'[φ(B̂(z') - B̂(z))]] with a Gaussian kernel φ on normalised BCs.

    ``kernel="gaussian"`` is φ(Δ) = exp(-‖Δ‖² / (2·kernel_std²)), the paper's; ``"authors"`` is
    exp(-‖Δ‖² / kernel_std²), the authors' code. The j = i term is included in both.
    """

    name = "maxent"

    def __init__(self, *, kernel_std: float = 1.0, kernel: str = "gaussian", bc_normalizer: str = "whiten", **kwargs):
        kernel_std = validation.finite_positive("kernel_std", kernel_std)
        kernel = validation.one_of("kernel", kernel, KERNELS)
        bc_normalizer = validation.one_of("bc_normalizer", bc_normalizer, NORMALIZERS)
        super().__init__(**kwargs)
        self.kernel_std = kernel_std
        self.kernel = kernel
        self.bc_normalizer = bc_normalizer

    def kernel_matrix(self, b: torch.Tensor) -> torch.Tensor:
        squared = torch.cdist(b, b).square()
        scale = 2 * self.kernel_std**2 if self.kernel == "gaussian" else self.kernel_std**2
        return torch.exp(-squared / scale)

    def loss(self, outcome: Outcome, log_prob: torch.Tensor) -> torch.Tensor:
        b = get_normalizer(self.bc_normalizer)(outcome.bc)
        density = expectation(self.kernel_matrix(b), log_prob, dim=1)
        return expectation(torch.log(density), log_prob, dim=0)

    def loss_memory(self, population_size: int, bc_dim: int) -> int:
        """Blocks of ``KERNEL_BLOCK_ROWS`` × N float64 kernel values, a few alive at once
        (distances, kernel, the backward's copy), beside the base's per-sample arrays."""
        rows = min(population_size, KERNEL_BLOCK_ROWS)
        return super().loss_memory(population_size, bc_dim) + 4 * 8 * rows * population_size
