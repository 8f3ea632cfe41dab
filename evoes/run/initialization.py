"""Where a population starts: given parameters, the policy's own initialisation, or a trained one.

``source`` reads a trained uni-modal population (a ``Trainer`` or its checkpoint) for fast
adaptation and ``GMMSplit``; ``initial_params`` checks given parameters or draws the policy's
initialisation, refusing anything that is not ``num_params`` finite float32 values.
"""

import os

import numpy as np
import torch

from evoes import checkpoint
from evoes.util import validation
from evoes.search import seeds


def source(init_from) -> dict:
    """The mean, σ, policy and observation statistics of a trained uni-modal population:
    a ``Trainer`` (anything with ``population``, ``policy`` and ``obs_stats``) or the path of its
    checkpoint."""
    if isinstance(init_from, (str, os.PathLike)):
        try:
            state = checkpoint.load(init_from)
        except checkpoint.PickleRefused as error:
            raise checkpoint.PickleRefused(
                init_from, f"{error.problem}; for init_from, pass init_from=Trainer.load(path, allow_pickle=True)"
            ) from None
        population, policy, obs, sigma = (
            state["population"],
            state["policy"],
            state["obs_stats"],
            state["population_sigma"],
        )
    elif all(hasattr(init_from, a) for a in ("population", "policy", "obs_stats", "state_dict")):
        population, policy = init_from.population.state_dict(), init_from.policy
        obs, sigma = init_from.obs_stats.state_dict(), init_from.population.sigma
    else:
        raise TypeError(f"init_from must be a Trainer or a checkpoint path, got {init_from!r}")
    if "mean" not in population:
        raise ValueError("init_from must be a uni-modal (Gaussian) population, not a mixture")
    name = f"init_from {os.fspath(init_from)}" if isinstance(init_from, (str, os.PathLike)) else "init_from"
    return {
        "mean": population["mean"].detach().clone(),
        "sigma": sigma,
        "policy": policy,
        "obs_stats": obs,
        "name": name,
    }


def start(policy, source: dict | None, init_params, preset_params, rng) -> torch.Tensor:
    """The initial mean: the trained ``source``'s, else ``init_params``, else the preset's
    ``preset_params``, else the policy's own initialisation from ``rng``."""
    if source is not None:
        if source["mean"].numel() != policy.num_params:
            raise ValueError(
                f"{source['name']} has {source['mean'].numel()} parameters but the policy has {policy.num_params}"
            )
        return source["mean"]
    return initial_params(policy, preset_params if init_params is None else init_params, rng)


def initial_params(policy, init_params, rng) -> torch.Tensor:
    """``init_params`` checked against ``policy``, or the policy's own initialisation from ``rng``."""
    if init_params is None:
        return policy_params(policy, rng)
    values = validation.float32_values("init_params", init_params)
    if len(values) != policy.num_params:
        raise ValueError(f"init_params has {len(values)} values but the policy has {policy.num_params} parameters")
    return torch.from_numpy(values.astype(np.float32))


def policy_params(policy, rng) -> torch.Tensor:
    """The policy's own initialisation, refused unless it is ``num_params`` finite values."""
    params = np.asarray(policy.initial_params(rng))
    if params.shape != (policy.num_params,):
        raise ValueError(
            f"{type(policy).__name__}.initial_params returned shape {params.shape}, not ({policy.num_params},)"
        )
    bad = int((~np.isfinite(params)).sum())
    if bad:
        raise ValueError(f"{type(policy).__name__}.initial_params returned {bad} non-finite values of {params.size}")
    return torch.from_numpy(params)


def component_params(policy, seed: int, k: int) -> torch.Tensor:
    """The policy's own initialisation for mixture component ``k``, seeded from the run's seed."""
    return policy_params(policy, seeds.component_rng(seed, k))
