"""Behaviours of the whole episode: per-step records, kept only when a behaviour declares them."""

import gymnasium as gym
import numpy as np
import pytest
import torch

import evoes.envs
from evoes import EvaluationError, MaxVar, Trainer, register_behavior, trajectory
from evoes.behaviors import get_behavior
from evoes.engines import GymnasiumEngine, MujocoEngine
from evoes.policies import make_policy
from evoes.rollouts.messages import Block, ObservationNormalization, WorkerSpec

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
    spec = WorkerSpec(
        env_factory=lambda: evoes.envs.make_env(env_id),
        env_name=env_id,
        policy=policy,
        behavior=get_behavior(behavior),
        behavior_name=str(behavior),
        fitness=get_behavior(fitness),
        fitness_name=fitness,
        noise_size=1,
        noise_seed=0,
        horizon=horizon,
        block_size=len(sigmas),
    )
    dim = policy.obs_dim
    block = Block(
        generation=0,
        index=np.arange(len(sigmas)),
        params=params.astype(np.float32),
        env_seeds=np.arange(3, 3 + len(sigmas)),
        record=np.zeros(len(sigmas), bool),
        normalization=ObservationNormalization(np.zeros(dim, np.float32), np.ones(dim, np.float32), 5.0),
    )
    return engine_cls(spec).run(block)


@pytest.mark.parametrize(
    "env_id, behavior", [("evoes/HalfCheetah-v5", "max_x"), ("evoes/Ant-v5", "mean_xy"), ("evoes/Ant-v5", everything)]
)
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
    register_behavior(
        "trajectory_test_plain", lambda episode: SEEN.__setitem__("plain", episode) or np.zeros(1), overwrite=True
    )
    _run(MujocoEngine, "evoes/HalfCheetah-v5", "trajectory_test_plain", sigmas=(0.02,), horizon=5)
    assert SEEN["plain"].trajectory is None


def test_backends_give_the_same_trajectory_behaviours():
    runs = []
    for workers in (0, 2):
        with Trainer(
            MaxVar(population_size=8, sigma=0.05),
            "evoes/HalfCheetah-v5",
            behavior="max_x",
            horizon=20,
            seed=2,
            workers=workers,
            block_size=3,
            noise_table_size=400_000,
        ) as trainer:
            trainer.fit(2, progress=False)
            runs.append((trainer.population.mean.clone(), trainer.last_result.bc.copy()))
    assert torch.equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


@pytest.mark.parametrize(
    "kwargs, error",
    [
        ({"observation": (-1,)}, ValueError),
        ({"observation": (1.5,)}, TypeError),
        ({"info": (3,)}, TypeError),
        ({"reward": "yes"}, TypeError),
    ],
)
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


# -- a declaration, and what the env's info holds, are the user's: named as such ------------
@pytest.mark.parametrize(
    "kwargs, error, words",
    [
        (
            {"info": 123},
            TypeError,
            "trajectory(info=...) must be an info key (a str) or a list or tuple of them, got 123 (int)",
        ),
        ({"info": b"x_position"}, TypeError, "trajectory(info=...) must be an info key"),
        ({"info": {"x_position": 1}}, TypeError, "trajectory(info=...) must be an info key"),
        ({"info": [""]}, ValueError, "trajectory info[0] must be a non-empty info key"),
        ({"info": ("x", 4)}, TypeError, "trajectory info[1] must be a string"),
        (
            {"observation": "0"},
            TypeError,
            "trajectory(observation=...) must be an observation index (an int) or a list or tuple",
        ),
        ({"observation": 1.0}, TypeError, "trajectory(observation=...) must be an observation index"),
        ({"observation": (0, True)}, TypeError, "trajectory observation[1] must be an integer"),
    ],
)
def test_a_declaration_that_is_not_what_it_should_be_is_refused_by_name(kwargs, error, words):
    with pytest.raises(error) as caught:
        trajectory(**kwargs)
    assert words in str(caught.value), str(caught.value)


def test_one_observation_index_or_info_key_on_its_own_is_a_declaration():
    assert (
        trajectory(observation=2, info="x")(lambda e: 0).trajectory_needs
        == trajectory(observation=(2,), info=("x",))(lambda e: 0).trajectory_needs
    )


class InfoEnv(gym.Env):
    """Four-step episodes whose info holds ``values[t]`` under ``"mode"`` at step t."""

    def __init__(self, values):
        self.values = values
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(3, np.float32), {}

    def step(self, action):
        value = self.values[min(self.t, len(self.values) - 1)]
        self.t += 1
        return np.zeros(3, np.float32), 0.0, False, self.t >= 4, {"mode": value}


@trajectory(info="mode")
def mode_seen(episode):
    return np.array([episode.trajectory.info["mode"].sum()])


@pytest.mark.parametrize(
    "values, words",
    [
        (["fast"], "returned info['mode'] = 'fast' (str) in step 0, not a real number"),
        ([1.0, 2.0, "3"], "returned info['mode'] = '3' (str) in step 2, not a real number"),
        ([1.0, None], "returned info['mode'] = None (NoneType) in step 1, not a real number"),
        (
            [1.0, [1.0, 2.0]],
            "returned info['mode'] = [1.0, 2.0] (list) in step 1, of shape (2,), where earlier steps' were ()",
        ),
        ([1.0, 2j], "returned info['mode'] = 2j (complex) in step 1, not a real number"),
    ],
)
def test_an_info_value_a_behaviour_records_that_is_not_a_number_names_env_generation_and_sample(values, words):
    trainer = Trainer(
        MaxVar(population_size=4, sigma=0.1),
        lambda: InfoEnv(values),
        policy="linear",
        behavior=mode_seen,
        workers=0,
        noise_table_size=2**14,
    )
    with pytest.raises(EvaluationError) as caught:
        trainer.fit(1, progress=False)
    message = str(caught.value)
    assert message.startswith("env InfoEnv: ") and words in message and "@trajectory(info=...)" in message, message
    assert "at generation 0, sample 0" in message and caught.value.generation == 0 and caught.value.sample == 0
    good = Trainer(
        MaxVar(population_size=4, sigma=0.1),
        lambda: InfoEnv([1, 2.5, np.float32(3)]),
        policy="linear",
        behavior=mode_seen,
        workers=0,
        noise_table_size=2**14,
    )
    assert good.fit(1, progress=False)[0]["bc_max"] == [1 + 2.5 + 3 + 3]


def test_observation_entries_past_the_observation_are_refused_when_the_trainer_is_built():
    @trajectory(observation=(2, 500))
    def too_far(episode):
        return np.zeros(1)

    with pytest.raises(
        ValueError,
        match=r"behaviour 'too_far' declares observation entries \[500\], but env InfoEnv's "
        r"observations have 3 entries",
    ):
        Trainer(
            MaxVar(population_size=4, sigma=0.1), lambda: InfoEnv([1.0]), policy="linear", behavior=too_far, workers=0
        )
