"""The PyBullet presets (the paper's simulator): env checkers, observations, behaviours, and the same run
on every backend whatever the workers."""

import sys

import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import evoes.envs
from evoes import MaxEnt, Trainer
from evoes.behaviors.builtin import final_x
from evoes.rollouts.trajectory import trajectory

try:
    import pybullet_envs_gymnasium  # noqa: F401
except ImportError:
    pybullet_envs_gymnasium = None

needs_bullet = pytest.mark.skipif(
    pybullet_envs_gymnasium is None, reason='pybullet is not installed: pip install "evoes[bullet]"'
)
CHEETAH, ANT = "evoes/HalfCheetahBullet-v0", "evoes/AntBullet-v0"
#: Enough noise for the default MLP's parameters, quick to build (the default table is 2**25 values).
SMALL_TABLE = 400_000


def strip(history):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in history]


@needs_bullet
@pytest.mark.parametrize("env_id,size,axes", [(CHEETAH, 26, 1), (ANT, 28, 2)])
@pytest.mark.parametrize("position", [False, True])
def test_presets_pass_both_env_checkers_and_append_the_position_on_request(env_id, size, axes, position):
    env = evoes.envs.make_env(env_id, position_in_observation=position)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped)
    assert env.spec.max_episode_steps == 1000
    assert env.observation_space.shape == (size + axes * position,)
    observation, info = env.reset(seed=3)
    assert env.unwrapped.dt == pytest.approx(0.0165)
    for _ in range(30):
        observation, _, terminated, truncated, info = env.step(env.action_space.sample())
    body = env.unwrapped.robot.body_xyz
    assert (info["x_position"], info["y_position"]) == (body[0], body[1])
    if position:
        assert np.array_equal(observation[size:], np.array([body[0], body[1]][:axes], dtype=np.float32))
    env.close()


@needs_bullet
def test_a_seed_gives_the_same_episode_whatever_the_env_ran_before():
    """PyBullet restores a saved state at each reset but loads the robot afresh at the first; the
    preset makes every episode start from the restored state."""
    weights = np.random.default_rng(0).normal(scale=0.5, size=(28, 8))

    def final_position(env, seed):
        observation, info = env.reset(seed=seed)
        for _ in range(60):
            observation, _, terminated, _, info = env.step(np.tanh(observation @ weights).astype(np.float32))
            if terminated:
                break
        return info["x_position"], info["y_position"]

    fresh = final_position(evoes.envs.make_env(ANT), 4)
    used = evoes.envs.make_env(ANT)
    for seed in (1, 2):
        final_position(used, seed)
    assert final_position(used, 4) == fresh


@needs_bullet
@pytest.mark.parametrize("env_id", [CHEETAH, ANT])
def test_same_run_serial_and_on_2_worker_processes(env_id):
    runs = []
    for workers in (0, 2):
        with Trainer(
            MaxEnt(population_size=8, sigma=0.05),
            env_id,
            horizon=15,
            seed=11,
            block_size=2,
            workers=workers,
            noise_table_size=SMALL_TABLE,
        ) as trainer:
            assert trainer.engine == "gymnasium"
            history = trainer.fit(2, progress=False)
            runs.append((strip(history), trainer.population.mean.detach().clone(), trainer.last_result.bc.copy()))
    serial = runs[0]
    assert serial[2].shape == (8, 1 if env_id == CHEETAH else 2) and np.unique(serial[2][:, 0]).size == 8
    for other in runs[1:]:
        assert other[0] == serial[0] and torch.equal(other[1], serial[1]) and np.array_equal(other[2], serial[2])


@trajectory(info=("x_position",))
def final_and_farthest_x(episode):
    return np.array([final_x(episode)[0], episode.trajectory.info["x_position"].max()])


@needs_bullet
def test_behaviours_read_the_body_position_at_every_step():
    with Trainer(
        MaxEnt(population_size=6, sigma=0.1),
        CHEETAH,
        horizon=20,
        seed=0,
        workers=0,
        noise_table_size=SMALL_TABLE,
        behavior=final_and_farthest_x,
    ) as trainer:
        trainer.fit(1, progress=False)
        final, farthest = trainer.last_result.bc.T
    assert np.all(farthest >= final) and np.any(farthest > final)
    with Trainer(
        MaxEnt(population_size=6, sigma=0.1),
        ANT,
        horizon=20,
        seed=0,
        workers=0,
        behavior="mean_xy",
        noise_table_size=SMALL_TABLE,
    ) as trainer:
        trainer.fit(1, progress=False)
        assert trainer.last_result.bc.shape == (6, 2) and np.all(np.abs(trainer.last_result.bc) < 1.0)


def test_a_missing_extra_names_the_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pybullet_envs_gymnasium", None)  # `import` now raises ImportError
    with pytest.raises(ImportError, match=r'HalfCheetahBulletEnv-v0 needs pybullet .*pip install "evoes\[bullet\]"'):
        evoes.envs.make_env(CHEETAH)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"bullet_id": "HopperBulletEnv-v0"}, "bullet_id must be one of"),
        ({"position_in_observation": "yes"}, "position_in_observation must be"),
    ],
)
def test_bad_arguments_are_named(kwargs, message):
    from evoes.envs.bullet import BulletLocomotionEnv

    with pytest.raises((TypeError, ValueError), match=message):
        BulletLocomotionEnv(**{"bullet_id": "HalfCheetahBulletEnv-v0", **kwargs})
