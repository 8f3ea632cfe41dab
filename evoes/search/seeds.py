"""Every random stream a run's seed gives, and the spawn keys that tell them apart, in one place.

A run's seed spawns the generations' draws, the noise table's seed and the policy's initialisation
(``SeedSequence(seed).spawn(3)``); the other streams are children of the seed with their own key,
so that none of them moves another: a mixture's initial means, each mixture component's fresh
initialisation, the samples of ``sample_behaviors`` per generation, and ``EvalCallback``'s.
"""

from dataclasses import dataclass

import numpy as np

MIXTURE_KEY = 7
COMPONENT_KEY = 8
SAMPLE_BEHAVIORS_KEY = 9


@dataclass
class Streams:
    """The random streams a seed gives: the generations' draws, the noise table's seed, the
    policy's initialisation and a mixture's initial means."""

    rng: np.random.Generator
    noise_seed: int
    init_rng: np.random.Generator
    mixture_rng: np.random.Generator


def streams(seed: int) -> Streams:
    sequences = np.random.SeedSequence(seed).spawn(3)
    return Streams(
        rng=np.random.default_rng(sequences[0]),
        noise_seed=int(sequences[1].generate_state(1)[0]),
        init_rng=np.random.default_rng(sequences[2]),
        mixture_rng=child(seed, MIXTURE_KEY),
    )


def child(seed: int, *key: int) -> np.random.Generator:
    """The stream of ``seed``'s child with spawn key ``key``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


def component_rng(seed: int, k: int) -> np.random.Generator:
    """Mixture component ``k``'s fresh initialisation."""
    return child(seed, COMPONENT_KEY, k)


def sample_behaviors_rng(seed: int, generation: int) -> np.random.Generator:
    """``Trainer.sample_behaviors``'s default samples at ``generation``."""
    return child(seed, SAMPLE_BEHAVIORS_KEY, generation)


def evaluation_rng(seed: int, generation: int) -> np.random.Generator:
    """``EvalCallback``'s samples at ``generation`` (its own seed's child)."""
    return child(seed, generation)
