"""ObservationNormalization: the one value that carries the observation mean, std and clip from
the statistics to every policy, and what it does to observations."""

import pickle

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest

from evoes.rollouts.messages import ObservationNormalization
from evoes.search.observation_stats import ObservationStatistics
from evoes.policies import make_policy


def _normalization(dim=4, clip=2.0):
    rng = np.random.default_rng(0)
    return ObservationNormalization(
        rng.normal(size=dim).astype(np.float32), rng.uniform(0.5, 2, dim).astype(np.float32), clip
    )


def test_normalize_is_the_clipped_standardisation_bit_for_bit():
    normalization = _normalization()
    obs = (np.random.default_rng(1).normal(size=(6, 4)) * 10).astype(np.float32)
    seen = normalization.normalize(obs)
    expected = np.clip((obs - normalization.mean) / normalization.std, -2.0, 2.0)
    assert seen.dtype == np.float32 and np.array_equal(seen, expected)
    assert (np.abs(seen) == 2.0).any() and (np.abs(seen) < 2.0).any()


def test_the_statistics_give_their_snapshot_and_clip():
    stats = ObservationStatistics((3,), probability=0.5, clip=3.0)
    stats.merge([(10, np.array([1.0, -2.0, 0.5]), np.array([4.0, 0.001, 1.0]))])
    normalization = stats.normalization()
    mean, std = stats.snapshot()
    assert np.array_equal(normalization.mean, mean) and np.array_equal(normalization.std, std)
    assert normalization.mean.dtype == normalization.std.dtype == np.float32
    assert normalization.clip == 3.0 and not np.allclose(mean, 0)


def test_it_is_frozen_and_reaches_workers_intact():
    normalization = _normalization()
    with pytest.raises(AttributeError):
        normalization.clip = 1.0
    obs = np.linspace(-5, 5, 8, dtype=np.float32).reshape(2, 4)
    for dumps in (pickle.dumps, cloudpickle.dumps):
        copy = pickle.loads(dumps(normalization))
        assert copy.clip == normalization.clip and np.array_equal(copy.normalize(obs), normalization.normalize(obs))


def test_the_actor_acts_on_the_normalised_observation_unless_the_policy_ignores_it():
    space = gym.spaces.Box(-np.inf, np.inf, (4,), dtype=np.float32)
    actions = gym.spaces.Box(-1, 1, (2,), dtype=np.float32)
    normalization = _normalization()
    obs = np.random.default_rng(2).normal(size=(3, 4)).astype(np.float32) * 4
    mlp = make_policy("mlp", space, actions)
    params = mlp.initial_params(np.random.default_rng(3))[None, :]
    assert np.array_equal(mlp.actor(params, normalization)(obs), mlp.bind(params)(normalization.normalize(obs)))
    constant = make_policy("constant", space, actions)
    params = np.full((1, constant.num_params), 0.5, dtype=np.float32)
    assert np.array_equal(constant.actor(params, normalization)(obs[:1]), constant.bind(params)(obs[:1]))
