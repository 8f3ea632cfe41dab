"""Exported policies: numpy-only, and the same actions as the trainer's own mean policy."""

import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import evoes
import portable
from evoes import GMM, MaxVar, Trainer, export_policy
from evoes.behaviors import get_behavior
from evoes.cli import main
from evoes.engines import GymnasiumEngine
from evoes.envs import make_env
from evoes.rollouts.messages import Block, WorkerSpec
from refusals import raises

FIXTURE = Path(__file__).parent / "data" / "main-v2.ckpt"


def trainer_action(trainer, observations):
    """The action the trainer's rollouts take with the mean policy (normalise, clip, forward)."""
    mean, std = trainer.obs_stats.snapshot()
    inputs = np.asarray(observations, dtype=np.float32).reshape(len(observations), -1)
    if trainer.policy.uses_observations:
        inputs = np.clip((inputs - mean) / std, -trainer.obs_stats.clip, trainer.obs_stats.clip)
    act = trainer.policy.bind(np.repeat(trainer.population.centers()[:1], len(inputs), axis=0))
    return act(inputs)


def visited(env_id, steps=20, seed=0):
    env = make_env(env_id)
    observation, _ = env.reset(seed=seed)
    observations = [observation]
    for _ in range(steps):
        observation, *_ = env.step(env.action_space.sample())
        observations.append(observation)
    return np.array(observations)


def test_cheetah_export_matches_the_trainer_and_runs_in_a_plain_loop(tmp_path, capsys):
    # obs_probability=1 makes the observation statistics far from (0, 1), so normalisation matters.
    trainer = Trainer(
        MaxVar(population_size=4, sigma=0.05), "evoes/HalfCheetah-v5", horizon=10, workers=0, obs_probability=1.0
    )
    trainer.fit(2, progress=False, checkpoint_path=tmp_path / "ck.pt")
    assert trainer.obs_stats.count > 0 and not np.allclose(trainer.obs_stats.snapshot()[0], 0)
    path = tmp_path / "policy.npz"
    assert main(["export", str(tmp_path / "ck.pt"), "--out", str(path)]) == 0
    policy = evoes.load_policy(path)
    assert all(not isinstance(v, torch.Tensor) for v in vars(policy).values())
    observations = visited("evoes/HalfCheetah-v5")
    expected = trainer_action(trainer, observations)
    assert np.array_equal(policy(observations), expected)  # a batch
    assert np.array_equal(np.stack([policy(o) for o in observations]), expected)  # one at a time
    assert policy(observations[0]).shape == (6,) and not np.allclose(expected, expected[0])

    env = gym.wrappers.RecordEpisodeStatistics(make_env(policy.env_id, **policy.env_kwargs))
    observation, _ = env.reset(seed=1)
    for _ in range(15):
        action = policy(observation)
        assert env.action_space.contains(action.astype(env.action_space.dtype))
        observation, reward, terminated, truncated, info = env.step(action)
    assert policy.env_id == "evoes/HalfCheetah-v5" and policy.metadata["generation"] == 2


def test_discrete_actions_are_the_argmax(tmp_path):
    trainer = Trainer(
        MaxVar(population_size=4, sigma=0.5), "CartPole-v1", policy="linear", horizon=5, workers=0, obs_probability=1.0
    )
    trainer.fit(1, progress=False)
    policy = evoes.load_policy(evoes.export_policy(trainer, tmp_path / "cartpole.npz"))
    observations = visited("CartPole-v1", steps=5)
    assert policy(observations).tolist() == trainer_action(trainer, observations).tolist()
    assert isinstance(policy(observations[0]), int)


def test_constant_policy_exports_its_clipped_action(tmp_path):
    trainer = Trainer(
        MaxVar(population_size=4, sigma=0.5), "evoes/InterferencePattern-v0", init_params=[7.5], workers=0
    )
    policy = evoes.load_policy(evoes.export_policy(trainer, tmp_path / "x.npz"))
    assert policy(np.zeros(1)).tolist() == [7.5]


