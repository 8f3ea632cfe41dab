"""What a run recorded on another processor can be compared by.

torch's and numpy's CPU kernels pick their code paths by instruction set (and BLAS libraries by
vendor), so the same seed gives the same run bit for bit only on one processor and library build.
Across processors the first generations agree to a few float32 ulps and then, since the runs are
chaotic, only statistically. A fixture written elsewhere is therefore compared in three ways: its
settings exactly, its numbers within ``RTOL``/``ATOL``, and bit for bit only against a reference
recorded on the same platform (``platform()``), which ``record`` writes beside the fixture.

``python tests/portable.py`` records the next state of every fixture on this machine."""

import json
import math
import pathlib
import platform as _platform

import numpy as np
import torch

DATA = pathlib.Path(__file__).parent / "data"
# Measured: the three checkpoint fixtures' population means after 2 and 3 generations differ here
# from the machine that wrote them by at most 9.2e-8 relative (1-2 float32 ulps); an exported
# policy's actions by 9.0e-8 relative. The tolerance leaves a margin of about 100x.
RTOL = 1e-5
ATOL = 1e-6
# Times, and where one `fit` call ended: not part of a run's state.
NOT_STATE = {"seconds", "spent_seconds", "stopped_by"}


def platform() -> dict:
    """What decides a CPU run's last bits: the processor, torch's kernel level and the libraries."""
    import mujoco

    lines = _cpuinfo_lines()
    flags = next((line.split(":", 1)[1] for line in lines if line.startswith(("flags", "Features"))), "")
    model = next((line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")), "")
    return {
        "machine": _platform.machine(),
        "cpu": model,
        "cpu_flags": " ".join(sorted(flags.split())),
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "torch": torch.__version__,
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
    }


def _cpuinfo_lines() -> list[str]:
    try:
        return pathlib.Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return []


def _close(a, b, where: str) -> None:
    if isinstance(a, torch.Tensor) or isinstance(b, torch.Tensor) or isinstance(a, np.ndarray):
        a, b = torch.as_tensor(np.asarray(a)), torch.as_tensor(np.asarray(b))
        assert a.shape == b.shape and a.dtype == b.dtype, f"{where}: {a.shape} {a.dtype} against {b.shape} {b.dtype}"
        torch.testing.assert_close(a, b, rtol=RTOL, atol=ATOL, msg=lambda m: f"{where}: {m}")
    elif isinstance(a, dict):
        keys = a.keys() - NOT_STATE
        assert isinstance(b, dict) and keys == b.keys() - NOT_STATE, f"{where}: keys {sorted(a)} against {sorted(b)}"
        for key in keys:
            _close(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), f"{where}: {len(a)} items against {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            _close(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and not isinstance(b, bool) and isinstance(b, (int, float)):
        assert math.isclose(a, b, rel_tol=RTOL, abs_tol=ATOL), f"{where}: {a!r} against {b!r}"
    else:
        assert a == b, f"{where}: {a!r} against {b!r}"


def assert_same_settings(a, b) -> None:
    """Every setting of two trainers is the same: the checkpoint description without its numbers."""
    from evoes import checkpoint

    (da, ta), (db, tb) = checkpoint.encode(a.state_dict()), checkpoint.encode(b.state_dict())
    for description in (da, db):
        description.pop("history")
        description["budget"] = {k: v for k, v in (description["budget"] or {}).items() if k not in NOT_STATE}
        description["state"].pop("obs_stats")
    assert da == db, f"settings differ: {_first_difference(da, db)}"
    assert {k: (v.shape, v.dtype) for k, v in ta.items()} == {k: (v.shape, v.dtype) for k, v in tb.items()}


def assert_states_close(a, b) -> None:
    """Two trainers' numbers agree within the cross-processor tolerance: population, optimizer
    state, observation statistics, strategy state and history; counts and RNG streams exactly."""
    sa, sb = a.state_dict(), b.state_dict()
    _close(sa["population"], sb["population"], "population")
    _close(sa["optimizer"]["state"], sb["optimizer"]["state"], "optimizer.state")
    assert sa["rng"] == sb["rng"], "the RNG streams differ"
    _close(sa["obs_stats"], sb["obs_stats"], "obs_stats")
    _close(sa["strategy_state"], sb["strategy_state"], "strategy_state")
    _close(sa["history"], sb["history"], "history")
    assert a.generation == b.generation


def _first_difference(a, b, where="") -> str:
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b), key=str):
            if a.get(key) != b.get(key):
                return _first_difference(a.get(key), b.get(key), f"{where}.{key}")
    return f"{where or 'value'}: {a!r} against {b!r}"


def mean_of(trainer) -> list[list[float]]:
    """The population's mean (each component's for a mixture) as exact floats."""
    means = trainer.population.parameters()
    return [p.detach().reshape(-1).double().tolist() for p in means]


# -- the next state of each fixture, as recorded on one platform ------------------------------------
def reference_path(fixture: pathlib.Path) -> pathlib.Path:
    return fixture.with_name(fixture.name + ".next.json")


def recorded(fixture: pathlib.Path) -> dict:
    """What ``record`` wrote for ``fixture``: the platform and the values computed there."""
    return json.loads(reference_path(fixture).read_text())


def same_platform(reference: dict) -> bool:
    return reference["platform"] == platform()


def record(fixture: pathlib.Path, values: dict) -> None:
    reference_path(fixture).write_text(json.dumps({"platform": platform(), **values}, indent=1) + "\n")


if __name__ == "__main__":
    import sys

    sys.path[:0] = [str(pathlib.Path(__file__).parent), str(pathlib.Path(__file__).parent.parent)]
    from test_checkpoint import FIXTURES
    from test_export import POLICY_FIXTURE, POLICY_OBSERVATIONS

    import evoes
    from evoes import Trainer

    for path, _ in FIXTURES.values():
        resumed = Trainer.load(path, workers=0)
        resumed.fit(1, progress=False)
        record(path, {"generation": resumed.generation, "mean": mean_of(resumed)})
        print("recorded", reference_path(path))
    actions = evoes.load_policy(POLICY_FIXTURE)(POLICY_OBSERVATIONS)
    record(
        POLICY_FIXTURE,
        {"observations": POLICY_OBSERVATIONS.tolist(), "actions": np.asarray(actions, np.float64).tolist()},
    )
    print("recorded", reference_path(POLICY_FIXTURE))
