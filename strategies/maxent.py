"""MaxEnt Evolvability ES: maximise a kernel-density entropy estimate of behaviour (eq. 3, 20)."""

import torch

from evoes.expectation import expectation
from evoes.normalize import get_normalizer
from evoes.strategies.base import Outcome, Strategy

KERNELS = ("gaussian", "authors")


class MaxEnt(Strategy):
    """J(θ) = -E_z[log E_z'[φ(B̂(z') - B̂(z))]] with a Gaussian kernel φ on normalised BCs.

    ``kernel="gaussian"`` is φ(Δ) = exp(-‖Δ‖² / (2·kernel_std²)), the paper's; ``"authors"`` is
    exp(-‖Δ‖² / kernel_std²), the authors' code. The j = i term is included in both.
    """

    name = "maxent"

    def __init__(self, *, kernel_std: float = 1.0, kernel: str = "gaussian", bc_normalizer: str = "whiten", **kwargs):
        if isinstance(kernel_std, bool) or not isinstance(kernel_std, (int, float)) or not kernel_std > 0:
            raise ValueError(f"kernel_std must be a positive number, got {kernel_std!r}")
        if kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
        get_normalizer(bc_normalizer)
        super().__init__(**kwargs)
        self.kernel_std = float(kernel_std)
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
