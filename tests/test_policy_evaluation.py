"""``evoes.evaluate_policy``: the returns a plain ``predict`` loop gets, as SB3 returns them."""

import gymnasium as gym
import numpy as np
import pytest

import evoes
from evoes import MaxVar, Trainer


@pytest.fixture(scope="module")
def trained():
    trainer = Trainer(MaxVar(population_size=4, sigma=0.05), "Pendulum-v1", horizon=15, workers=0, obs_probability=1.0)
    trainer.fit(2, progress=False)
    return trainer


def loop(policy, env, seeds, horizon):
    """Each episode by hand, through SB3's ``predict``: its return, length and final observation."""
    out = []
    for seed in seeds:
        obs, _ = env.reset(seed=int(seed))
        total, steps, done = 0.0, 0, False
        while not done and steps < horizon:
            action, _ = policy.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            total, steps, done = total + float(reward), steps + 1, terminated or truncated
        out.append((total, steps, obs))
    return out


def test_mean_and_std_are_those_of_a_predict_loop(trained):
    seeds = np.random.default_rng(7).integers(0, 2**31 - 1, 4)
    episodes = loop(trained, gym.make("Pendulum-v1"), seeds, horizon=15)
    returns = [e[0] for e in episodes]
    mean, std = evoes.evaluate_policy(trained, "Pendulum-v1", n_episodes=4, seed=7)
    assert mean == pytest.approx(np.mean(returns), rel=1e-5) and std == pytest.approx(np.std(returns), rel=1e-4)
    assert std > 0  # the episodes differ, so the seeds do

    rewards, lengths, bcs = evoes.evaluate_policy(
        trained, n_episodes=4, seed=7, return_episode_rewards=True, return_bcs=True
    )
    assert rewards == pytest.approx(returns, rel=1e-5) and lengths == [15] * 4
    assert bcs.shape == (4, 3) and np.allclose(bcs, [e[2] for e in episodes], atol=1e-5)


def test_an_exported_policy_evaluates_on_its_own_env_and_horizon(trained, tmp_path):
    policy = evoes.load_policy(evoes.export_policy(trained, tmp_path / "policy.npz"))
    assert policy.horizon == 15
    assert evoes.evaluate_policy(policy, n_episodes=3, seed=1) == evoes.evaluate_policy(trained, n_episodes=3, seed=1)
    instance = gym.make("Pendulum-v1")
    assert evoes.evaluate_policy(policy, instance, n_episodes=3, seed=1) == pytest.approx(
        evoes.evaluate_policy(policy, n_episodes=3, seed=1)
    )
    rewards, lengths = evoes.evaluate_policy(policy, n_episodes=2, horizon=4, return_episode_rewards=True)
    assert lengths == [4, 4]


def test_the_same_call_gives_the_same_numbers_and_another_seed_others(trained):
    first = evoes.evaluate_policy(trained, n_episodes=3, seed=2)
    assert evoes.evaluate_policy(trained, n_episodes=3, seed=2) == first
    assert evoes.evaluate_policy(trained, n_episodes=3, seed=3) != first


def test_a_wrong_env_and_wrong_arguments_are_refused_in_words(trained, tmp_path):
    policy = evoes.load_policy(evoes.export_policy(trained, tmp_path / "policy.npz"))
    with pytest.raises(
        ValueError, match=r"env CartPole-v1 gives observations of shape \(4,\).*trained on Pendulum-v1.*\(3,\)"
    ):
        evoes.evaluate_policy(policy, "CartPole-v1")
    with pytest.raises(ValueError, match="env MountainCarContinuous-v0 gives observations of shape \\(2,\\)"):
        evoes.evaluate_policy(trained, "MountainCarContinuous-v0")
    with pytest.raises(TypeError, match="must be an evoes Trainer or a loaded policy"):
        evoes.evaluate_policy(object(), "Pendulum-v1")
    with pytest.raises(ValueError, match="n_episodes"):
        evoes.evaluate_policy(trained, n_episodes=0)
    with pytest.raises(ValueError, match="component= chooses"):
        evoes.evaluate_policy(policy, component=0)


def test_discrete_and_mujoco_envs_evaluate(tmp_path):
    trainer = Trainer(MaxVar(population_size=4), "CartPole-v1", horizon=30, workers=0)
    mean, std = evoes.evaluate_policy(trainer, n_episodes=2)
    assert 1 <= mean <= 30
    cheetah = Trainer(MaxVar(population_size=4), "evoes/HalfCheetah-v5", horizon=5, workers=0)
    mean, std, bcs = evoes.evaluate_policy(cheetah, n_episodes=2, return_bcs=True)
    assert np.isfinite(mean) and bcs.shape[0] == 2
    gymnasium_engine = evoes.evaluate_policy(cheetah, n_episodes=2, return_bcs=True, engine="gymnasium")
    assert gymnasium_engine[0] == pytest.approx(mean, rel=1e-4, abs=1e-6)
