"""Locomotion presets, MLP policies, observation statistics, the worker-process engine, and the env
arguments the mujoco engine refuses at construction."""

import os

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import evoes.envs
from evoes import EvaluationError, MaxEnt, MaxVar, StandardES, Trainer
from evoes.search.observation_stats import ObservationStatistics
from evoes.policies import MLPPolicy
from helpers import FaultyEnv
from refusals import raises, tiny
from stable_baselines3.common.running_mean_std import RunningMeanStd

CHEETAH = "evoes/HalfCheetah-v5"
#: Enough noise for the default MLP, quick to build and to send to workers (the default is 2**25 values).
SMALL_TABLE = 400_000
NAN, INF = float("nan"), float("inf")


def strip(history):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in history]


@pytest.mark.parametrize("env_id", sorted(evoes.envs.PRESETS))
def test_presets_pass_the_env_checker(env_id):
    if "Bullet" in env_id:
        pytest.importorskip(
            "pybullet_envs_gymnasium",
            exc_type=ImportError,
            reason='pybullet is not installed: pip install "evoes[bullet]"',
        )
    env = evoes.envs.make_env(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    observation, info = env.reset(seed=0)
    assert env.observation_space.contains(observation)
    behavior = evoes.envs.preset_for(env_id).behavior
    if behavior in ("final_x", "final_xy"):
        assert "x_position" in info or hasattr(env.unwrapped, "data")
    env.close()


def test_locomotion_presets_follow_the_paper():
    cheetah, ant = gym.make(CHEETAH), gym.make("evoes/Ant-v5")
    assert cheetah.spec.max_episode_steps == ant.spec.max_episode_steps == 1000
    assert cheetah.observation_space.shape == (18,)  # 17 + the x position
    assert ant.observation_space.shape == (29,)  # 27 + the (x, y) position, no contact forces
    assert cheetah.reset(seed=0)[0][0] == pytest.approx(cheetah.unwrapped.data.qpos[0])


def test_symmetric_line_maps_every_trajectory_onto_its_mirror():
    from evoes.envs.symmetric_line import SymmetricLineEnv

    rng = np.random.default_rng(0)
    env, mirror = SymmetricLineEnv(), SymmetricLineEnv()
    env.reset(seed=3)
    mirror.reset(seed=3)
    mirror.state = -env.state
    for _ in range(50):
        target, foot = rng.uniform(-1, 1, size=2)
        x = env.step(np.array([target, foot]))[4]["x_position"]
        assert mirror.step(np.array([-target, foot]))[4]["x_position"] == -x
    gait = SymmetricLineEnv()
    gait.reset(seed=0)
    for t in range(100):  # stroke from +1 to -1 with the foot down, return with it up
        gait.step(np.array([-1.0, 1.0]) if t % 2 else np.array([1.0, -1.0]))
    assert gait.state[0] == pytest.approx(9.9, abs=0.2)


@pytest.mark.parametrize("engine", ["gymnasium", "mujoco"])
def test_halfcheetah_without_the_position_in_its_inputs(engine):
    trainer = Trainer(
        StandardES(fitness="final_x", population_size=4, sigma=0.02, lr=0.01),
        CHEETAH,
        horizon=5,
        workers=0,
        engine=engine,
        env_kwargs={"exclude_current_positions_from_observation": True},
    )
    trainer.fit(1, progress=False)
    assert trainer.policy.obs_dim == 17
    assert np.all(trainer.last_result.bc != 0) and np.all(np.abs(trainer.last_result.bc) < 1)  # final x from info


def test_mlp_policy_shapes_init_and_batched_forward():
    env = gym.make(CHEETAH)
    policy = MLPPolicy(env.observation_space, env.action_space)
    assert policy.num_params == 18 * 256 + 256 + 256 * 256 + 256 + 256 * 6 + 6
    params = policy.initial_params(np.random.default_rng(0))
    w1 = params[: 18 * 256].reshape(18, 256)
    assert np.allclose(np.linalg.norm(w1, axis=0), 1.0, atol=1e-5)
    assert np.all(params[18 * 256 : 18 * 256 + 256] == 0)
    block = np.stack([params, params * 50, -params * 50])
    obs = np.random.default_rng(1).normal(size=(3, 18)).astype(np.float32)
    actions = policy.bind(block)(obs)
    assert actions.shape == (3, 6) and np.all(np.abs(actions) <= 1.0)
    single = [policy.bind(block[i : i + 1])(obs[i : i + 1])[0] for i in range(3)]
    assert np.allclose(actions, single, atol=1e-6)


def test_observation_statistics_merge_equals_pooled_moments():
    rng = np.random.default_rng(0)
    rollouts = [rng.normal(loc=3.0, scale=[0.5, 2.0, 0.01], size=(rng.integers(5, 50), 3)) for _ in range(12)]
    stats = ObservationStatistics((3,), probability=1.0)
    stats.merge((len(r), r.mean(0), r.var(0)) for r in rollouts)
    pooled = np.concatenate(rollouts)
    direct = RunningMeanStd(shape=(3,))  # the same prior (count 1e-4), updated once with every state
    direct.update(pooled)
    assert np.allclose(stats.rms.mean, direct.mean, rtol=1e-9)
    assert np.allclose(stats.rms.var, direct.var, rtol=1e-9)
    mean, std = stats.snapshot()
    assert std[2] == pytest.approx(0.1)  # floored: sqrt(max(var, 1e-2))


def test_engine_records_observation_statistics_and_restores_them(tmp_path):
    trainer = Trainer(MaxVar(population_size=4, sigma=0.02), CHEETAH, horizon=10, workers=0, obs_probability=1.0)
    trainer.fit(1, progress=False)
    assert trainer.obs_stats.count == pytest.approx(40, abs=1e-3)
    mean, std = trainer.obs_stats.snapshot()
    assert np.all(std >= 0.1) and np.any(mean != 0)
    trainer.save(tmp_path / "ck.pt")
    restored = Trainer.load(tmp_path / "ck.pt", workers=0)
    assert np.array_equal(restored.obs_stats.snapshot()[0], mean)


def test_worker_count_determinism_on_halfcheetah():
    runs = []
    for workers in (1, 2):
        strategy = MaxEnt(population_size=12, sigma=0.05, lr=0.02)
        with Trainer(
            strategy,
            CHEETAH,
            horizon=30,
            workers=workers,
            block_size=4,
            seed=5,
            obs_probability=0.5,
            noise_table_size=SMALL_TABLE,
        ) as t:
            assert t.engine == "mujoco"
            t.fit(2, progress=False)
            runs.append(
                (strip(t.history), t.population.mean.detach().clone(), t.last_result.bc.copy(), t.obs_stats.snapshot())
            )
    (h1, m1, b1, s1), (h2, m2, b2, s2) = runs
    assert h1 == h2 and torch.equal(m1, m2) and np.array_equal(b1, b2)
    assert np.array_equal(s1[0], s2[0]) and np.array_equal(s1[1], s2[1])


def test_maxent_widens_the_bc_spread_on_halfcheetah():
    strategy = MaxEnt(population_size=40, sigma=0.02, lr=0.01)
    trainer = Trainer(strategy, CHEETAH, horizon=50, workers=0, seed=0)
    history = trainer.fit(15, progress=False)
    first, last = history[0]["bc_std"][0], np.mean([r["bc_std"][0] for r in history[-3:]])
    assert last > 2 * first, (first, last)


def test_standard_es_with_final_x_walks_forward():
    strategy = StandardES(population_size=40, sigma=0.02, lr=0.01, fitness="final_x")
    trainer = Trainer(strategy, CHEETAH, horizon=50, workers=0, seed=0)
    history = trainer.fit(15, progress=False)
    assert history[0]["fitness_mean"] == pytest.approx(history[0]["bc_mean"][0])
    first, last = history[0]["bc_mean"][0], np.mean([r["bc_mean"][0] for r in history[-3:]])
    assert last > first + 0.5, (first, last)


def test_discrete_actions_train_on_cartpole():
    strategy = StandardES(population_size=20, sigma=0.1, lr=0.05)
    trainer = Trainer(strategy, "CartPole-v1", policy="linear", behavior="episode_return", workers=0, seed=0)
    history = trainer.fit(15, progress=False)
    assert trainer.policy.discrete
    assert max(r["fitness_mean"] for r in history[-5:]) > 2 * history[0]["fitness_mean"]


def test_custom_callable_behaviour_on_worker_processes():
    def speed_and_height(episode):
        return [episode.info["x_velocity"], float(episode.env.data.qpos[1])]

    with Trainer(
        MaxVar(population_size=8, sigma=0.05),
        CHEETAH,
        behavior=speed_and_height,
        horizon=5,
        workers=2,
        noise_table_size=SMALL_TABLE,
    ) as t:
        record = t.fit(1, progress=False)[-1]
    assert len(record["bc_mean"]) == 2 and record["bc_std"][0] > 0


def _assert_workers_gone(trainer, pids):
    assert trainer._backend is None
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


@pytest.mark.parametrize(
    "fault,pattern",
    [
        ("nan", r"env FaultyEnv: returned a non-finite observation at generation 0, sample 0"),
        ("raise", r"env FaultyEnv: raised in step 2 at generation 0, sample 0: RuntimeError: simulator exploded"),
    ],
)
def test_faulty_env_names_env_generation_sample_and_cleans_up(fault, pattern):
    trainer = Trainer(MaxVar(population_size=8, sigma=0.1), lambda: FaultyEnv(fault), workers=2)
    pids = [p.pid for p in trainer.backend.processes]
    with pytest.raises(EvaluationError, match=pattern) as info:
        trainer.fit(1, progress=False)
    assert info.value.generation == 0 and info.value.sample == 0
    _assert_workers_gone(trainer, pids)


def _longer_after_first_call():
    calls = []

    def behavior(episode):
        calls.append(1)
        return np.zeros(1 if len(calls) == 1 else 2)

    return behavior


@pytest.mark.parametrize(
    "behavior,pattern",
    [
        (
            lambda episode: np.zeros((2, 2)),
            r"env FaultyEnv: behaviour .* at generation 0, sample 0 must return a 1-D array",
        ),
        (
            _longer_after_first_call(),
            r"env FaultyEnv: behaviour 'behavior' returned 2 values for sample 1 but 1 for sample 0 at generation 0; a behaviour must return the same number of values",
        ),
    ],
)
def test_behaviour_of_wrong_shape_is_named(behavior, pattern):
    trainer = Trainer(MaxVar(population_size=8, sigma=0.1), lambda: FaultyEnv("none"), behavior=behavior, workers=2)
    pids = [p.pid for p in trainer.backend.processes]
    with pytest.raises(EvaluationError, match=pattern):
        trainer.fit(1, progress=False)
    _assert_workers_gone(trainer, pids)


def test_unknown_behaviour_name_fails_before_training():
    with pytest.raises(ValueError, match="unknown behaviour 'final_z'"):
        Trainer(MaxVar(population_size=8), CHEETAH, behavior="final_z", workers=2)


def test_non_finite_final_observation_is_caught():
    trainer = Trainer(MaxVar(population_size=4, sigma=0.1), lambda: FaultyEnv("nan", fault_step=10), workers=0)
    with pytest.raises(EvaluationError, match="non-finite observation at generation 0, sample 0"):
        trainer.fit(1, progress=False)


MUJOCO_KWARG_CASES = [
    (CHEETAH, "forward_reward_weight", "a", TypeError),
    (CHEETAH, "forward_reward_weight", NAN, ValueError),
    (CHEETAH, "ctrl_cost_weight", None, TypeError),
    (CHEETAH, "ctrl_cost_weight", INF, ValueError),
    (CHEETAH, "reset_noise_scale", "0.1", TypeError),
    (CHEETAH, "frame_skip", 2.5, TypeError),
    (CHEETAH, "frame_skip", "5", TypeError),
    ("evoes/Ant-v5", "healthy_z_range", (0.2, NAN), ValueError),
    ("evoes/Ant-v5", "healthy_z_range", "ab", TypeError),
    ("evoes/Ant-v5", "contact_force_range", (-1.0, "x"), TypeError),
    ("evoes/Ant-v5", "contact_cost_weight", "x", TypeError),
    ("evoes/Ant-v5", "terminate_when_unhealthy", "yes", TypeError),
    ("evoes/Ant-v5", "main_body", "nobody", ValueError),
    ("Hopper-v5", "healthy_state_range", (NAN, 100.0), ValueError),
    ("Hopper-v5", "healthy_reward", "1", TypeError),
    ("Walker2d-v5", "healthy_angle_range", (-1.0,), ValueError),
]


@pytest.mark.parametrize(
    "env,name,value,error", MUJOCO_KWARG_CASES, ids=[f"{e}-{n}={v!r}"[:50] for e, n, v, _ in MUJOCO_KWARG_CASES]
)
def test_env_kwargs_the_mujoco_engine_cannot_use_are_named_at_construction(env, name, value, error):
    raises(
        error,
        lambda: Trainer(
            tiny(StandardES), env, env_kwargs={name: value}, policy="linear", workers=0, noise_table_size=2**14
        ),
        name,
    )


def test_mujoco_engine_accepts_numpy_env_kwargs_and_open_ranges():
    trainer = Trainer(
        tiny(StandardES),
        "Hopper-v5",
        policy="linear",
        workers=0,
        noise_table_size=2**14,
        env_kwargs={"forward_reward_weight": np.float32(2.0), "healthy_z_range": (0.7, INF), "frame_skip": np.int64(4)},
    )
    assert trainer.engine == "mujoco"
