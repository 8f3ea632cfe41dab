"""What ``env`` may be: gymnasium vector envs are taken as the one env they batch, or refused
before training with what to pass instead; an unknown id gets the close ones."""

import re

import gymnasium as gym
import numpy as np
import pytest

import evoes
from evoes import MaxVar, Trainer
from evoes.envs.resolve import resolve_env


def test_a_make_vec_env_trains_as_its_id_and_kwargs():
    vector = gym.make_vec("Pendulum-v1", num_envs=3, g=9.0)
    trainer = Trainer(MaxVar(population_size=4), vector, horizon=5, workers=0)
    by_id = Trainer(MaxVar(population_size=4), "Pendulum-v1", env_kwargs={"g": 9.0}, horizon=5, workers=0)
    assert (trainer.env_id, trainer.env_kwargs) == ("Pendulum-v1", {"g": 9.0})
    strip = lambda history: [{k: v for k, v in r.items() if k != "seconds"} for r in history]  # noqa: E731
    assert strip(trainer.fit(2, progress=False)) == strip(by_id.fit(2, progress=False))
    vector.close()


def test_a_make_vec_env_keeps_the_engine_of_its_id_and_none_of_the_registered_kwargs():
    vector = gym.make_vec("evoes/HalfCheetah-v5", num_envs=2)
    resolved = resolve_env(vector)
    assert (resolved.env_id, resolved.env_kwargs, resolved.instance) == ("evoes/HalfCheetah-v5", {}, None)
    assert Trainer(MaxVar(population_size=4), vector, horizon=3, workers=0).engine == "mujoco"
    custom = gym.make_vec("CartPole-v1", num_envs=2, vectorization_mode="vector_entry_point")
    assert resolve_env(custom).env_kwargs == {}
    vector.close()


def test_a_vector_env_with_per_env_wrappers_trains_on_the_factory_of_its_first_env():
    vector = gym.make_vec(
        "Pendulum-v1", num_envs=2, vectorization_mode="sync", wrappers=[gym.wrappers.TimeAwareObservation]
    )
    resolved = resolve_env(vector)
    assert resolved.env_id is None and resolved.factory is vector.env_fns[0]
    trainer = Trainer(MaxVar(population_size=4), vector, horizon=3, workers=0)
    assert trainer.policy.obs_dim == 4  # the wrapper's time feature is in
    record = trainer.step()
    assert np.isfinite(record["fitness_max"])
    by_hand = gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1")] * 2)
    assert resolve_env(by_hand).factory is by_hand.env_fns[0]
    vector.close()


def test_a_vector_wrapper_is_refused_before_training_saying_what_to_pass():
    wrapped = gym.wrappers.vector.NormalizeObservation(
        gym.make_vec("Pendulum-v1", num_envs=2, vectorization_mode="sync")
    )
    with pytest.raises(
        ValueError, match="NormalizeObservation is a vector wrapper.*pass the env id, or a factory of one env"
    ):
        Trainer(MaxVar(population_size=4), wrapped)
    with pytest.raises(ValueError, match="NormalizeObservation is a vector wrapper"):
        evoes.evaluate_policy(Trainer(MaxVar(population_size=4), "Pendulum-v1", workers=0), wrapped)


class Batch(gym.vector.VectorEnv):
    """A vector env of its own, with no id and no env_fns."""

    def __init__(self, num_envs=2):
        self.num_envs = num_envs
        self.single_observation_space = gym.spaces.Box(-1, 1, (2,))
        self.single_action_space = gym.spaces.Box(-1, 1, (1,))


def test_a_vector_env_without_an_id_or_factories_is_refused():
    with pytest.raises(ValueError, match="Batch is a vector env that evoes cannot take one env from.*pass the env id"):
        Trainer(MaxVar(population_size=4), Batch())


def test_an_id_registered_only_for_make_vec_is_refused():
    gym.register("test/VectorOnly-v0", vector_entry_point="gymnasium.envs.classic_control.cartpole:CartPoleVectorEnv")
    try:
        with pytest.raises(
            ValueError, match="test/VectorOnly-v0 is registered only as a vector env.*register an entry_point"
        ):
            Trainer(MaxVar(population_size=4), "test/VectorOnly-v0")
    finally:
        del gym.registry["test/VectorOnly-v0"]


@pytest.mark.parametrize(
    "env_id, close",
    [("evoes/HalfCheeta-v5", "evoes/HalfCheetah-v5"), ("evoes/Ant-v4", "evoes/Ant-v5"), ("CartPole-v9", "CartPole-v1")],
)
def test_an_unknown_env_id_suggests_the_close_ones(env_id, close):
    with pytest.raises(
        ValueError, match=f"unknown env id {re.escape(repr(env_id))}; did you mean .*{re.escape(repr(close))}"
    ):
        Trainer(MaxVar(population_size=4), env_id)


def test_an_env_id_unlike_any_says_how_to_register_one():
    with pytest.raises(ValueError, match=r"unknown env id 'zzzz'; an id must be registered with gymnasium"):
        Trainer(MaxVar(population_size=4), "zzzz")
