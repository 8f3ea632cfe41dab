"""What a first day trips over: the population's mean as a plain tensor, and no MuJoCo noise on every run."""

import subprocess
import sys

import mujoco
import numpy as np
import pytest
import torch

from evoes import GMM, MaxVar, Trainer


@pytest.mark.parametrize("strategy", [MaxVar(population_size=4, sigma=0.5),
                                      GMM(base="maxvar", components=2, population_size=4, sigma=0.5)])
def test_the_population_mean_is_a_detached_tensor(strategy):
    trainer = Trainer(strategy, "evoes/InterferencePattern-v0", workers=0)
    mean = trainer.population.mean
    assert isinstance(mean, torch.Tensor) and not mean.requires_grad
    assert mean.numpy().shape == (1,)
    trainer.fit(1, progress=False)
    assert np.isfinite(trainer.population.mean.numpy()).all()


def test_gymnasiums_cheetah_model_compiles_without_mujocos_deprecation_warning():
    code = "import evoes, gymnasium; gymnasium.make('evoes/HalfCheetah-v5').reset(seed=0); print('made')"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "made" in done.stdout
    assert "settotalmass" not in done.stderr and "WARNING" not in done.stderr


def test_other_mujoco_warnings_still_reach_python():
    import evoes.envs  # noqa: F401  (installs the handler)

    with pytest.warns(RuntimeWarning, match="MuJoCo: something else"):
        mujoco.get_mju_user_warning()("something else")


def test_a_worker_imports_the_rollout_code_without_torch():
    """A process worker loads its spec (policy, behaviour, env factory) and builds its rollout
    worker without importing torch, which would cost it seconds before its first block."""
    import subprocess
    import sys

    import cloudpickle

    from evoes import MaxEnt, Trainer

    trainer = Trainer(MaxEnt(population_size=8, sigma=0.02), "evoes/HalfCheetah-v5", workers=0, horizon=5)
    code = ("import sys, cloudpickle; from evoes.backends.rollout_worker import RolloutWorker; "
            "RolloutWorker(cloudpickle.loads(sys.stdin.buffer.read())); print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], input=cloudpickle.dumps(trainer.worker_spec()), capture_output=True, check=True)
    assert out.stdout.decode().strip() == "False"


def test_import_evoes_is_lazy_but_every_public_name_is_there():
    import subprocess
    import sys

    import evoes

    code = "import sys, evoes, gymnasium; print('torch' in sys.modules, 'evoes/HalfCheetah-v5' in gymnasium.registry)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, check=True).stdout.decode().split() == ["False", "True"]
    assert set(evoes.__all__) <= set(dir(evoes))
    assert all(getattr(evoes, name) is not None for name in evoes.__all__)
    assert evoes.checkpoint.CheckpointError is evoes.CheckpointError
    with pytest.raises(AttributeError, match="has no attribute 'no_such_name'"):
        evoes.no_such_name
