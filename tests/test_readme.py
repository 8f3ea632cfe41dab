"""Every Python example in the README runs as a user pastes it: piped into ``python -`` (no main
guard, no ``__file__``) and as a script file, from a fresh working directory.

Examples that train at the paper's scale are shrunk by plain text substitutions (population,
generations, budgets); everything else, workers included, runs as written."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"

#: (a string that identifies the example, [(text, replacement), ...]) to make it fit a test.
SHRINK = [
    ('"runs/cheetah-small"', [("population_size=200", "population_size=8"), ("trainer.fit(5,", "trainer.fit(1,")]),
    (
        '"runs/cheetah/run.ckpt"',
        [("population_size=1000", "population_size=8"), ("trainer.fit(100,", "trainer.fit(1,")],
    ),
    ("ppo = PPO(", [("budget, horizon = 20_000, 100", "budget, horizon = 400, 10")]),
    ("Trainer(strategy, env).fit()", [("MaxVar(population_size=500", "MaxVar(population_size=10")]),
    ("trainer.fit(300)", [("trainer.fit(300)", "trainer.fit(30)")]),
    # The cluster recipe's driver: a local Ray started for the run stands in for the cluster.
    (
        'ray_address="auto",',
        [
            ("population_size=10000", "population_size=8"),
            ('    ray_address="auto",\n', ""),
            ("trainer.fit(100,", "trainer.fit(1,"),
        ],
    ),
]


def examples() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


def shrunk(code: str) -> str:
    for marker, substitutions in SHRINK:
        if marker in code:
            for old, new in substitutions:
                assert old in code, f"the README example with {marker!r} does not contain {old!r}"
                code = code.replace(old, new)
    return code


def test_the_readme_has_examples_and_every_shrink_rule_still_applies():
    codes = examples()
    assert len(codes) >= 5
    for marker, _ in SHRINK:
        assert any(marker in code for code in codes), f"no README example contains {marker!r}"


@pytest.mark.parametrize("index", range(len(examples())))
def test_example_runs_piped_into_python(tmp_path, index):
    code = shrunk(examples()[index])
    done = subprocess.run([sys.executable, "-"], input=code, text=True, capture_output=True, cwd=tmp_path, timeout=240)
    assert done.returncode == 0, f"README example {index} failed:\n{code}\n--- stderr ---\n{done.stderr[-4000:]}"
    left = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.iterdir() if p.name != "runs")
    assert not left, f"README example {index} wrote {left} where it was pasted; examples write into runs/"


def test_locomotion_example_runs_as_a_script_without_a_main_guard(tmp_path):
    """The one example that starts worker processes, as a script file: workers must not re-run it."""
    code = next(shrunk(c) for c in examples() if '"runs/cheetah/run.ckpt"' in c)
    assert "__main__" not in code
    script = tmp_path / "train.py"
    script.write_text(code)
    done = subprocess.run([sys.executable, str(script)], text=True, capture_output=True, cwd=tmp_path, timeout=240)
    assert done.returncode == 0, done.stderr[-4000:]
    assert (tmp_path / "runs" / "cheetah" / "run.ckpt").exists()