def test_mixtures_export_a_chosen_component_and_bad_files_are_refused(tmp_path, capsys):
    trainer = Trainer(
        GMM(base="maxvar", components=2, population_size=4, sigma=0.5), "evoes/InterferencePattern-v0", workers=0
    )
    with pytest.raises(
        ValueError,
        match="mixture of 2 components: choose one with component= \\(evoes export CHECKPOINT --component K\\)",
    ):
        evoes.export_policy(trainer, tmp_path / "m.npz")
    policy = evoes.load_policy(evoes.export_policy(trainer, tmp_path / "m.npz", component=1))
    assert policy(np.zeros(1)).tolist() == trainer.population.centers()[1].tolist()
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="is not an exported evoes policy"):
        evoes.load_policy(tmp_path / "other.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="junk.npz is not an exported evoes policy"):
        evoes.load_policy(tmp_path / "junk.npz")


class ScaledTanh(evoes.policies.Policy):
    """A registered policy of the user's own, with an argument and a forward of its own."""

    def __init__(self, observation_space, action_space, scale=0.5):
        super().__init__(observation_space, action_space)
        self.scale = scale

    @property
    def num_params(self):
        return self.obs_dim * self.action_dim

    def initial_params(self, rng):
        return (0.3 * rng.standard_normal(self.num_params)).astype(np.float32)

    def forward(self, params):
        weights = np.asarray(params, dtype=np.float32).reshape(len(params), self.obs_dim, self.action_dim)
        return lambda obs: np.float32(self.scale) * np.tanh(np.matmul(obs[:, None, :], weights)[:, 0])


class Recorded(gym.Wrapper):
    """Keeps the observations the policy saw and the actions it took."""

    def __init__(self, env, log):
        super().__init__(env)
        self.log = log

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        self.log.append(("obs", observation))
        return observation, info

    def step(self, action):
        self.log.append(("action", np.array(action)))
        observation, *rest = self.env.step(action)
        self.log.append(("obs", observation))
        return (observation, *rest)


def test_a_registered_custom_policy_exports_and_acts_as_in_the_engine(tmp_path):
    evoes.register_policy("test-scaled-tanh", ScaledTanh, overwrite=True)
    trainer = Trainer(
        MaxVar(population_size=4, sigma=0.05),
        "evoes/HalfCheetah-v5",
        policy="test-scaled-tanh",
        horizon=10,
        workers=0,
        obs_probability=1.0,
        engine="gymnasium",
    )
    trainer.fit(2, progress=False)
    policy = evoes.load_policy(evoes.export_policy(trainer, tmp_path / "custom.npz"))
    assert isinstance(policy.policy, ScaledTanh) and policy.policy.scale == 0.5 and policy.kind == "params"

    log = []
    spec = WorkerSpec(
        env_factory=lambda: Recorded(make_env("evoes/HalfCheetah-v5"), log),
        env_name="cheetah",
        policy=trainer.policy,
        behavior=get_behavior("final_x"),
        behavior_name="final_x",
        fitness=get_behavior("episode_return"),
        fitness_name="episode_return",
        noise_size=1,
        noise_seed=0,
        horizon=12,
    )
    GymnasiumEngine(spec).run(
        Block(
            generation=0,
            index=np.arange(1),
            params=trainer.population.centers(),
            env_seeds=np.array([3]),
            record=np.zeros(1, bool),
            normalization=trainer.obs_stats.normalization(),
        )
    )
    seen = np.array([value for what, value in log[:-1] if what == "obs"])
    taken = np.array([value for what, value in log if what == "action"])
    assert len(taken) == 12 and not np.allclose(taken, taken[0])
    assert np.array_equal(policy(seen), taken)
    assert np.array_equal(np.stack([policy(o) for o in seen]), taken)


def test_an_unregistered_policy_is_refused_saying_how_to_register_it(tmp_path):
    class Unnamed(ScaledTanh):
        pass

    trainer = Trainer(
        MaxVar(population_size=4, sigma=0.05), "evoes/HalfCheetah-v5", policy=Unnamed, horizon=5, workers=0
    )
    with pytest.raises(ValueError, match="policy Unnamed is not registered: call evoes.register_policy"):
        evoes.export_policy(trainer, tmp_path / "custom.npz")


# Written in export format version 1 on another processor: a 3-8-8-1 MLP trained on Pendulum-v1.
POLICY_FIXTURE = Path(__file__).parent / "data" / "main-v1-policy.npz"
POLICY_OBSERVATIONS = np.array(
    [[1.0, 0.0, 0.5], [-0.3, 0.9, -6.0], [0.2, -0.4, 7.5], [0.0, 1.0, 0.0]], dtype=np.float32
)
# Its actions for POLICY_OBSERVATIONS on the machine that wrote it.
POLICY_ACTIONS = [[-0.014171438291668892], [-0.010396950878202915], [-0.003120269626379013], [-0.019187163561582565]]


def assert_actions_close(actions, expected):
    torch.testing.assert_close(
        torch.as_tensor(np.asarray(actions, np.float64)),
        torch.tensor(expected, dtype=torch.float64),
        rtol=portable.RTOL,
        atol=portable.ATOL,
    )


def test_a_policy_exported_by_an_earlier_evoes_still_loads_and_acts_the_same():
    policy = evoes.load_policy(POLICY_FIXTURE)
    assert repr(policy).startswith("ExportedPolicy(mlp [3, 8, 8, 1] for Pendulum-v1")
    assert policy.observation_shape == (3,) and policy.action_shape == (1,) and policy.params.shape == (113,)
    actions = policy(POLICY_OBSERVATIONS)
    assert_actions_close(actions, POLICY_ACTIONS)
    reference = portable.recorded(POLICY_FIXTURE)
    if portable.same_platform(reference):
        assert np.asarray(actions, np.float64).tolist() == reference["actions"]
    assert np.array_equal(np.stack([policy(o) for o in POLICY_OBSERVATIONS]), actions)


@pytest.mark.parametrize("field,change", [("bias_2", 1e-3), ("obs_mean", 1e-2)])
def test_the_action_tolerance_still_catches_a_changed_field(tmp_path, field, change):
    with np.load(POLICY_FIXTURE) as data:
        arrays = {key: data[key] for key in data.files}
    arrays[field] = arrays[field] + np.float32(change)
    np.savez(tmp_path / "changed.npz", **arrays)
    policy = evoes.load_policy(tmp_path / "changed.npz")
    with pytest.raises(AssertionError):
        assert_actions_close(policy(POLICY_OBSERVATIONS), POLICY_ACTIONS)


def test_output_files_that_are_directories_are_refused_before_any_work(tmp_path):
    trainer = Trainer.load(FIXTURE, workers=0)
    raises(ValueError, lambda: export_policy(trainer, tmp_path), "path", "is a directory")
    raises(ValueError, lambda: export_policy(trainer, "/proc/policy.npz"), "cannot be written")
    from evoes.outputs.video import record

    raises(ValueError, lambda: record(trainer, tmp_path, 0), "path", "is a directory")
    assert os.listdir(tmp_path) == []
