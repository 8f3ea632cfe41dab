"""The mujoco engine against gymnasium's own env.step: the same numbers, bit for bit."""

import numpy as np
import pytest
import torch

import evoes.envs
from evoes import MaxVar, StandardES, Trainer
from evoes.behaviors import get_behavior
from evoes.engines import GymnasiumEngine, MujocoBatchEnv, MujocoEngine, choose_engine
from evoes.envs import ForwardProgressReward
from evoes.policies import make_policy
from evoes.rollouts.messages import Block, ObservationNormalization, WorkerSpec

#: Enough noise for the 2x256 MLP's ~75K parameters, quick to build.
SMALL_TABLE = 400_000

#: (env id, seeds, per-seed action scale): Ant's large random actions flip it within ~100
#: steps (an early termination), small ones keep it up to the 1,000-step truncation.
STEP_CASES = [
    ("evoes/HalfCheetah-v5", [1, 2, 3], [1.0, 1.0, 0.3]),
    ("evoes/Ant-v5", [1, 2, 3, 4], [1.0, 1.0, 0.1, 0.1]),
    ("evoes/Ant-fast-v0", [1, 2, 3, 4], [1.0, 1.0, 0.1, 0.1]),
    ("HalfCheetah-v5", [5, 6], [1.0, 1.0]),
    ("Ant-v5", [5, 6], [1.0, 0.1]),
    ("Hopper-v5", [1, 2, 3], [1.0, 0.3, 0.1]),
    ("Walker2d-v5", [1, 2, 3], [1.0, 0.3, 0.1]),
]


def _episodes_against_gymnasium(env_id, seeds, scales, steps, rng):
    """Step gymnasium envs and the batch with the same random actions; assert every output equal."""
    envs = [evoes.envs.make_env(env_id) for _ in seeds]
    sims = MujocoBatchEnv(envs[0], len(seeds))
    rows = np.arange(len(seeds))
    first = sims.reset(rows, seeds)
    for k, env in enumerate(envs):
        observation, _ = env.reset(seed=seeds[k])
        assert np.array_equal(observation, first[k]), (env_id, "reset", k)
        assert np.array_equal(env.unwrapped.data.qpos, sims.qpos[k]) and np.array_equal(
            env.unwrapped.data.qvel, sims.qvel[k]
        )
    scale = np.asarray(scales, dtype=np.float32)[:, None]
    alive, lengths = np.ones(len(seeds), dtype=bool), np.zeros(len(seeds), dtype=int)
    ended = {}
    for t in range(steps):
        live = np.flatnonzero(alive)
        if not len(live):
            break
        actions = (rng.uniform(-1, 1, (len(seeds), envs[0].action_space.shape[0])) * scale).astype(np.float32)
        obs, reward, terminated, truncated, terms = sims.step(actions[live], live)
        for j, k in enumerate(live):
            observation, r, term, trunc, info = envs[k].step(actions[k])
            assert np.array_equal(observation, obs[j]), (env_id, t, k, np.abs(observation - obs[j]).max())
            assert r == reward[j], (env_id, t, k, r - reward[j])
            assert (term, trunc) == (terminated[j], truncated[j]), (env_id, t, k)
            if term or trunc:
                alive[k], lengths[k] = False, t + 1
                ended[k] = (term, sims.info(k, terms, j), info)
    for k, (term, ours, theirs) in ended.items():
        assert ours.keys() == theirs.keys() and all(ours[key] == theirs[key] for key in theirs), (env_id, k)
    return lengths, ended, envs, sims


@pytest.mark.parametrize("env_id,seeds,scales", STEP_CASES, ids=[case[0] for case in STEP_CASES])
def test_random_action_episodes_equal_gymnasium_step_for_step(env_id, seeds, scales):
    rng = np.random.default_rng(sum(seeds))
    lengths, ended, envs, sims = _episodes_against_gymnasium(env_id, seeds, scales, 1000, rng)
    assert len(ended) == len(seeds) and lengths.max() <= 1000
    if "HalfCheetah" in env_id:
        assert (lengths == 1000).all()
    if "Ant" in env_id:  # some fell before the time limit, some were truncated by it
        assert lengths.min() < 1000 and lengths.max() == 1000 and ended[int(np.argmin(lengths))][0], lengths
    # a second episode on the same envs and rows starts as freshly as the first
    second = [s + 100 for s in seeds]
    obs = sims.reset(np.arange(len(seeds)), second)
    for k, env in enumerate(envs):
        assert np.array_equal(env.reset(seed=second[k])[0], obs[k])


