"""Scripts without a main guard, programs piped to ``python -``: worker processes must not re-run them."""

import json
import subprocess
import sys
import textwrap

import pytest

from evoes import Trainer
from evoes.util.errors import EvaluationError
from evoes.strategies import StandardES

# No ``if __name__ == "__main__":``: a spawned worker that imported this would train again.
SCRIPT = textwrap.dedent(
    """
    import json
    from evoes import Trainer
    from evoes.strategies import StandardES

    def tilt(episode):  # defined in __main__: it reaches the workers inside the pickled spec
        return [episode.total_return, float(episode.observation[2])]

    trainer = Trainer(StandardES(population_size=8, sigma=0.1), "CartPole-v1", behavior=tilt, workers=2, horizon=20, seed=5)
    history = trainer.fit(2, progress=False)
    trainer.close()
    print("RESULT", json.dumps([[r["fitness_mean"], r["bc_mean"]] for r in history]))
    """
)


def _tilt(episode):
    return [episode.total_return, float(episode.observation[2])]


@pytest.fixture(scope="module")
def expected():
    trainer = Trainer(
        StandardES(population_size=8, sigma=0.1), "CartPole-v1", behavior=_tilt, workers=0, horizon=20, seed=5
    )
    return [[r["fitness_mean"], r["bc_mean"]] for r in trainer.fit(2, progress=False)]


def _result(completed) -> list:
    assert completed.returncode == 0, completed.stderr[-3000:]
    lines = [line for line in completed.stdout.splitlines() if line.startswith("RESULT ")]
    assert len(lines) == 1, completed.stdout  # the script ran once, not again in each worker
    return json.loads(lines[0][len("RESULT ") :])


def test_script_without_main_guard_trains_with_workers(tmp_path, expected):
    script = tmp_path / "train.py"
    script.write_text(SCRIPT)
    completed = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=240, cwd=tmp_path)
    assert _result(completed) == expected


def test_program_piped_to_python_stdin_trains_with_workers(tmp_path, expected):
    completed = subprocess.run(
        [sys.executable, "-"], input=SCRIPT, capture_output=True, text=True, timeout=240, cwd=tmp_path
    )
    assert _result(completed) == expected


def _explode(message):
    raise RuntimeError(message)


def _exit_now(code):
    import os

    os._exit(code)


class _Unbuildable:
    """A behaviour that pickles but cannot be rebuilt in a worker: it fails there at start."""

    def __init__(self, rebuild, argument):
        self.rebuild, self.argument = rebuild, argument

    def __call__(self, episode):
        return [episode.total_return]

    def __reduce__(self):
        return self.rebuild, (self.argument,)


def test_worker_that_fails_at_start_reports_its_own_exception_and_traceback():
    trainer = Trainer(
        StandardES(population_size=4),
        "CartPole-v1",
        behavior=_Unbuildable(_explode, "no GPU in this worker"),
        workers=1,
        horizon=5,
    )
    with pytest.raises(EvaluationError) as caught:
        trainer.fit(1, progress=False)
    message = str(caught.value)
    assert "RuntimeError: no GPU in this worker" in message
    assert "while starting" in message and "Traceback (most recent call last)" in message and "_explode" in message


def test_worker_that_exits_at_start_reports_its_real_exit_code():
    trainer = Trainer(
        StandardES(population_size=4), "CartPole-v1", behavior=_Unbuildable(_exit_now, 7), workers=1, horizon=5
    )
    with pytest.raises(EvaluationError, match=r"worker process 0 \(pid \d+\) exited with code 7 while starting"):
        trainer.fit(1, progress=False)
