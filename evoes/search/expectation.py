"""The expectation node of a nested stochastic computation graph (paper, S4)."""

import torch


def likelihood_ratio(log_prob: torch.Tensor) -> torch.Tensor:
    """L(z) = p(z; ξ) / p(z; ξ'), evaluated at ξ' = ξ: equal to 1, with gradient ∇ log p (eq. 13–15)."""
    return torch.exp(log_prob - log_prob.detach())


def expectation(values: torch.Tensor, log_prob: torch.Tensor, dim: int = 0) -> torch.Tensor:
    """Estimate E_z[values] from samples z, differentiably (eq. 12).

    The forward value is the sample mean of ``values`` along ``dim``. The gradient is the
    likelihood-ratio (score-function) estimate: it flows through ``log_prob`` (the samples'
    log-density under the distribution being optimised) and through ``values`` themselves, so
    nested expectations such as E_z[log E_z'[k(z, z')]] are written by composing calls.

    Args:
        values: the quantity whose expectation is estimated, one entry per sample along ``dim``.
        log_prob: the samples' log-density; broadcasts against ``values``, and a 1-D
            ``log_prob`` is laid along ``dim``.
        dim: the samples' dimension of ``values``.

    Returns:
        The mean of ``values`` along ``dim``, whose gradient is the likelihood-ratio estimate.

    Raises:
        TypeError: ``values`` or ``log_prob`` is not a torch tensor.
        ValueError: a 1-D ``log_prob`` holds another number of samples than ``values`` along ``dim``.
    """
    if not isinstance(values, torch.Tensor) or not isinstance(log_prob, torch.Tensor):
        raise TypeError("expectation: values and log_prob must be torch tensors")
    dim = dim % values.dim()
    if log_prob.dim() == 1 and values.dim() > 1:
        if log_prob.shape[0] != values.shape[dim]:
            raise ValueError(
                f"expectation: log_prob has {log_prob.shape[0]} samples but values has "
                f"{values.shape[dim]} along dim {dim}"
            )
        shape = [1] * values.dim()
        shape[dim] = -1
        log_prob = log_prob.view(shape)
    return (values * likelihood_ratio(log_prob)).mean(dim)
