"""The ``evoes`` command end to end on tiny configs: train, resume, plot, list, and every --help."""

import json
import os
import pathlib
import shutil
import subprocess
import sys

import matplotlib.image
import numpy as np
import pytest
import yaml

from evoes import MaxVar, Trainer, checkpoint, register_behavior
from evoes.behaviors import BEHAVIORS
from evoes.cli import main
from evoes.run.run_folder import load_bcs, load_history
from evoes.strategies import STRATEGIES
from helpers import forge

FIXTURE = pathlib.Path(__file__).parent / "data" / "main-v2.ckpt"

# A small config as a user writes it: a strategy, an env, a horizon and a budget.
MINIMAL = """\
strategy:
  name: maxent
  population_size: 8
  sigma: 0.02
  lr: 0.01
env: evoes/HalfCheetah-v5
horizon: 10
workers: 0
seed: 0
generations: 2
"""

INTERFERENCE = {
    "strategy": {"name": "maxent", "population_size": 8, "sigma": 0.5, "lr": 0.05},
    "env": "evoes/InterferencePattern-v0",
    "init_params": [1.0],
    "workers": 0,
    "generations": 2,
}


def config_file(tmp_path, config, name="run.yaml") -> str:
    path = tmp_path / name
    path.write_text(config if isinstance(config, str) else yaml.safe_dump(config))
    return str(path)


def strip(history):
    """Records without what differs between a straight and a resumed run: wall time, and which
    budget ended each ``fit`` (the resumed run has two)."""
    return [{k: v for k, v in r.items() if k not in ("seconds", "stopped_by")} for r in history]


def test_minimal_config_trains_into_a_run_directory(tmp_path, capsys):
    run_dir = tmp_path / "run"
    assert main(["train", config_file(tmp_path, MINIMAL), "--out", str(run_dir), "--quiet"]) == 0
    files = os.listdir(run_dir)
    assert {"config.yaml", "history.jsonl", "checkpoint.evoes", "bcs"} <= set(files)
    assert any(f.startswith("events.out.tfevents") for f in files)
    assert [r["generation"] for r in load_history(run_dir)] == [0, 1]
    generations, bcs, _ = load_bcs(run_dir)
    assert generations == [0, 1] and bcs[0].shape == (8, 1)
    resolved = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert resolved["strategy"]["kernel_std"] == 1.0 and resolved["strategy"]["l2"] == 0.0  # the API's defaults
    assert resolved["behavior"] == "final_x" and resolved["policy"] == "mlp" and resolved["horizon"] == 10
    trainer = Trainer.load(run_dir / "checkpoint.evoes", workers=0)
    assert trainer.generation == 2 and trainer.history[-1]["bc_std"] == load_history(run_dir)[-1]["bc_std"]
    assert "generation 2" in capsys.readouterr().out


def test_train_two_then_resume_two_equals_train_four(tmp_path):
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    config = config_file(tmp_path, INTERFERENCE)
    assert main(["train", config, "--set", "generations=4", "--out", str(straight), "--quiet"]) == 0
    assert main(["train", config, "--out", str(resumed), "--quiet"]) == 0
    assert main(["resume", str(resumed), "--generations", "2", "--quiet"]) == 0
    a, b = Trainer.load(straight / "checkpoint.evoes", workers=0), Trainer.load(resumed / "checkpoint.evoes", workers=0)
    assert b.generation == 4 and a.population.mean.tolist() == b.population.mean.tolist()
    assert strip(load_history(straight)) == strip(load_history(resumed))
    assert all(np.array_equal(x, y) for x, y in zip(load_bcs(straight)[1], load_bcs(resumed)[1]))
    assert yaml.safe_load((resumed / "config.yaml").read_text())["generations"] == 4
    # At its target, a plain resume says so and runs nothing.
    assert main(["resume", str(resumed), "--quiet"]) == 0
    assert Trainer.load(resumed / "checkpoint.evoes", workers=0).generation == 4
    # A run stopped before its target (the config asks for 4, the checkpoint is at 2) goes on to it.
    stopped = tmp_path / "stopped"
    assert main(["train", config, "--out", str(stopped), "--quiet"]) == 0
    full = yaml.safe_load((stopped / "config.yaml").read_text())
    (stopped / "config.yaml").write_text(yaml.safe_dump({**full, "generations": 4}))
    assert main(["resume", str(stopped), "--quiet"]) == 0
    assert Trainer.load(stopped / "checkpoint.evoes", workers=0).population.mean.tolist() == a.population.mean.tolist()