def _block(policy, sigmas, seeds, record, obs_scale=1.0):
    rng = np.random.default_rng(0)
    center = policy.initial_params(rng)
    params = np.stack([center + np.float32(s) * rng.standard_normal(center.shape, dtype=np.float32) for s in sigmas])
    dim = policy.obs_dim
    return Block(
        generation=0,
        index=np.arange(10, 10 + len(seeds)),
        params=params.astype(np.float32),
        env_seeds=np.asarray(seeds),
        record=np.asarray(record, dtype=bool),
        normalization=ObservationNormalization(
            np.full(dim, 0.05, dtype=np.float32), np.full(dim, obs_scale, dtype=np.float32), 5.0
        ),
    )


def _spec(env_id, policy, behavior, fitness="episode_return", block_size=4, horizon=1000):
    return WorkerSpec(
        env_factory=lambda: evoes.envs.make_env(env_id),
        env_name=env_id,
        policy=policy,
        behavior=get_behavior(behavior) if isinstance(behavior, str) else behavior,
        behavior_name=behavior if isinstance(behavior, str) else "custom",
        fitness=get_behavior(fitness),
        fitness_name=fitness,
        noise_size=1,
        noise_seed=0,
        horizon=horizon,
        block_size=block_size,
    )


@pytest.mark.parametrize(
    "env_id,sigmas",
    [
        ("evoes/HalfCheetah-v5", [0.02, 0.02, 0.5]),
        # σ = 1 perturbations of the MLP flail the Ant over; σ = 0.02 ones stand for 1,000 steps
        ("evoes/Ant-v5", [0.02, 1.0, 1.0, 0.02]),
        ("evoes/Ant-fast-v0", [0.02, 1.0, 1.0, 0.02]),
    ],
)
def test_mlp_policy_blocks_give_gymnasiums_bcs_returns_lengths_and_state_moments(env_id, sigmas):
    probe = evoes.envs.make_env(env_id)
    policy = make_policy("mlp", probe.observation_space, probe.action_space)
    behavior = evoes.envs.preset_for(env_id).behavior
    seeds = [11 + k for k in range(len(sigmas))]
    block = _block(
        policy, sigmas, seeds, record=[True, False] * (len(sigmas) // 2) + [True] * (len(sigmas) % 2), obs_scale=2.0
    )
    spec = _spec(env_id, policy, behavior)
    gym_result = GymnasiumEngine(spec).run(block)
    ours = MujocoEngine(spec).run(block)
    assert np.array_equal(ours.bc, gym_result.bc) and np.array_equal(ours.fitness, gym_result.fitness)
    assert np.array_equal(ours.length, gym_result.length)
    assert ours.moments.keys() == gym_result.moments.keys()
    for sample, (count, mean, var) in gym_result.moments.items():
        assert ours.moments[sample][0] == count
        assert np.array_equal(ours.moments[sample][1], mean) and np.array_equal(ours.moments[sample][2], var)
    if "Ant" in env_id:
        assert gym_result.length.min() < 1000 and gym_result.length.max() == 1000, gym_result.length


def test_extractors_reading_env_data_see_the_final_state():
    def position_and_velocity(episode):
        data = episode.env.unwrapped.data
        return np.concatenate([data.qpos[:3], data.qvel[:3], [data.time]])

    probe = evoes.envs.make_env("evoes/HalfCheetah-v5")
    policy = make_policy("mlp", probe.observation_space, probe.action_space)
    block = _block(policy, [0.1, 0.1, 0.1], [3, 4, 5], record=[False] * 3)
    spec = _spec("evoes/HalfCheetah-v5", policy, position_and_velocity, block_size=8, horizon=60)
    assert np.array_equal(MujocoEngine(spec).run(block).bc, GymnasiumEngine(spec).run(block).bc)


@pytest.mark.parametrize("env_id,horizon", [("evoes/HalfCheetah-v5", 40), ("evoes/Ant-v5", 25)])
def test_three_generations_of_fit_give_the_same_mean_under_both_engines(env_id, horizon):
    runs = {}
    for engine in ("gymnasium", "mujoco"):
        strategy = StandardES(population_size=8, sigma=0.05, lr=0.02)
        trainer = Trainer(
            strategy,
            env_id,
            horizon=horizon,
            workers=0,
            block_size=3,
            seed=2,
            obs_probability=0.5,
            engine=engine,
            noise_table_size=SMALL_TABLE,
        )
        assert trainer.engine == engine
        history = trainer.fit(3, progress=False)
        assert trainer.last_result.timings["physics"] > 0
        runs[engine] = (
            trainer.population.mean.detach().clone(),
            [r["fitness_mean"] for r in history],
            trainer.obs_stats.snapshot(),
        )
    (mean_g, fitness_g, stats_g), (mean_m, fitness_m, stats_m) = runs["gymnasium"], runs["mujoco"]
    assert torch.equal(mean_g, mean_m) and fitness_g == fitness_m
    assert np.array_equal(stats_g[0], stats_m[0]) and np.array_equal(stats_g[1], stats_m[1])


def _trainer(env, **kwargs):
    return Trainer(MaxVar(population_size=4), env, workers=0, noise_table_size=SMALL_TABLE, **kwargs)


def test_auto_picks_mujoco_for_supported_ids_only():
    assert _trainer("evoes/Ant-v5").engine == "mujoco"
    assert _trainer("Hopper-v5").engine == "mujoco"
    assert _trainer("evoes/InterferencePattern-v0").engine == "gymnasium"
    assert _trainer(lambda: ForwardProgressReward(evoes.envs.make_env("evoes/HalfCheetah-v5"))).engine == "gymnasium"
    assert _trainer("evoes/HalfCheetah-v5", engine="gymnasium").engine == "gymnasium"


@pytest.mark.parametrize(
    "env,pattern",
    [
        (
            "evoes/InterferencePattern-v0",
            r"engine='mujoco' cannot run evoes/InterferencePattern-v0: it is a .*InterferencePatternEnv; "
            r"the mujoco engine supports gymnasium's HalfCheetahEnv, AntEnv, HopperEnv, Walker2dEnv",
        ),
        (
            lambda: ForwardProgressReward(evoes.envs.make_env("evoes/HalfCheetah-v5")),
            r"it is wrapped in ForwardProgressReward, which the mujoco engine cannot reproduce",
        ),
    ],
)
def test_mujoco_engine_on_an_unsupported_env_says_why(env, pattern):
    with pytest.raises(ValueError, match=pattern):
        _trainer(env, engine="mujoco")


def test_bad_engine_arguments_are_named():
    with pytest.raises(ValueError, match="engine must be one of 'auto', 'gymnasium', 'mujoco'; got 'bullet'"):
        _trainer("evoes/HalfCheetah-v5", engine="bullet")
    with pytest.raises(ValueError, match=r"engine_threads must be positive \(an integer >= 1\), got 0"):
        _trainer("evoes/HalfCheetah-v5", engine_threads=0)
    env = evoes.envs.make_env("evoes/HalfCheetah-v5")
    with pytest.raises(ValueError, match="an env instance is evaluated with engine='gymnasium'"):
        choose_engine("mujoco", env, None, instance=True)


def test_an_instance_or_factory_that_the_mujoco_engine_reproduces_gets_it_with_the_same_run():
    import gymnasium as gym

    runs = {}
    for name, env in {
        "id": "HalfCheetah-v5",
        "instance": gym.make("HalfCheetah-v5"),
        "factory": lambda: gym.make("HalfCheetah-v5"),
    }.items():
        trainer = Trainer(
            MaxVar(population_size=8, sigma=0.05), env, horizon=6, workers=0, noise_table_size=SMALL_TABLE
        )
        assert trainer.engine == "mujoco" and "reproduces" in trainer.engine_reason
        trainer.fit(2, progress=False)
        runs[name] = trainer.population.mean.detach().clone()
    assert torch.equal(runs["id"], runs["instance"]) and torch.equal(runs["id"], runs["factory"])


def test_an_env_the_mujoco_engine_cannot_rebuild_stays_on_gymnasium_with_one_warning_saying_why(tmp_path):
    import gymnasium as gym

    edited = gym.make("HalfCheetah-v5")
    edited.unwrapped.model.body_mass[1] *= 2
    with pytest.warns(
        UserWarning, match=r"its model differs from the one gymnasium.make\('HalfCheetah-v5'\) builds.*a factory"
    ):
        trainer = Trainer(MaxVar(population_size=4), edited, horizon=3, workers=0, noise_table_size=SMALL_TABLE)
    assert trainer.engine == "gymnasium"
    wrapped = gym.wrappers.NormalizeObservation(gym.make("HalfCheetah-v5"))
    with pytest.warns(
        UserWarning, match=r"wrapped in NormalizeObservation.*pass the id 'HalfCheetah-v5', unwrapped, instead"
    ) as caught:
        trainer = Trainer(MaxVar(population_size=4), wrapped, horizon=3, workers=0, noise_table_size=SMALL_TABLE)
    assert len(caught) == 1
    trainer.fit(1, progress=False, log_dir=tmp_path)
    assert f"engine gymnasium: {trainer.engine_reason}" in (tmp_path / "config.yaml").read_text()
