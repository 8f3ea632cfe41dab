"""Each experiment's smoke run at a tiny scale, and the resumable runs they are made of."""

import json
import os

import numpy as np
import pytest

from benchmarks import __main__ as cli
from benchmarks import adaptation, ant, cheetah, gmm, suite
from evoes import MaxVar, Trainer


def test_cli_lists_every_experiment(capsys):
    assert cli.main(["list"]) == 0
    listed = capsys.readouterr().out
    for name in ("interference", "cheetah", "ant", "adaptation", "gmm", "throughput", "memory"):
        assert name in listed


def test_interrupted_run_resumes_to_the_same_result(tmp_path):
    make = lambda: Trainer(MaxVar(population_size=8, sigma=0.5, lr=0.05), "evoes/InterferencePattern-v0", init_params=[1.0], workers=0)
    straight = suite.train(make, 4, suite.run_dir(tmp_path, "straight"))
    suite.train(make, 2, suite.run_dir(tmp_path, "resumed"))
    resumed = suite.train(make, 4, suite.run_dir(tmp_path, "resumed"))
    assert resumed.population.mean.tolist() == straight.population.mean.tolist()
    assert [r["generation"] for r in suite.load_history(tmp_path / "resumed")] == [0, 1, 2, 3]
    bcs, _ = suite.load_bcs(tmp_path / "resumed")
    assert len(bcs) == 4 and bcs[0].shape == (8, 1)


def test_statistics():
    bc = np.array([[3.0, 0.0], [-3.0, 0.0], [0.0, 3.0], [0.1, 0.1]])
    coverage = suite.two_d_coverage(bc, r=1.0)
    assert coverage["angular_coverage"] == 3 / 16 and coverage["interior_share"] == 0.25
    shares = suite.one_d_shares(bc, d=1.0)
    assert shares["share_beyond_plus_d"] == 0.25 and shares["share_beyond_minus_d"] == 0.25
    band = suite.band([[1, 2, 3], [3, 2, 1], [2, 2, 2]])
    assert band["median"] == [2, 2, 2] and band["min"] == [1, 2, 1] and band["max"] == [3, 2, 3]


def _check_summary(capsys, out, keys):
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("{")]
    summary = json.loads(lines[-1])
    for key in keys:
        assert key in summary
    for plot in summary["plots"]:
        assert os.path.getsize(plot) > 1000
    return summary


def test_cheetah_smoke(tmp_path, capsys):
    assert cheetah.main(["--scale", "tiny", "--out", str(tmp_path)]) == 0
    summary = _check_summary(capsys, tmp_path, ["strategies", "scale"])
    assert set(summary["strategies"]) == {"standard", "maxvar", "maxent"}
    assert "share_beyond_minus_d" in summary["strategies"]["maxent"]
    bc, component = suite.load_final_samples(tmp_path / "maxent" / "seed0")
    assert bc.shape == (16, 1) and summary["strategies"]["maxent"]["final_samples"] == 16
    assert summary["strategies"]["standard"]["forward_reach_vs_standard"] in (1.0, None)
    assert {os.path.basename(p) for p in summary["plots"]} >= {"final_population.png", "shares.png"}


def test_a_curve_settles_where_its_running_mean_stops_moving():
    from benchmarks.locomotion import settled_at

    assert settled_at([0.0] * 30 + [1.0] * 40) == 39
    assert settled_at([0.5] * 40) == 9
    assert settled_at([0.5] * 12) is None


@pytest.fixture(scope="module")
def ant_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("ant")
    assert ant.main(["--scale", "tiny", "--out", str(out)]) == 0
    return out


def test_ant_smoke(ant_runs):
    assert (ant_runs / "heatmaps.png").exists() and (ant_runs / "maxent" / "seed0" / "checkpoint.evoes").exists()
    bcs, _ = suite.load_bcs(ant_runs / "maxent" / "seed0")
    assert bcs[-1].shape == (8, 2)


def test_adaptation_smoke_reuses_pretrained_populations(ant_runs, tmp_path, capsys):
    argv = ["--domain", "ant", "--scale", "tiny", "--out", str(tmp_path), "--pretrained", str(ant_runs)]
    assert adaptation.main(argv) == 0
    summary = _check_summary(capsys, tmp_path, ["directions", "caption", "measure"])
    assert set(summary["directions"]) == {"+x"} and summary["directions"]["+x"]["target_reach"] == 0.05
    starts = summary["directions"]["+x"]["starts"]
    assert set(starts) == {"maxvar", "maxent", "random", "ppo"}
    assert starts["ppo"]["env_steps"] == starts["random"]["env_steps"]
    assert not (tmp_path / "pretrain").exists()


def test_cheetah_adaptation_runs_both_directions_against_the_random_start(tmp_path, capsys):
    assert adaptation.main(["--scale", "tiny", "--out", str(tmp_path), "--pretrained", str(tmp_path / "none")]) == 0
    summary = _check_summary(capsys, tmp_path, ["directions"])
    assert summary["env"] == "evoes/HalfCheetah-v5" and set(summary["directions"]) == {"+x", "-x"}
    for direction, entry in summary["directions"].items():
        starts = entry["starts"]
        assert entry["target_reach"] == starts["random"]["final_reach"]["median"]
        assert starts["ppo"]["env_steps"] == adaptation.TINY_PPO_STEPS
    history = suite.load_history(tmp_path / "-x" / "maxent" / "seed0")
    assert len(history) == adaptation.TINY.adapt_generations
    assert (tmp_path / "pretrain" / "maxent" / "seed0" / "checkpoint.evoes").exists()
    assert (tmp_path / "ppo" / "backward-seed0.json").exists() and (tmp_path / "ppo" / "seed0.json").exists()