def test_train_refuses_a_used_run_directory_and_bad_configs(tmp_path, capsys):
    run_dir = str(tmp_path / "run")
    config = config_file(tmp_path, INTERFERENCE)
    assert main(["train", config, "--set", "generations=1", "--out", run_dir, "--quiet"]) == 0
    assert main(["train", config, "--out", run_dir, "--quiet"]) == 2
    assert f"evoes resume {run_dir}" in capsys.readouterr().err
    assert main(["train", config, "--set", "strategy.sigmaa=1", "--out", str(tmp_path / "other"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "run.yaml" in err and "'strategy.sigmaa'" in err and "did you mean 'sigma'?" in err
    assert not os.path.exists(tmp_path / "other")
    assert main(["resume", str(tmp_path), "--quiet"]) == 2
    assert "not a run directory" in capsys.readouterr().err
    for command in (
        ["export", str(tmp_path / "missing"), "--out", "p.npz"],
        ["render", str(tmp_path), "--out", "v.mp4"],
    ):
        assert main(command) == 2
        assert "no checkpoint at" in capsys.readouterr().err


def test_plot_draws_one_and_two_dimensional_runs(tmp_path, capsys):
    one = tmp_path / "one"
    assert main(["train", config_file(tmp_path, INTERFERENCE), "--out", str(one), "--quiet"]) == 0
    assert main(["plot", str(one)]) == 0
    image = matplotlib.image.imread(one / "plot.png")
    assert image.shape[0] > 100 and image.shape[1] > 300 and image.std() > 0
    two = {
        "strategy": {"name": "gmm", "base": "maxvar", "components": 2, "population_size": 4, "sigma": 0.1},
        "env": "evoes/PointMaze-v0",
        "horizon": 3,
        "workers": 0,
        "generations": 1,
    }
    run_dir = tmp_path / "two"
    assert main(["train", config_file(tmp_path, two, "two.yaml"), "--out", str(run_dir), "--quiet"]) == 0
    assert load_bcs(run_dir)[1][0].shape == (4, 2)
    out = tmp_path / "figure.png"
    assert main(["plot", str(run_dir), "--out", str(out)]) == 0
    assert matplotlib.image.imread(out).std() > 0
    assert main(["plot", str(tmp_path / "nothing")]) == 2


def test_plot_reads_the_run_folders_of_the_benchmarks(tmp_path):
    from benchmarks import suite

    make = lambda: Trainer(
        MaxVar(population_size=4, sigma=0.5), "evoes/InterferencePattern-v0", init_params=[1.0], workers=0
    )
    suite.train(make, 2, suite.run_dir(tmp_path, "bench"), workers=0)
    assert main(["plot", str(tmp_path / "bench")]) == 0
    assert matplotlib.image.imread(tmp_path / "bench" / "plot.png").std() > 0


def test_plot_evaluates_samples_of_the_final_population(tmp_path, capsys):
    from benchmarks import suite

    make = lambda: Trainer(
        MaxVar(population_size=4, sigma=0.5), "evoes/InterferencePattern-v0", init_params=[1.0], workers=0
    )
    suite.train(make, 2, suite.run_dir(tmp_path, "bench"), workers=0)
    plain, sampled = tmp_path / "plain.png", tmp_path / "sampled.png"
    assert main(["plot", str(tmp_path / "bench"), "--out", str(plain)]) == 0
    assert main(["plot", str(tmp_path / "bench"), "--samples", "300", "--workers", "0", "--out", str(sampled)]) == 0
    assert matplotlib.image.imread(sampled).shape[1] > matplotlib.image.imread(plain).shape[1]
    capsys.readouterr()
    assert main(["plot", str(tmp_path / "bench"), "--samples", "-3"]) == 2
    assert "--samples" in capsys.readouterr().err


def test_list_shows_every_registry(capsys):
    register_behavior("cli_test_behaviour", lambda episode: np.zeros(1), overwrite=True)
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in (
        STRATEGIES.names() + BEHAVIORS.names() + ["mlp", "linear", "constant", "evoes/Ant-v5", "evoes/PointMaze-v0"]
    ):
        assert name in out
    assert "cli_test_behaviour" in out
    assert "``" not in out and "final x position (info x_position" in out  # plain text, not reST
    assert main(["list", "strategies"]) == 0
    assert "final_x" not in capsys.readouterr().out


@pytest.mark.parametrize("command", ["train", "resume", "plot", "render", "export", "list"])
def test_every_command_has_help_with_an_example(command, capsys):
    with pytest.raises(SystemExit) as exit:
        main([command, "--help"])
    assert exit.value.code == 0
    out = capsys.readouterr().out
    assert "examples:" in out and f"evoes {command}" in out.split("examples:")[1]


def test_console_script_is_declared():
    from importlib.metadata import entry_points

    (script,) = [ep for ep in entry_points(group="console_scripts") if ep.name == "evoes"]
    assert script.load() is main


def test_every_shipped_config_builds(tmp_path):
    """configs/*.yaml (one per paper experiment) read and build a trainer; adaptation and the
    split GMM start from a checkpoint, given here by a tiny Ant run."""
    root = os.path.join(os.path.dirname(__file__), "..", "configs")
    names = sorted(f for f in os.listdir(root) if f.endswith(".yaml"))
    assert {
        "interference-maxvar.yaml",
        "interference-maxent.yaml",
        "cheetah.yaml",
        "ant.yaml",
        "adaptation.yaml",
        "gmm.yaml",
    } <= set(names)
    source = tmp_path / "ant"
    tiny = {
        "strategy": {"name": "maxent", "population_size": 4},
        "env": "evoes/Ant-v5",
        "horizon": 2,
        "workers": 0,
        "generations": 1,
    }
    assert main(["train", config_file(tmp_path, tiny, "tiny.yaml"), "--out", str(source), "--quiet"]) == 0
    from evoes.cli import config as configs

    for name in names:
        path = os.path.join(root, name)
        overrides = ["noise_table_size=1048576"]  # the default table for 10,000 samples takes seconds to fill
        if "init_from" in yaml.safe_load(open(path)):
            overrides.append(f"init_from={source}")
        config = configs.read(path, overrides)
        trainer = configs.build_trainer(config, name)
        assert trainer.strategy.population_size == config["strategy"].get("population_size", 1000)
        trainer.close()


def test_a_checkpoint_of_an_earlier_evoes_exports_through_the_command(tmp_path, capsys):
    from pathlib import Path

    fixture = Path(__file__).parent / "data" / "main-v2.ckpt"
    assert main(["export", str(fixture), "--out", str(tmp_path / "p.npz")]) == 0
    from evoes import load_policy

    policy = load_policy(tmp_path / "p.npz")
    assert policy.env_id == "CartPole-v1" and policy(np.zeros(4, dtype=np.float32)) in (0, 1)


def test_a_run_folder_of_an_earlier_evoes_with_checkpoint_pt_still_resumes_and_plots(tmp_path, capsys):
    run_dir = tmp_path / "old"
    assert main(["train", config_file(tmp_path, INTERFERENCE), "--out", str(run_dir), "--quiet"]) == 0
    (run_dir / "checkpoint.evoes").rename(run_dir / "checkpoint.pt")
    assert main(["resume", str(run_dir), "--generations", "1", "--quiet"]) == 0
    assert Trainer.load(run_dir / "checkpoint.pt", workers=0).generation == 3
    assert not (run_dir / "checkpoint.evoes").exists()
    assert main(["plot", str(run_dir), "--samples", "4", "--workers", "0"]) == 0


def test_a_python_run_with_log_dir_resumes_from_the_command_line(tmp_path):
    """``fit(log_dir=)`` writes the run's resolved config, so ``evoes resume`` goes on
    with a run started from Python, bit for bit, as with one started by ``evoes train``."""
    import torch

    def make():
        return Trainer(
            MaxVar(population_size=8, sigma=0.1), "Pendulum-v1", policy="linear", workers=0, horizon=10, seed=4
        )

    straight = make()
    straight.fit(3, progress=False)
    run_dir = tmp_path / "run"
    started = make()
    started.fit(2, progress=False, log_dir=run_dir, checkpoint_path=run_dir / "checkpoint.evoes")
    written = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert (
        written["strategy"]["name"] == "maxvar"
        and written["strategy"]["sigma"] == 0.1
        and written["policy"] == "linear"
    )
    assert (written["env"], written["horizon"], written["seed"], written["generations"]) == (
        {"id": "Pendulum-v1", "kwargs": {}},
        10,
        4,
        2,
    )
    assert main(["resume", str(run_dir), "--generations", "1", "--quiet"]) == 0
    resumed = Trainer.load(run_dir / "checkpoint.evoes")
    assert resumed.generation == 3 and torch.equal(resumed.population.mean, straight.population.mean)
    assert [r["generation"] for r in load_history(run_dir)] == [0, 1, 2]


def test_ctrl_c_during_train_keeps_the_checkpoint_and_says_how_to_resume(tmp_path, capsys, monkeypatch):
    straight, cut = tmp_path / "straight", tmp_path / "cut"
    config = config_file(tmp_path, {**INTERFERENCE, "generations": 4})
    assert main(["train", config, "--out", str(straight), "--quiet"]) == 0
    evaluate, calls = Trainer._evaluate, []

    def interrupted(self, *args):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return evaluate(self, *args)

    monkeypatch.setattr(Trainer, "_evaluate", interrupted)
    capsys.readouterr()
    assert main(["train", config, "--out", str(cut), "--quiet"]) == 130
    err = capsys.readouterr().err
    assert (
        err.strip()
        == f"evoes: interrupted after generation 2: `evoes resume {cut}` goes on (checkpoint {cut / 'checkpoint.evoes'})"
    )
    monkeypatch.setattr(Trainer, "_evaluate", evaluate)
    assert main(["resume", str(cut), "--quiet"]) == 0
    a, b = Trainer.load(straight / "checkpoint.evoes", workers=0), Trainer.load(cut / "checkpoint.evoes", workers=0)
    assert b.generation == 4 and a.population.mean.tolist() == b.population.mean.tolist()
    assert strip(load_history(straight)) == strip(load_history(cut))


# -- bounds: what a command reads, says and writes -------------------------------------------------------
@pytest.fixture
def small_run(tmp_path):
    run_dir = tmp_path / "run"
    Trainer(MaxVar(population_size=4, sigma=0.5), "evoes/InterferencePattern-v0", init_params=[1.0], workers=0).fit(
        2, progress=False, log_dir=run_dir, checkpoint_path=run_dir / "checkpoint.evoes"
    )
    return run_dir


def test_plot_prints_the_path_it_wrote(small_run, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    os.mkdir("figures")
    for out, written in (
        ("figures", os.path.join("figures", "plot.png")),
        ("noext", "noext.png"),
        ("f.pdf", "f.pdf"),
        (None, str(small_run / "plot.png")),
    ):
        assert main(["plot", str(small_run), *(["--out", out] if out else [])]) == 0
        assert capsys.readouterr().out.strip() == written and os.path.isfile(written)
    assert not os.path.exists("figures.png") and not os.path.exists("noext")
    assert main(["plot", str(small_run), "--out", "f.bogus"]) == 2
    assert "cannot write a .bogus image" in capsys.readouterr().err and not os.path.exists("f.bogus")


def test_what_a_command_reads_is_bounded(small_run, capsys, monkeypatch):
    from evoes.util import bounded_reads
    from evoes.run import run_folder

    assert main(["train", "/dev/zero"]) == 2
    assert "/dev/zero is larger than the 16 MiB a config may have" in capsys.readouterr().err
    limit = max(map(len, (small_run / "history.jsonl").read_text().splitlines(keepends=True)))
    monkeypatch.setattr(bounded_reads, "LINE_BYTES", limit)
    assert len(run_folder.load_history(small_run)) == 2
    with (small_run / "history.jsonl").open("a") as handle:
        handle.write('{"generation": 2, "x": "' + "a" * limit + '"}\n')
    assert main(["plot", str(small_run)]) == 2
    assert f"history.jsonl: line 3 is longer than the {limit} bytes a line may have" in capsys.readouterr().err
    monkeypatch.setattr(bounded_reads, "LINE_BYTES", 2**20)
    monkeypatch.setattr(run_folder, "BCS_BYTES", 1000)
    np.savez_compressed(
        small_run / "bcs" / "gen_0002.npz",
        bc=np.zeros((1000, 1), dtype=np.float32),
        component=np.zeros(1000, dtype=np.int8),
    )  # compresses to ~100 bytes
    assert main(["plot", str(small_run)]) == 2
    assert "gen_0002.npz unpacks to" in capsys.readouterr().err


def test_a_checkpoint_that_is_not_a_regular_file_is_refused():
    from evoes import AskTell, CheckpointError

    for load in (Trainer.load, AskTell.load):
        with pytest.raises(CheckpointError, match="/dev/zero: not a regular file"):
            load("/dev/zero")


def test_an_error_line_is_bounded(capsys):
    from evoes.cli import MESSAGE_LIMIT, one_line

    line = one_line(ValueError("x" * 10**6 + " the end"))
    assert (
        len(line) < MESSAGE_LIMIT + 100
        and line.startswith("xxx")
        and "the end" in line
        and "1,000,008 characters" in line
    )


# -- resume: every value checked where it is read, and blamed on the file it came from -----------------
CARTPOLE = {
    "strategy": {"name": "maxvar", "population_size": 4, "sigma": 0.1},
    "env": "CartPole-v1",
    "horizon": 5,
    "policy": "linear",
    "workers": 0,
    "generations": 1,
}


@pytest.fixture
def trained(tmp_path):
    """A one-generation CartPole run of `evoes train`, and the text of its config.yaml."""
    run_dir = tmp_path / "run"
    assert main(["train", config_file(tmp_path, CARTPOLE), "--out", str(run_dir), "--quiet"]) == 0
    return run_dir, (run_dir / "config.yaml").read_text()


def edited(run_dir, text, old, new):
    assert old in text
    (run_dir / "config.yaml").write_text(text.replace(old, new, 1))


@pytest.mark.parametrize(
    "old, new, key",
    [
        ("  sigma: 0.1", "  sigma: 0.5", "strategy.sigma"),
        ("  population_size: 4", "  population_size: 6", "strategy.population_size"),
        ("seed: 0", "seed: 3", "seed"),
        ("horizon: 5", "horizon: 7", "horizon"),
        ("policy: linear", "policy: mlp", "policy.name"),
        ("obs_probability: 0.01", "obs_probability: 0.5", "obs_probability"),
        ("  kwargs: {}", "  kwargs: {sutton_barto_reward: true}", "env.kwargs"),
    ],
)
@pytest.mark.parametrize("more", [[], ["--generations", "1"]])
def test_a_config_edit_the_checkpoint_would_override_is_refused_not_kept(trained, capsys, old, new, key, more):
    run_dir, text = trained
    edited(run_dir, text, old, new)
    assert main(["resume", str(run_dir), "--quiet", *more]) == 2
    err = capsys.readouterr().err
    assert f"{run_dir / 'config.yaml'}: {key} is " in err and "the checkpoint's" in err and "evoes train" in err, err
    assert Trainer.load(run_dir / "checkpoint.evoes", workers=0).generation == 1
    assert (run_dir / "config.yaml").read_text() == text.replace(old, new, 1)  # not rewritten with --generations


@pytest.mark.parametrize(
    "old, new, key",
    [
        ("generations: 1", "generations: -4", "generations must be positive"),
        ("checkpoint_every: 1", "checkpoint_every: 0", "checkpoint_every must be positive"),
        ("seconds: null", "seconds: -1", "seconds must be positive"),
        ("env_steps: null", "env_steps: 0", "env_steps must be positive"),
        ("engine: gymnasium", "engine: warp", "engine must be one of"),
        ("backend: serial", "backend: nope", "backend must be one of"),
        ("worker_timeout: 600.0", "worker_timeout: -1", "worker_timeout must be positive"),
        ("ray_address: null", "ray_address: bad addr", "ray_address must be"),
        ("ray_connect_timeout: 30.0", "ray_connect_timeout: 0", "ray_connect_timeout must be positive"),
        ("engine_threads: 1", "engine_threads: 0", "engine_threads must be positive"),
    ],
)
def test_a_bad_value_in_config_yaml_is_blamed_on_config_yaml(trained, capsys, old, new, key):
    run_dir, text = trained
    edited(run_dir, text, old, new)
    assert main(["resume", str(run_dir), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"error: {run_dir / 'config.yaml'}: {key}" in err and "checkpoint.evoes" not in err, err


@pytest.mark.parametrize(
    "name, replace",
    [
        ("history.jsonl", "dir"),
        ("progress.csv", "dir"),
        ("bcs", "file"),
        ("by_env_steps", "file"),
        ("config.yaml.tmp", None),
    ],
)
def test_the_run_folders_layout_is_checked_before_the_first_generation(trained, capsys, name, replace):
    import shutil

    run_dir, _ = trained
    path = run_dir / name
    if name == "config.yaml.tmp":  # not part of the layout: resuming goes on
        path.mkdir()
        assert main(["resume", str(run_dir), "--generations", "1", "--quiet"]) == 0
        return
    shutil.rmtree(path) if path.is_dir() else path.unlink()
    path.mkdir() if replace == "dir" else path.write_text("")
    before = sorted(os.listdir(run_dir))
    assert main(["resume", str(run_dir), "--generations", "1", "--quiet"]) == 2
    assert f"{path} is not a {'file' if replace == 'dir' else 'directory'}" in capsys.readouterr().err
    assert (
        sorted(os.listdir(run_dir)) == before and Trainer.load(run_dir / "checkpoint.evoes", workers=0).generation == 1
    )
    with pytest.raises(ValueError, match=f"{path} is not a"):
        Trainer(MaxVar(population_size=4), "CartPole-v1", policy="linear", horizon=3, workers=0).fit(
            1, progress=False, log_dir=run_dir
        )


def test_resume_says_a_folder_does_not_exist_or_was_trained_on_a_factory(tmp_path, capsys):
    import gymnasium as gym

    assert main(["resume", str(tmp_path / "nothere"), "--quiet"]) == 2
    assert f"{tmp_path / 'nothere'} does not exist" in capsys.readouterr().err
    run_dir = tmp_path / "pm"
    Trainer(MaxVar(population_size=4, sigma=0.1), lambda: gym.make("Pendulum-v1"), horizon=5, workers=0).fit(
        1, progress=False, log_dir=run_dir, checkpoint_path=run_dir / "checkpoint.evoes"
    )
    assert main(["resume", str(run_dir), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert (
        "was trained on an env instance or factory" in err
        and f"Trainer.load({str(run_dir)!r}, env=YOUR_ENV).fit()" in err
    )
    assert "must be a Gymnasium id" not in err
    assert Trainer.load(run_dir, env=lambda: gym.make("Pendulum-v1"), workers=0).generation == 1


# The CLI: each case is (files to write in tmp_path, argv, words of the one line on stderr).
RUN = (
    "strategy: {name: maxvar, population_size: 4, sigma: 0.5, lr: 0.05}\nenv: evoes/InterferencePattern-v0\n"
    "init_params: [1.0]\nworkers: 0\n"
)


LAUGHS = "".join(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 10)}]\n" for i in range(1, 8))


CLI_CASES = {
    "generations 0": (
        {"run.yaml": RUN + "generations: 0\n"},
        ["train", "run.yaml"],
        ["run.yaml", "generations must be positive"],
    ),
    "env_steps 0": ({"run.yaml": RUN + "env_steps: 0\n"}, ["train", "run.yaml"], ["run.yaml", "env_steps"]),
    "checkpoint_every 0": (
        {"run.yaml": RUN + "generations: 1\ncheckpoint_every: 0\n"},
        ["train", "run.yaml"],
        ["run.yaml", "checkpoint_every must be positive"],
    ),
    "generations 0 by --set": (
        {"run.yaml": RUN + "generations: 1\n"},
        ["train", "run.yaml", "--set", "generations=0"],
        ["run.yaml", "generations must be positive"],
    ),
    "duplicate top-level key": (
        {"run.yaml": RUN + "generations: 1\nworkers: 2\n"},
        ["train", "run.yaml"],
        ["run.yaml", "the key 'workers' is given twice", "line 6"],
    ),
    "duplicate key in a section": (
        {"run.yaml": RUN.replace("lr: 0.05", "lr: 0.05, sigma: 2") + "generations: 1\n"},
        ["train", "run.yaml"],
        ["run.yaml", "the key 'sigma' is given twice"],
    ),
    "duplicate key in --set": (
        {"run.yaml": RUN + "generations: 1\n"},
        ["train", "run.yaml", "--set", "env={id: a, id: b}"],
        ["--set", "the key 'id' is given twice"],
    ),
    "alias bomb": (
        {"run.yaml": "l0: &l0 [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n" + LAUGHS + RUN.replace("[1.0]", "*l7")},
        ["train", "run.yaml"],
        ["run.yaml", "aliases expand to more than 1,000,000 values"],
    ),
    "recursive alias": (
        {"run.yaml": RUN.replace("[1.0]", "&a [*a]") + "generations: 1\n"},
        ["train", "run.yaml"],
        ["run.yaml", "an alias refers to a node that contains it"],
    ),
    "deep nesting": (
        {"run.yaml": RUN + "generations: 1\nseed: " + "[" * 5000 + "]" * 5000 + "\n"},
        ["train", "run.yaml"],
        ["run.yaml", "nested more than 64 levels deep"],
    ),
    "invalid YAML": ({"run.yaml": "strategy: [\n"}, ["train", "run.yaml"], ["run.yaml is not valid YAML", "line 2"]),
    "binary config": ({"run.yaml": bytes(range(256)) * 4}, ["train", "run.yaml"], ["run.yaml is not a text file"]),
    "NUL bytes": ({"run.yaml": b"strategy: maxvar\x00\n"}, ["train", "run.yaml"], ["run.yaml is not a text file"]),
    "directory config": ({"conf/a": ""}, ["train", "conf"], ["conf is a directory, not a config file"]),
    "unwritable run directory": (
        {"run.yaml": RUN + "generations: 1\n"},
        ["train", "run.yaml", "--out", "/proc/evoes-run"],
        ["checkpoint_path /proc/evoes-run/checkpoint.evoes cannot be written"],
    ),
    "export --out a directory": (
        {"out/a": ""},
        ["export", str(FIXTURE), "--out", "out"],
        ["--out", "out is a directory"],
    ),
    "render --out a directory": (
        {"out/a": ""},
        ["render", str(FIXTURE), "--out", "out"],
        ["--out", "out is a directory"],
    ),
    "export a binary file": (
        {"x.ckpt": bytes(range(256))},
        ["export", "x.ckpt", "--out", "p.npz"],
        ["x.ckpt: not an evoes checkpoint"],
    ),
    "export a tampered file": (
        {"x.ckpt": "generation=-1"},
        ["export", "x.ckpt", "--out", "p.npz"],
        ["x.ckpt: the field 'generation' must be non-negative"],
    ),
    "render a tampered file": (
        {"x.ckpt": "horizon=0"},
        ["render", "x.ckpt", "--out", "v.mp4"],
        ["x.ckpt: the field 'horizon'"],
    ),
    "resume a tampered run": (
        {"run/x": "run", "run/checkpoint.evoes": "observation.clip=-1"},
        ["resume", "run"],
        ["checkpoint.evoes: the field 'observation.clip'"],
    ),
    "resume a nesting bomb": (
        {"run/x": "run", "run/checkpoint.evoes": "deep"},
        ["resume", "run"],
        ["checkpoint.evoes: its description nests arrays or objects more than 64 deep"],
    ),
    "plot a history that is not JSON lines": (
        {"run/history.jsonl": '{"generation": 0}\nnot json\n'},
        ["plot", "run"],
        ["run/history.jsonl: line 2 is not a history record"],
    ),
    "plot a history nested without bound": (
        {"run/history.jsonl": "[" * 100_000 + "]" * 100_000 + "\n"},
        ["plot", "run"],
        ["run/history.jsonl: line 1 is not a history record"],
    ),
    "plot a binary history": (
        {"run/history.jsonl": bytes(range(256))},
        ["plot", "run"],
        ["run/history.jsonl: not a history", "UTF-8"],
    ),
    "plot a BC file that is not one": (
        {"run/bcs/gen_0000.npz": b"PK\x03\x04 not a zip"},
        ["plot", "run"],
        ["run/bcs/gen_0000.npz: not a BC file"],
    ),
    "resume a run whose config repeats a key": (
        {"run/x": "run", "run/config.yaml": RUN + "generations: 1\ngenerations: 2\n"},
        ["resume", "run"],
        ["config.yaml: the key 'generations' is given twice"],
    ),
}


def _tampered(path: pathlib.Path, edit: str) -> None:
    """``path`` rewritten from the fixture with a ``key.sub=value`` (JSON value) edit, or ``deep``:
    a description nested 400 levels, either with its checksum recomputed."""
    description, tensors = checkpoint.read(FIXTURE)
    if edit == "deep":
        forge(
            path,
            json.dumps({**description, "history": [{"x": [[[[]]]]}]}).replace("[[[[]]]]", "[" * 400 + "]" * 400),
            tensors,
        )
        return
    keys, _, value = edit.partition("=")
    node = description
    for key in keys.split(".")[:-1]:
        node = node[key]
    node[keys.split(".")[-1]] = json.loads(value)
    checkpoint.write(path, description, tensors)


def _write_case(tmp_path, files: dict) -> None:
    for name, content in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if content == "run":  # a run directory of `evoes train` (2 generations), its checkpoint the fixture
            assert main(["train", str(write_run(tmp_path)), "--out", str(path.parent), "--quiet"]) == 0
            shutil.copy(FIXTURE, path.parent / "checkpoint.evoes")
        elif isinstance(content, bytes):
            path.write_bytes(content)
        elif name.endswith((".ckpt", ".pt", ".evoes")):
            _tampered(path, content)
        else:
            path.write_text(content)


def write_run(tmp_path) -> pathlib.Path:
    path = tmp_path / "good.yaml"
    path.write_text(
        "strategy: {name: maxvar, population_size: 8, sigma: 0.1, lr: 0.05}\nenv: CartPole-v1\n"
        "policy: {name: mlp, hidden: [8]}\nhorizon: 20\nseed: 3\nobs_probability: 0.5\n"
        "noise_table_size: 4096\nworkers: 0\ngenerations: 2\n"
    )
    return path


@pytest.mark.parametrize("case", list(CLI_CASES))
def test_cli_user_errors_are_one_line_naming_the_file_and_write_nothing(tmp_path, monkeypatch, capsys, case):
    files, argv, words = CLI_CASES[case]
    monkeypatch.chdir(tmp_path)
    _write_case(tmp_path, files)
    capsys.readouterr()
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"evoes {argv[0]}: error: ") and "Traceback" not in err, err
    for word in words:
        assert word in err, f"{word!r} not in {err!r}"
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before  # nothing written, no run directory
    assert not (tmp_path / "runs").exists()


def test_no_traceback_reaches_the_terminal_from_the_command(tmp_path):
    _tampered(tmp_path / "x.ckpt", "deep")
    (tmp_path / "dup.yaml").write_text("strategy: maxvar\nstrategy: maxent\n")
    for argv in (["export", "x.ckpt", "--out", "p.npz"], ["train", "dup.yaml"], ["train", "."]):
        done = subprocess.run(
            [sys.executable, "-m", "evoes", *argv], cwd=tmp_path, capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 2 and done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
        assert argv[1] in done.stderr or argv[1] == "." and "is a directory" in done.stderr


def test_train_encodes_the_checkpoint_once_before_the_first_generation_and_once_per_save(tmp_path, monkeypatch):
    """`evoes train` checks that the trainer can be saved once (the check before the run directory
    is made is the one the run goes on with), and each save encodes the state once and
    serialises the container once."""
    from evoes import checkpoint
    from evoes.checkpoint import container

    calls = {"encode": [], "serialise": []}
    encode, serialise = checkpoint.encode, container.save_tensors

    def counted_encode(state, **kwargs):
        calls["encode"].append(state["generation"])
        return encode(state, **kwargs)

    monkeypatch.setattr(checkpoint, "encode", counted_encode)
    monkeypatch.setattr(container, "save_tensors", lambda *a, **k: calls["serialise"].append(1) or serialise(*a, **k))
    assert main(["train", config_file(tmp_path, INTERFERENCE), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    assert calls == {
        "encode": [0, 1, 2],
        "serialise": [1, 1],
    }  # the check at generation 0, then a save after each generation


def test_train_and_fit_with_a_log_dir_write_one_config_the_same_way(tmp_path):
    """config.yaml has one writer (``config_file.fit_config``): the same run started by
    `evoes train` and by ``fit(log_dir=)`` writes the same keys, in the same order, with the same
    values but where the config names what the trainer does not keep (its starting ``init_params``)."""
    from evoes.cli import config as configs

    path = config_file(tmp_path, {**INTERFERENCE, "checkpoint_every": 2})
    assert main(["train", path, "--out", str(tmp_path / "cli"), "--quiet"]) == 0
    config = configs.read(path)
    trainer = configs.build_trainer(config, path)
    trainer.fit(**configs.fit_arguments(config), progress=False, log_dir=tmp_path / "python")
    cli, python = (yaml.safe_load((tmp_path / name / "config.yaml").read_text()) for name in ("cli", "python"))
    assert list(cli) == list(python)
    assert {key for key in cli if cli[key] != python[key]} == {"init_params"}
    assert (cli["init_params"], python["init_params"], cli["generations"], cli["checkpoint_every"]) == (
        [1.0],
        None,
        2,
        2,
    )
