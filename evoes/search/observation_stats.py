"""Running observation statistics for input normalisation, kept in SB3's ``RunningMeanStd``."""

import numpy as np
from stable_baselines3.common.running_mean_std import RunningMeanStd

from evoes.util import validation
from evoes.rollouts.messages import ObservationNormalization


class ObservationStatistics:
    """Mean and std of the states seen in a random subset of rollouts (paper, S2.2).

    Each rollout is recorded with ``probability`` (0.01 in the paper). Workers return the moments
    of the recorded rollouts; the driver merges them in sample order after each generation, so the
    statistics never depend on worker timing. Policies see ``clip((obs - mean) / std, ±clip)`` with
    ``std = sqrt(max(var, min_var))``, the values fixed at the start of the generation.
    """

    def __init__(self, shape, probability: float = 0.01, clip: float = 5.0, min_var: float = 1e-2):
        probability = validation.probability("obs_probability", probability)
        clip = validation.finite_positive("obs_clip", clip)
        self.shape = tuple(shape)
        self.probability = float(probability)
        self.clip = float(clip)
        self.min_var = float(min_var)
        self.rms = RunningMeanStd(shape=self.shape)

    def snapshot(self) -> tuple[np.ndarray, np.ndarray]:
        """The mean and std policies see now, float32."""
        mean = self.rms.mean.astype(np.float32)
        std = np.sqrt(np.maximum(self.rms.var, self.min_var)).astype(np.float32)
        return mean, std

    def normalization(self) -> ObservationNormalization:
        """The normalisation policies see now: ``snapshot``'s mean and std, and ``clip``."""
        return ObservationNormalization(*self.snapshot(), self.clip)

    def merge(self, moments) -> None:
        """Fold in per-rollout (count, mean, var) triples, in the order given."""
        for count, mean, var in moments:
            if count > 0:
                self.rms.update_from_moments(np.asarray(mean), np.asarray(var), float(count))

    @property
    def count(self) -> float:
        return float(self.rms.count)

    def state_dict(self) -> dict:
        return {"mean": self.rms.mean.copy(), "var": self.rms.var.copy(), "count": self.rms.count}

    def load_state_dict(self, state: dict) -> None:
        self.rms.mean = np.array(state["mean"], dtype=np.float64)
        self.rms.var = np.array(state["var"], dtype=np.float64)
        self.rms.count = state["count"]
