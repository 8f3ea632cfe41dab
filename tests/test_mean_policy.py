"""SB3's ``predict`` on a trainer's mean policy and on an exported one, and the shape check that
names the env a policy was trained on."""

import gymnasium as gym
import numpy as np
import pytest

import evoes
from evoes import GMM, MaxVar, Trainer


@pytest.fixture(scope="module")
def trained():
    trainer = Trainer(MaxVar(population_size=4, sigma=0.05), "Pendulum-v1", horizon=5, workers=0, obs_probability=1.0)
    trainer.fit(2, progress=False)
    return trainer


def observations(env_id="Pendulum-v1", n=6):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=3)
    out = [obs]
    for _ in range(n - 1):
        obs, *_ = env.step(env.action_space.sample())
        out.append(obs)
    return np.stack(out)


def test_trainer_predict_is_the_rollouts_action_single_and_batched(trained):
    batch = observations()
    mean, std = trained.obs_stats.snapshot()
    assert not np.allclose(mean, 0)  # normalisation matters
    inputs = np.clip((batch - mean) / std, -trained.obs_stats.clip, trained.obs_stats.clip)
    expected = trained.policy.bind(trained.population.centers()[:1])(inputs.astype(np.float32))
    actions, state = trained.predict(batch)
    assert state is None and actions.shape == (len(batch), 1)
    assert np.array_equal(actions, expected)
    single, state = trained.predict(batch[2], deterministic=True)
    assert state is None and single.shape == (1,) and np.array_equal(single, expected[2])


def test_exported_policy_predicts_as_the_trainer(trained, tmp_path):
    policy = evoes.load_policy(evoes.export_policy(trained, tmp_path / "policy.npz"))
    batch = observations()
    assert np.array_equal(policy.predict(batch, deterministic=True)[0], trained.predict(batch)[0])
    action, state = policy.predict(batch[0], episode_start=np.array([True]))
    assert state is None and np.array_equal(action, policy(batch[0]))


def test_predict_refuses_a_recurrent_state_and_a_non_bool_deterministic(trained):
    obs = observations(n=1)[0]
    with pytest.raises(ValueError, match="keeps no recurrent state"):
        trained.predict(obs, state=(np.zeros(3),))
    with pytest.raises(TypeError, match="deterministic"):
        trained.predict(obs, deterministic="yes")


@pytest.mark.parametrize("shape", [(4,), (2, 4), (2, 3, 1), ()])
def test_an_observation_of_another_env_is_refused_naming_the_env_and_both_shapes(trained, tmp_path, shape):
    policy = evoes.load_policy(evoes.export_policy(trained, tmp_path / "policy.npz"))
    wrong = np.zeros(shape, dtype=np.float32)
    for act in (policy, policy.predict, trained.predict):
        with pytest.raises(ValueError) as error:
            act(wrong)
        message = str(error.value)
        assert "trained on Pendulum-v1" in message and "(3,)" in message and f"shape {shape}" in message


def test_discrete_actions_are_an_int_when_called_and_an_array_from_predict(tmp_path):
    trainer = Trainer(MaxVar(population_size=4), "CartPole-v1", horizon=5, workers=0)
    policy = evoes.load_policy(evoes.export_policy(trainer, tmp_path / "policy.npz"))
    batch = observations("CartPole-v1", 4)
    assert isinstance(policy(batch[0]), int)
    action, _ = policy.predict(batch[0])
    assert isinstance(action, np.ndarray) and action.shape == () and int(action) == policy(batch[0])
    assert np.array_equal(policy.predict(batch)[0], trainer.predict(batch)[0])


def test_a_mixture_needs_its_component_named(tmp_path):
    trainer = Trainer(GMM(population_size=8, components=2), "Pendulum-v1", horizon=5, workers=0)
    obs = observations(n=1)[0]
    with pytest.raises(ValueError, match="mixture of 2 components"):
        trainer.predict(obs)
    with pytest.raises(ValueError, match="component must be in 0..1"):
        trainer.predict(obs, component=2)
    first, second = trainer.predict(obs, component=0)[0], trainer.predict(obs, component=1)[0]
    assert not np.array_equal(first, second)
