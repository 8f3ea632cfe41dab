"""evoes: Evolvability ES on Gymnasium environments.

Populations of neural-network policies whose random perturbations behave as diversely as
possible (Gajewski et al., "Evolvability ES"), plus Standard ES, trained with PyTorch autograd
through the nested-expectation operator ``evoes.expectation``.

Importing evoes registers its envs with Gymnasium and nothing more: each public name is imported
on first use (PEP 562), so a worker process that needs only the rollout code never imports torch.
"""

import importlib

import evoes.envs  # noqa: F401 (registers the presets with Gymnasium)
from evoes.version import __version__  # noqa: F401

#: Each public name and the module that defines it.
_EXPORTS = {
    "expectation": "evoes.search.expectation",
    "likelihood_ratio": "evoes.search.expectation",
    "NoiseTable": "evoes.search.noise_table",
    "Population": "evoes.populations",
    "IsotropicGaussian": "evoes.populations",
    "GaussianMixture": "evoes.populations",
    "Samples": "evoes.populations",
    "Trainer": "evoes.run.trainer",
    "RunConfig": "evoes.run.run_config",
    "Execution": "evoes.run.run_config",
    "Episode": "evoes.rollouts.episode",
    "Trajectory": "evoes.rollouts.trajectory",
    "trajectory": "evoes.rollouts.trajectory",
    "AskTell": "evoes.search.ask_tell",
    "EvaluationError": "evoes.util.errors",
    "InsufficientMemoryError": "evoes.util.errors",
    "CheckpointError": "evoes.checkpoint",
    "register_policy": "evoes.policies",
    "Strategy": "evoes.strategies",
    "StandardES": "evoes.strategies",
    "MaxVar": "evoes.strategies",
    "MaxEnt": "evoes.strategies",
    "GMM": "evoes.strategies",
    "GMMSplit": "evoes.strategies",
    "NoveltyES": "evoes.strategies",
    "NSRES": "evoes.strategies",
    "QualityEvolvability": "evoes.strategies",
    "get_strategy": "evoes.strategies",
    "register_strategy": "evoes.strategies",
    "get_behavior": "evoes.behaviors",
    "register_behavior": "evoes.behaviors",
    "export_policy": "evoes.outputs.export",
    "load_policy": "evoes.outputs.export",
    "evaluate_policy": "evoes.outputs.policy_evaluation",
    "Logger": "evoes.outputs.metrics",
    "WandbLogger": "evoes.outputs.loggers",
    "MLflowLogger": "evoes.outputs.loggers",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    """A public name, or a submodule (``evoes.checkpoint``), imported on first access."""
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
    elif not name.startswith("__"):
        try:
            value = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as error:
            if error.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})
