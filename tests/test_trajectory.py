"""Behaviours of the whole episode: per-step records, kept only when a behaviour declares them."""

import numpy as np
import pytest
import torch

import evoes.envs
from evoes import EvaluationError, MaxVar, Trainer, register_behavior, trajectory
from evoes.behaviors import get_behavior
from evoes.engines import GymnasiumEngine, MujocoEngine
from evoes.policies import make_policy
from evoes.rollout import Block, WorkerSpec

SEEN = {}


@trajectory(observation=(0, 2), info=("x_position",), reward=True)
def everything(episode):
    SEEN["last"] = episode
    return np.array([episode.trajectory.observed(0).max(), episode.trajectory.reward.sum()])


def _run(engine_cls, env_id, behavior, sigmas=(0.02, 0.5, 1.0), horizon=60, fitness="episode_return"):
    probe = evoes.envs.make_env(env_id)
    policy = make_policy("mlp", probe.observation_space, probe.action_space)
    rng = np.random.default_rng(0)
    center = policy.initial_params(rng)
    params = np.stack([center + np.float32(s) * rng.standard_normal(center.shape, dtype=np.float32) for s in sigmas])
    spec = WorkerSpec(env_factory=lambda: evoes.envs.make_env(env_id), env_name=env_id, policy=policy,
                      behavior=get_behavior(behavior), behavior_name=str(behavior), fitness=get_behavior(fitness),
                      fitness_name=fitness, noise_size=1, noise_seed=0, horizon=horizon, block_size=len(sigmas))
    dim = policy.obs_dim
    block = Block(generation=0, index=np.arange(len(sigmas)), params=params.astype(np.float32),
                  env_seeds=np.arange(3, 3 + len(sigmas)), record=np.zeros(len(sigmas), bool),
                  obs_mean=np.zeros(dim, np.float32), obs_std=np.ones(dim, np.float32), obs_clip=5.0)
    return engine_cls(spec).run(block)


@pytest.mark.parametrize("env_id, behavior", [("evoes/HalfCheetah-v5", "max_x"), ("evoes/Ant-v5", "mean_xy"),
                                              ("evoes/Ant-v5", everything)])
def test_trajectory_behaviours_are_identical_on_both_engines(env_id, behavior):
    ours, theirs = _run(MujocoEngine, env_id, behavior), _run(GymnasiumEngine, env_id, behavior)
    assert np.array_equal(ours.bc, theirs.bc) and np.array_equal(ours.fitness, theirs.fitness)
    assert np.isfinite(ours.bc).all()


def test_the_trajectory_holds_each_step_and_agrees_with_the_episode():
    for engine in (GymnasiumEngine, MujocoEngine):
        _run(engine, "evoes/HalfCheetah-v5", everything, sigmas=(0.02,), horizon=25)
        episode = SEEN["last"]
        t = episode.trajectory
        assert t.observation.shape == (26, 2) and t.reward.shape == (25,) and t.info["x_position"].shape == (25,)
        assert np.isclose(t.reward.sum(), episode.total_return, rtol=0, atol=1e-9)
        assert t.observation[-1, 0] == np.float32(episode.observation[0])
        assert t.info["x_position"][-1] == episode.info["x_position"]
        with pytest.raises(KeyError, match="observation entry 1 was not recorded"):
            t.observed(1)


def test_max_x_is_at_least_the_final_x():
    final = _run(MujocoEngine, "evoes/HalfCheetah-v5", "final_x").bc
    farthest = _run(MujocoEngine, "evoes/HalfCheetah-v5", "max_x").bc
    assert (farthest >= final).all() and (farthest > final).any()


def test_nothing_is_recorded_when_no_behaviour_asks():
    register_behavior("trajectory_test_plain", lambda episode: SEEN.__setitem__("plain", episode) or np.zeros(1), overwrite=True)
    _run(MujocoEngine, "evoes/HalfCheetah-v5", "trajectory_test_plain", sigmas=(0.02,), horizon=5)
    assert SEEN["plain"].trajectory is None


def test_backends_give_the_same_trajectory_behaviours():
    runs = []
    for workers in (0, 2):
        with Trainer(MaxVar(population_size=8, sigma=0.05), "evoes/HalfCheetah-v5", behavior="max_x", horizon=20,
                     seed=2, workers=workers, block_size=3) as trainer:
            trainer.fit(2, progress=False)
            runs.append((trainer.population.mean.clone(), trainer.last_result.bc.copy()))
    assert torch.equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


@pytest.mark.parametrize("kwargs, error", [({"observation": (-1,)}, ValueError), ({"observation": (1.5,)}, TypeError),
                                           ({"info": (3,)}, TypeError), ({"reward": "yes"}, TypeError)])
def test_bad_declarations_are_refused(kwargs, error):
    with pytest.raises(error):
        trajectory(**kwargs)


def test_a_missing_info_key_or_observation_entry_names_the_env_and_sample():
    @trajectory(info=("no_such_key",))
    def missing(episode):
        return np.zeros(1)

    with pytest.raises(EvaluationError, match="info key 'no_such_key'.*sample 0"):
        _run(GymnasiumEngine, "evoes/HalfCheetah-v5", missing, horizon=3)

    @trajectory(observation=(500,))
    def too_far(episode):
        return np.zeros(1)

    with pytest.raises(ValueError, match="observation entries \\[500\\]"):
        _run(MujocoEngine, "evoes/HalfCheetah-v5", too_far, horizon=3)
