"""The evoes package: ``import evoes`` is cheap (no torch) yet every public name is there."""

import subprocess
import sys

import pytest

import evoes


def test_import_evoes_is_lazy_but_every_public_name_is_there():
    code = "import sys, evoes, gymnasium; print('torch' in sys.modules, 'evoes/HalfCheetah-v5' in gymnasium.registry)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, check=True).stdout.decode().split() == [
        "False",
        "True",
    ]
    assert set(evoes.__all__) <= set(dir(evoes))
    assert all(getattr(evoes, name) is not None for name in evoes.__all__)
    assert evoes.checkpoint.CheckpointError is evoes.CheckpointError
    with pytest.raises(AttributeError, match="has no attribute 'no_such_name'"):
        evoes.no_such_name
