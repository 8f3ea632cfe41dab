"""Per-generation normalisation of fitness and behaviour characteristics (paper, S2.2)."""

import torch

from evoes.util import validation


def centered_ranks(x: torch.Tensor) -> torch.Tensor:
    """Ranks along dim 0 mapped linearly onto [-0.5, 0.5] (ties broken by order), as in Salimans et al."""
    n = x.shape[0]
    ranks = torch.empty_like(x, dtype=torch.float64)
    order = torch.argsort(x, dim=0, stable=True)
    ranks.scatter_(
        0, order, torch.arange(n, dtype=torch.float64).view(-1, *([1] * (x.dim() - 1))).expand_as(x).contiguous()
    )
    return ranks / max(n - 1, 1) - 0.5


def whiten(x: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """Zero mean and unit standard deviation per column; a constant column becomes zero."""
    centred = x - x.mean(dim=0, keepdim=True)
    std = x.std(dim=0, unbiased=False, keepdim=True)
    return centred / torch.where(std > eps, std, torch.ones_like(std))


NORMALIZERS = {"whiten": whiten, "rank": centered_ranks}


def get_normalizer(name: str):
    return NORMALIZERS[validation.one_of("bc_normalizer", name, NORMALIZERS)]
