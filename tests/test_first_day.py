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
