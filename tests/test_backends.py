"""Choosing a backend: names, instances, worker counts, the hint when Ray is missing, and workers that
start without torch."""

import subprocess
import sys

import cloudpickle
import gymnasium as gym
import pytest
import torch

from evoes import Trainer
from evoes.backends import ProcessBackend, SerialBackend, make_backend
from evoes.strategies import MaxEnt, MaxVar

ENV = "evoes/InterferencePattern-v0"


def _small():
    return MaxEnt(population_size=16, sigma=0.5, lr=0.01)


def test_names_and_defaults():
    assert isinstance(make_backend(None, 0), SerialBackend)
    assert isinstance(make_backend("serial"), SerialBackend)
    process = make_backend(None, 3)
    assert isinstance(process, ProcessBackend) and process.workers == 3
    assert make_backend("process").workers >= 1


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"backend": "dask"}, "backend must be one of 'serial', 'process', 'ray' or a Backend instance, got 'dask'"),
        ({"backend": "process", "workers": 0}, "the process backend needs workers >= 1, got 0"),
        ({"backend": "serial", "workers": 2}, "backend='serial' evaluates in this process"),
        ({"backend": "process", "ray_address": "auto"}, "ray_address is for backend='ray'"),
        ({"backend": ProcessBackend(workers=1), "workers": 2}, "a Backend instance is configured when made"),
        ({"backend": "process", "worker_timeout": 0}, "worker_timeout must be positive (a finite number > 0), got 0.0"),
    ],
)
def test_bad_backend_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        Trainer(_small(), ENV, init_params=[1.0], **kwargs)


def test_env_instance_needs_the_serial_backend():
    with pytest.raises(ValueError, match="env instance is evaluated in this process"):
        Trainer(_small(), gym.make(ENV), init_params=[1.0], backend="process")


def test_a_backend_instance_is_used_and_gives_the_same_run():
    runs = []
    for backend in (SerialBackend(), ProcessBackend(workers=1)):
        with Trainer(_small(), ENV, init_params=[1.0], seed=2, backend=backend, block_size=4) as trainer:
            trainer.fit(2, progress=False)
            assert trainer.backend is backend and trainer.backend.workers == (
                1 if isinstance(backend, ProcessBackend) else 0
            )
            runs.append(trainer.population.mean.detach().clone())
    assert torch.equal(*runs)


def test_ray_backend_without_ray_says_which_extra_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    with pytest.raises(ImportError, match=r'pip install "evoes\[ray\]"'):
        Trainer(_small(), ENV, init_params=[1.0], backend="ray")


@pytest.mark.parametrize("population,block_size", [(2, 8), (80, 8), (200, 12), (256, 16), (512, 32), (10_000, 32)])
def test_default_block_size_follows_the_population_only(population, block_size):
    trainer = Trainer(MaxEnt(population_size=population, sigma=0.5), ENV, init_params=[1.0], workers=0)
    assert trainer.block_size == block_size


@pytest.mark.parametrize(
    "env,engine", [("evoes/HalfCheetah-v5", "mujoco"), ("evoes/Ant-v5", "gymnasium"), ("CartPole-v1", "gymnasium")]
)
def test_the_block_size_does_not_change_the_run(env, engine):
    """Each rollout of a block is independent of the others, so the default block size (a speed
    setting) can grow with the population without changing what a seed gives."""
    means = []
    for block_size in (3, 16):
        with Trainer(
            MaxEnt(population_size=16, sigma=0.02, lr=0.01),
            env,
            horizon=25,
            seed=1,
            workers=0,
            block_size=block_size,
            engine=engine,
            obs_probability=0.5,
            noise_table_size=400_000,
        ) as trainer:
            trainer.fit(2, progress=False)
            means.append(trainer.population.mean.detach().clone())
    assert torch.equal(*means)


@pytest.mark.parametrize(
    "population, horizon, kwargs, backend",
    [
        (8, 20, {}, "serial"),  # 160 policy-steps: not worth starting workers
        (40, 1000, {}, "process"),  # 40,000
        (8, None, {}, "serial"),  # the preset's 1,000-step limit: 8,000
        (8, 20, {"workers": 2}, "process"),  # asked for
        (8, 20, {"backend": "process"}, "process"),
    ],
)
def test_a_small_generation_runs_in_process_unless_workers_are_asked_for(population, horizon, kwargs, backend):
    trainer = Trainer(MaxVar(population_size=population), "evoes/HalfCheetah-v5", horizon=horizon, **kwargs)
    assert trainer._backend_choice.name == backend


def test_an_env_without_a_known_episode_limit_keeps_the_process_default():
    from helpers import QuadraticEnv

    trainer = Trainer(MaxVar(population_size=8), QuadraticEnv, policy="constant")
    assert trainer._backend_choice.name == "process"


def test_a_worker_imports_the_rollout_code_without_torch():
    """A process worker loads its spec (policy, behaviour, env factory) and builds its rollout
    worker without importing torch, which would cost each worker seconds to start."""
    trainer = Trainer(MaxEnt(population_size=8, sigma=0.02), "evoes/HalfCheetah-v5", workers=0, horizon=5)
    code = (
        "import sys, cloudpickle; from evoes.backends.rollout_worker import RolloutWorker; "
        "RolloutWorker(cloudpickle.loads(sys.stdin.buffer.read())); print('torch' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], input=cloudpickle.dumps(trainer.worker_spec()), capture_output=True, check=True
    )
    assert out.stdout.decode().strip() == "False"