def test_adaptation_strategies_pick_the_pretrained_starts_and_the_random_start_always_runs(ant_runs, tmp_path, capsys):
    argv = ["--domain", "ant", "--scale", "tiny", "--out", str(tmp_path), "--pretrained", str(ant_runs), "--strategies", "maxvar"]
    assert adaptation.main(argv) == 0
    summary = _check_summary(capsys, tmp_path, ["directions"])
    assert set(summary["directions"]["+x"]["starts"]) == {"maxvar", "random", "ppo"}
    assert (tmp_path / "maxvar" / "seed0").is_dir() and not (tmp_path / "maxent").exists()


@pytest.mark.parametrize("name, option", [("adaptation", "--domain"), ("gmm", "--domain"), ("cheetah", "--strategies"),
                                          ("ant", "--env"), ("interference", "--scale"),
                                          ("throughput", "--envs"), ("scaling", "--workers"), ("bullet", "--seeds"),
                                          ("paper-simulator", "--strategies")])
def test_each_experiment_lists_its_own_options(name, option, capsys):
    from benchmarks.__main__ import main

    with pytest.raises(SystemExit) as exit:
        main(["run", name, "--help"])
    assert exit.value.code == 0
    text = capsys.readouterr().out
    assert f"benchmarks run {name}" in text and option in text


def test_gmm_smoke(ant_runs, tmp_path, capsys):
    assert gmm.main(["--domain", "ant", "--scale", "tiny", "--out", str(tmp_path), "--pretrained", str(ant_runs)]) == 0
    summary = _check_summary(capsys, tmp_path, ["variants"])
    assert set(summary["variants"]["maxent"]) == {"one", "vanilla", "split"}
    _, components = suite.load_bcs(tmp_path / "split" / "maxent" / "seed0")
    assert set(components[-1]) <= {0, 1}
    assert len(suite.load_history(tmp_path / "vanilla" / "maxent" / "seed0")) == 2 * adaptation.TINY.generations


def test_cheetah_gmm_reports_each_component_of_the_final_populations(tmp_path, capsys):
    assert gmm.main(["--scale", "tiny", "--out", str(tmp_path), "--strategies", "maxent", "--pretrained", str(tmp_path / "none")]) == 0
    summary = _check_summary(capsys, tmp_path, ["variants"])
    assert set(summary["variants"]) == {"maxent"}
    split = summary["variants"]["maxent"]["split"]["per_component"][0]
    assert [c["component"] for c in split] == [0, 1] or len(split) == 1
    assert sum(c["samples"] for c in split) == adaptation.TINY.final_samples
    assert {"share_beyond_plus_d", "share_beyond_minus_d", "mean_final_position"} <= set(split[0])


def test_bullet_smoke(capsys):
    pytest.importorskip("pybullet_envs_gymnasium", exc_type=ImportError, reason='pybullet is not installed: pip install "evoes[bullet]"')
    from benchmarks import bullet

    argv = ["--envs", "HalfCheetahBullet", "AntBullet", "--seconds", "0.2", "--population", "4", "--horizon", "5",
            "--workers", "0", "--seeds", "0"]
    assert bullet.main(argv) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.startswith("{")]
    steps = [r for r in lines if r["kind"] == "env_steps"]
    assert [r["env"] for r in steps] == ["evoes/HalfCheetahBullet-v0", "evoes/AntBullet-v0"]
    assert all(r["steps"] > 0 and r["time_step_s"] == 0.0165 for r in steps)
    cheetah_run, ant_run = [r for r in lines if r["kind"] == "initial_population"]
    assert cheetah_run["engine"] == "gymnasium" and cheetah_run["episode_length_mean"] == 5
    x = cheetah_run["final_x"]
    assert x["min"] <= x["p5"] <= x["p95"] <= x["max"] and x["std"] > 0
    assert "final_y" in ant_run and "final_y" not in cheetah_run


def test_paper_simulator_smoke_compares_at_equal_generations(tmp_path, capsys):
    pytest.importorskip("pybullet_envs_gymnasium", exc_type=ImportError, reason='pybullet is not installed: pip install "evoes[bullet]"')
    from benchmarks import paper_simulator

    assert paper_simulator.main(["--scale", "tiny", "--strategies", "standard", "--out", str(tmp_path)]) == 0
    assert paper_simulator.main(["--scale", "tiny", "--strategies", "maxent", "--generations", "3", "--out", str(tmp_path)]) == 0
    summary = json.loads([line for line in capsys.readouterr().out.splitlines() if line.startswith("{")][-1])
    standard, maxent = summary["strategies"]["standard"], summary["strategies"]["maxent"]
    assert (standard["generations"], maxent["generations"]) == (2, 3)
    assert standard["forward_ratio_vs_standard"] == [[1.0, 1.0]]
    ratios, own, reference = maxent["forward_ratio_vs_standard"][0], maxent["per_seed"][0], standard["per_seed"][0]
    assert len(ratios) == 2 and ratios[1] == pytest.approx(own["max_x"][1] / reference["max_x"][1])
