"""MuJoCo's messages: the deprecation warning gymnasium's cheetah model triggers is not printed on
every run, and MuJoCo's other warnings still reach Python."""

import subprocess
import sys

import mujoco
import pytest

import evoes.envs  # noqa: F401  (installs the handler)


def test_gymnasiums_cheetah_model_compiles_without_mujocos_deprecation_warning():
    code = "import evoes, gymnasium; gymnasium.make('evoes/HalfCheetah-v5').reset(seed=0); print('made')"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "made" in done.stdout
    assert "settotalmass" not in done.stderr and "WARNING" not in done.stderr


def test_other_mujoco_warnings_still_reach_python():
    with pytest.warns(RuntimeWarning, match="MuJoCo: something else"):
        mujoco.get_mju_user_warning()("something else")
