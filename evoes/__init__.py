"""evoes: Evolvability ES on Gymnasium environments.

Populations of neural-network policies whose random perturbations behave as diversely as
possible (Gajewski et al., "Evolvability ES"), plus Standard ES, trained with PyTorch autograd
through the nested-expectation operator ``evoes.expectation``.

Importing evoes registers its envs with Gymnasium and nothing more: each public name is imported
on first use (PEP 562), so a worker process that needs only the rollout code never imports torch.
"""

import importlib
import sys
import types

import evoes.envs  # noqa: F401 (registers the presets with Gymnasium)
from evoes.version import __version__  # noqa: F401

#: Each public name and the module that defines it.
_EXPORTS = {
    "expectation": "evoes.expectation",
    "likelihood_ratio": "evoes.expectation",
    "NoiseTable": "evoes.noise_table",
    "Population": "evoes.populations",
    "IsotropicGaussian": "evoes.populations",
    "GaussianMixture": "evoes.populations",
    "Samples": "evoes.populations",
    "Trainer": "evoes.trainer",
    "RunConfig": "evoes.run_config",
    "Execution": "evoes.run_config",
    "Episode": "evoes.episode",
    "Trajectory": "evoes.trajectory",
    "trajectory": "evoes.trajectory",
    "AskTell": "evoes.ask_tell",
    "EvaluationError": "evoes.errors",
    "InsufficientMemoryError": "evoes.errors",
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
    "export_policy": "evoes.export",
    "load_policy": "evoes.export",
    "evaluate_policy": "evoes.policy_evaluation",
    "Logger": "evoes.metrics",
    "WandbLogger": "evoes.loggers",
    "MLflowLogger": "evoes.loggers",
}

__all__ = list(_EXPORTS)


class _Package(types.ModuleType):
    """The package, whose public ``expectation`` and ``trajectory`` stay the functions when their
    submodules (of the same names) are imported: the import system sets a package's attribute to
    each submodule it loads, which would otherwise replace the function on an eager
    ``from evoes.expectation import expectation``."""

    def __setattr__(self, name, value):
        if isinstance(value, types.ModuleType) and _EXPORTS.get(name) == f"{__name__}.{name}":
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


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
