"""Each experiment's smoke run at a tiny scale, and the resumable runs they are made of."""

import json
import math
import os
import re
import shutil
from dataclasses import replace

import numpy as np
import pytest

from benchmarks import __main__ as cli
from benchmarks import adaptation, ant, cheetah, gmm, suite
from evoes import MaxVar, Trainer
from evoes.run import run_folder


def test_cli_lists_every_experiment(capsys):
    assert cli.main(["list"]) == 0
    listed = capsys.readouterr().out
    for name in ("interference", "cheetah", "ant", "adaptation", "gmm", "throughput", "memory", "threads"):
        assert name in listed
    from benchmarks.__main__ import EXPERIMENTS

    columns = {line.index(description) for line, (_, description) in zip(listed.splitlines(), EXPERIMENTS.values())}
    assert len(columns) == 1  # the descriptions start in one column


def test_interrupted_run_resumes_to_the_same_result_with_the_workers_it_is_given(tmp_path):
    make = lambda: Trainer(
        MaxVar(population_size=8, sigma=0.5, lr=0.05), "evoes/InterferencePattern-v0", init_params=[1.0], workers=0
    )
    straight = suite.train(make, 4, suite.run_dir(tmp_path, "straight"), workers=0)
    suite.train(make, 2, suite.run_dir(tmp_path, "resumed"), workers=0)
    resumed = suite.train(make, 4, suite.run_dir(tmp_path, "resumed"), workers=1)
    assert resumed.population.mean.tolist() == straight.population.mean.tolist()
    assert (resumed.backend.name, resumed.backend.workers) == ("process", 1)  # the resume's workers, not the default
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


def test_cheetah_takes_the_authors_settings_and_standard_es_towards_minus_x(tmp_path, capsys):
    assert cheetah.main(["--scale", "tiny", "--out", str(tmp_path / "default"), "--strategies", "maxent"]) == 0
    default = Trainer.load(run_folder.checkpoint_path(tmp_path / "default" / "maxent" / "seed0"), workers=0)
    out = tmp_path / "authors"
    assert (
        cheetah.main(
            [
                "--scale",
                "tiny",
                "--out",
                str(out),
                "--strategies",
                "standard-backward",
                "maxent",
                "--deterministic-resets",
                "--no-position",
                "--bc-normalizer",
                "rank",
            ]
        )
        == 0
    )
    summary = _check_summary(capsys, out, ["strategies"])
    maxent = Trainer.load(run_folder.checkpoint_path(out / "maxent" / "seed0"), workers=0)
    backward = Trainer.load(run_folder.checkpoint_path(out / "standard-backward" / "seed0"), workers=0)
    assert not default.config.deterministic_resets and maxent.config.deterministic_resets
    assert default.policy.obs_dim == maxent.policy.obs_dim + 1  # the absolute x left out
    assert (default.strategy.bc_normalizer, maxent.strategy.bc_normalizer) == ("whiten", "rank")
    assert backward.fitness == "backward_x"
    assert summary["strategies"]["standard-backward"]["backward_reach_vs_standard_backward"] in (1.0, None)
    assert "standard" not in summary["strategies"] and summary["scale"]["position_in_inputs"] is False


def test_symmetry_smoke(tmp_path, capsys):
    from benchmarks import symmetry

    assert symmetry.main(["--scale", "tiny", "--out", str(tmp_path), "--strategies", "maxvar", "maxent"]) == 0
    summary = _check_summary(capsys, tmp_path, ["strategies"])
    assert set(summary["strategies"]) == {"maxvar", "maxent"} and summary["env"] == "evoes/SymmetricLine-v0"
    assert 0 <= summary["strategies"]["maxent"]["share_beyond_minus_d"] <= 1


def test_engine_agreement_rolls_the_same_samples_on_both_engines(tmp_path, capsys):
    from benchmarks import engine_agreement

    assert cheetah.main(["--scale", "tiny", "--out", str(tmp_path / "run"), "--strategies", "maxent"]) == 0
    capsys.readouterr()
    assert (
        engine_agreement.main(
            [
                "--run",
                str(tmp_path / "run" / "maxent" / "seed0"),
                "--samples",
                "6",
                "--workers",
                "0",
                "--distance",
                "0.01",
                "--out",
                str(tmp_path / "check"),
            ]
        )
        == 0
    )
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["max_abs_difference"] < 1e-6 and summary["mujoco"]["max_x"] == pytest.approx(
        summary["gymnasium"]["max_x"]
    )
    assert summary["mujoco"]["max_x"] != summary["mujoco"]["min_x"]


def test_reset_sensitivity_changes_only_the_start_state(tmp_path, capsys):
    from benchmarks import reset_sensitivity

    assert cheetah.main(["--scale", "tiny", "--out", str(tmp_path / "run"), "--strategies", "maxent"]) == 0
    run = str(tmp_path / "run" / "maxent" / "seed0")
    same = reset_sensitivity.evaluate(run, 1, 4, 0)
    assert np.array_equal(same, reset_sensitivity.evaluate(run, 1, 4, 0))
    assert not np.array_equal(same, reset_sensitivity.evaluate(run, 2, 4, 0))
    capsys.readouterr()
    assert (
        reset_sensitivity.main(["--run", run, "--samples", "4", "--workers", "0", "--out", str(tmp_path / "check")])
        == 0
    )
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["max_abs_difference"] > 0 and summary["reset_seeds"] == [1, 2]


def test_ant_falls_tells_falls_from_rises_and_slow_walkers():
    from benchmarks import ant_falls

    # x, y, length, ended early, final torso height
    rows = np.array(
        [[0.1, 0.0, 30, 1, 0.15], [0.5, 0.5, 80, 1, 1.05], [1.0, 0.0, 500, 0, 0.5], [12.0, 0.0, 500, 0, 0.6]]
    )
    stats = ant_falls.ending(rows, 500, r=4.0)
    assert stats["ended_early"] == 0.5 and stats["fell_below_0.2"] == 0.25 and stats["rose_above_1.0"] == 0.25
    assert stats["slow_walkers_within_r_half"] == 0.25 and stats["inside_r_half_that_ended_early"] == pytest.approx(
        2 / 3
    )
    profile = ant_falls.radial_profile(rows[:, :2], ring=5.0)
    assert profile["share"] == [0.75, 0.0, 0.25] and profile["edges"][:2] == [0.0, 5.0]


def test_why_forward_divides_reach_by_standard_es_trained_that_way_at_equal_generations(tmp_path, capsys):
    from benchmarks import why_forward

    assert (
        cheetah.main(["--scale", "tiny", "--out", str(tmp_path / "cheetah"), "--strategies", "standard", "maxent"]) == 0
    )
    assert (
        cheetah.main(
            [
                "--scale",
                "tiny",
                "--out",
                str(tmp_path / "why-forward" / "backward-ceiling"),
                "--strategies",
                "standard-backward",
            ]
        )
        == 0
    )
    shutil.copytree(tmp_path / "cheetah", tmp_path / "why-forward" / "horizon-330")
    capsys.readouterr()
    assert why_forward.main(["--results", str(tmp_path), "--out", str(tmp_path / "why-forward")]) == 0
    conditions = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["conditions"]
    entry = conditions["baseline (60 generations): maxent"]
    last = lambda run: suite.load_bcs(tmp_path / run / "seed0")[0][-1][:, 0]
    maxent, standard, backward = (
        last("cheetah/maxent"),
        last("cheetah/standard"),
        last("why-forward/backward-ceiling/standard-backward"),
    )
    assert entry["generations"] == entry["standard_generations"] == 2
    assert entry["forward_ratio_training"] == pytest.approx(maxent.max() / standard.max())
    assert entry["backward_ratio_training"] == pytest.approx(maxent.min() / backward.min())
    assert entry["backward_over_standard_forward_training"] == pytest.approx(-maxent.min() / standard.max())
    assert entry["final_samples_each"] == 16 and os.path.exists(tmp_path / "why-forward" / "reach_curves.png")
    assert entry["centre_training"] == pytest.approx(np.median(maxent)) and entry["spread_training"] == pytest.approx(
        maxent.std()
    )
    assert entry["standard_centre_training"] == pytest.approx(np.median(standard))
    first = lambda run: suite.load_bcs(tmp_path / run / "seed0")[0][0][:, 0]  # noqa: E731  (g // 2 of g = 1)
    assert entry["growth_from_generation"] == 1
    assert entry["spread_growth_per_generation"] == pytest.approx(maxent.std() - first("cheetah/maxent").std())
    assert entry["standard_centre_growth_per_generation"] == pytest.approx(
        np.median(standard) - np.median(first("cheetah/standard"))
    )
    other_setting = conditions["horizon 330: maxent"]
    assert "backward_ratio_training" not in other_setting and "at_standard_backward_generations" not in other_setting
    assert other_setting["backward_over_standard_forward_training"] == pytest.approx(-maxent.min() / standard.max())
    assert os.path.exists(tmp_path / "why-forward" / "reach_curves_by_condition.png")
    # a redraw without --strategies finds the -x run, the only one in its folder
    backward_folder = tmp_path / "why-forward" / "backward-ceiling"
    os.remove(backward_folder / "heatmaps.png")
    assert cheetah.main(["--figures-only", "--out", str(backward_folder)]) == 0
    assert os.path.exists(backward_folder / "heatmaps.png")
    shutil.rmtree(backward_folder / "standard-backward")
    with pytest.raises(SystemExit, match="holds no run folder of standard, maxvar, maxent, standard-backward"):
        cheetah.main(["--figures-only", "--out", str(backward_folder)])


def test_ant_runs_can_drop_the_upper_height_bound_and_only_ant_takes_it(tmp_path):
    from benchmarks import locomotion

    scale = replace(ant.SCALES["tiny"], upper_height_bound=False, position_in_inputs=False)
    assert locomotion.run_settings(scale, ant.ENV)["env_kwargs"] == {
        "exclude_current_positions_from_observation": True,
        "healthy_z_range": (0.2, math.inf),
    }
    assert "env_kwargs" not in locomotion.run_settings(ant.SCALES["tiny"], ant.ENV)
    with pytest.raises(SystemExit, match="--no-upper-height-bound: only Ant"):
        cheetah.main(["--scale", "tiny", "--no-upper-height-bound", "--out", str(tmp_path)])
    assert not os.listdir(tmp_path)


def test_ant_on_pybullet_keeps_the_position_where_the_scale_does_and_records_no_upper_bound(tmp_path):
    pytest.importorskip(
        "pybullet_envs_gymnasium", exc_type=ImportError, reason='pybullet is not installed: pip install "evoes[bullet]"'
    )
    import gymnasium as gym

    from benchmarks import locomotion

    tiny = ant.SCALES["tiny"]
    assert locomotion.run_settings(tiny, ant.BULLET)["env_kwargs"] == {"position_in_observation": True}
    assert "env_kwargs" not in locomotion.run_settings(replace(tiny, position_in_inputs=False), ant.BULLET)
    assert locomotion.run_settings(replace(tiny, upper_height_bound=False), ant.BULLET)["env_kwargs"] == {
        "position_in_observation": True
    }
    with_position, without = (
        gym.make(ant.BULLET, **locomotion.run_settings(scale, ant.BULLET).get("env_kwargs", {}))
        for scale in (tiny, replace(tiny, position_in_inputs=False))
    )
    assert with_position.observation_space.shape[0] == without.observation_space.shape[0] + 2
    with_position.close(), without.close()

    out = tmp_path / "ant-bullet"
    assert ant.main(["--scale", "tiny", "--env", ant.BULLET, "--strategies", "maxvar", "--out", str(out)]) == 0
    with open(out / "summary.json") as handle:
        summary = json.load(handle)
    assert summary["env"] == ant.BULLET
    assert summary["scale"]["position_in_inputs"] is True and summary["scale"]["upper_height_bound"] is False
    generations, bcs, _ = run_folder.load_bcs(str(out / "maxvar" / "seed0"))
    assert len(bcs) == tiny.generations and bcs[0].shape == (tiny.population, 2)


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
    argv = [
        "--domain",
        "ant",
        "--scale",
        "tiny",
        "--out",
        str(tmp_path),
        "--pretrained",
        str(ant_runs),
        "--strategies",
        "maxvar",
    ]
    assert adaptation.main(argv) == 0
    summary = _check_summary(capsys, tmp_path, ["directions"])
    assert set(summary["directions"]["+x"]["starts"]) == {"maxvar", "random", "ppo"}
    assert (tmp_path / "maxvar" / "seed0").is_dir() and not (tmp_path / "maxent").exists()


@pytest.mark.parametrize(
    "name, option",
    [
        ("adaptation", "--domain"),
        ("gmm", "--domain"),
        ("cheetah", "--strategies"),
        ("ant", "--env"),
        ("interference", "--scale"),
        ("throughput", "--envs"),
        ("scaling", "--workers"),
        ("bullet", "--seeds"),
        ("paper-simulator", "--strategies"),
    ],
)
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
    assert (
        gmm.main(
            [
                "--scale",
                "tiny",
                "--out",
                str(tmp_path),
                "--strategies",
                "maxent",
                "--pretrained",
                str(tmp_path / "none"),
            ]
        )
        == 0
    )
    summary = _check_summary(capsys, tmp_path, ["variants"])
    assert set(summary["variants"]) == {"maxent"}
    split = summary["variants"]["maxent"]["split"]["per_component"][0]
    assert [c["component"] for c in split] == [0, 1] or len(split) == 1
    assert sum(c["samples"] for c in split) == adaptation.TINY.final_samples
    assert {"share_beyond_plus_d", "share_beyond_minus_d", "mean_final_position"} <= set(split[0])


def test_figures_only_redraws_from_the_run_folders_under_the_figure_rule(ant_runs, monkeypatch, capsys):
    """--figures-only trains nothing, leaves summary.json as it is, and every figure it draws follows
    evoes.outputs.plotting's rule: one colour scale and one colour bar for a figure's heat-maps, titles with
    seed, samples and generation, no range over one seed, samples beyond the axes counted."""
    summary = (ant_runs / "summary.json").read_bytes()
    checkpoint = ant_runs / "maxent" / "seed0" / "checkpoint.evoes"
    stamp = checkpoint.stat().st_mtime_ns
    drawn = {}
    save = suite.save
    monkeypatch.setattr(suite, "save", lambda fig, out, name: drawn.setdefault(name, fig) and save(fig, out, name))
    monkeypatch.setattr("matplotlib.pyplot.close", lambda fig=None: None)
    assert ant.main(["--figures-only", "--out", str(ant_runs)]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[-1])["figures_only"] is True
    assert (ant_runs / "summary.json").read_bytes() == summary and checkpoint.stat().st_mtime_ns == stamp
    assert set(drawn) == {"heatmaps.png", "final_population.png", "max_distance.png", "coverage.png"}
    for name in ("heatmaps.png", "final_population.png"):
        panels = [ax for ax in drawn[name].axes if ax.images]
        assert len({(ax.images[0].norm.vmin, ax.images[0].norm.vmax) for ax in panels}) == 1
        assert len(drawn[name].axes) == len(panels) + 1  # one colour bar
        for ax in panels:
            assert "seed 0" in ax.get_title() and " samples, " in ax.get_title() and "generation" in ax.get_title()
    for ax in drawn["final_population.png"].axes[:3]:
        name = ax.get_title().split("\n")[0]
        bc = suite.load_final_samples(ant_runs / name / "seed0")[0]
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        hidden = int(((bc[:, 0] < x0) | (bc[:, 0] > x1) | (bc[:, 1] < y0) | (bc[:, 1] > y1)).sum())
        assert hidden == 0 or any(f"{hidden:,} of {len(bc):,} samples" in t.get_text() for t in ax.texts)
    for name in ("max_distance.png", "coverage.png"):
        for ax in drawn[name].axes:
            assert "range" not in ax.get_title() and "seed 0" in ax.get_title() and not ax.collections


def test_figures_only_says_which_run_folder_kept_no_samples(tmp_path):
    (tmp_path / "standard" / "seed0").mkdir(parents=True)
    (tmp_path / "summary.json").write_text(
        json.dumps({"env": "evoes/Ant-v5", "scale": suite.describe(ant.SCALES["tiny"])})
    )
    with pytest.raises(SystemExit, match="standard/seed0 kept no per-sample BCs"):
        ant.main(["--figures-only", "--out", str(tmp_path), "--strategies", "standard"])


def test_results_round_every_share_one_way_half_up_on_the_exact_value():
    from benchmarks.results_numbers import share

    assert [share(v) for v in (0.125, 0.975, 0.1495, 0.7625, 0.355, 1.0, 0.0)] == [
        "0.13",
        "0.98",
        "0.15",
        "0.76",
        "0.36",
        "1.00",
        "0.00",
    ]
    assert round(0.975, 2) == 0.97  # what float rounding would have written


def test_bullet_smoke(capsys):
    pytest.importorskip(
        "pybullet_envs_gymnasium", exc_type=ImportError, reason='pybullet is not installed: pip install "evoes[bullet]"'
    )
    from benchmarks import bullet

    argv = [
        "--envs",
        "HalfCheetahBullet",
        "AntBullet",
        "--seconds",
        "0.2",
        "--population",
        "4",
        "--horizon",
        "5",
        "--workers",
        "0",
        "--seeds",
        "0",
    ]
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
    pytest.importorskip(
        "pybullet_envs_gymnasium", exc_type=ImportError, reason='pybullet is not installed: pip install "evoes[bullet]"'
    )
    from benchmarks import paper_simulator

    assert paper_simulator.main(["--scale", "tiny", "--strategies", "standard", "--out", str(tmp_path)]) == 0
    assert (
        paper_simulator.main(
            ["--scale", "tiny", "--strategies", "maxent", "--generations", "3", "--out", str(tmp_path)]
        )
        == 0
    )
    summary = json.loads([line for line in capsys.readouterr().out.splitlines() if line.startswith("{")][-1])
    standard, maxent = summary["strategies"]["standard"], summary["strategies"]["maxent"]
    assert (standard["generations"], maxent["generations"]) == (2, 3)
    assert standard["forward_ratio_vs_standard"] == [[1.0, 1.0]]
    ratios, own, reference = maxent["forward_ratio_vs_standard"][0], maxent["per_seed"][0], standard["per_seed"][0]
    assert len(ratios) == 2 and ratios[1] == pytest.approx(own["max_x"][1] / reference["max_x"][1])
    assert sorted(os.path.basename(p) for p in summary["plots"]) == ["heatmaps.png", "reach.png"]
    for name in ("heatmaps.png", "reach.png"):
        os.utime(tmp_path / name, (0, 0))
    assert paper_simulator.main(["--figures-only", "--out", str(tmp_path)]) == 0  # redrawn from the run folders
    assert all(os.path.getmtime(tmp_path / name) > 0 for name in ("heatmaps.png", "reach.png"))


def test_paper_simulator_scale_records_what_its_runs_use():
    """summary.json's scale is the authors' setting the strategies and env are built from: ranked BCs,
    MaxEnt's bandwidth, and PyBullet's observation without the position unless the scale asks for it."""
    from benchmarks import paper_simulator

    for scale in paper_simulator.SCALES.values():
        assert scale.bc_normalizer == "rank" and not scale.position_in_inputs and scale.deterministic_resets
        described = suite.describe(scale)
        assert (described["bc_normalizer"], described["position_in_inputs"]) == ("rank", False)
        for name in ("maxvar", "maxent"):
            assert paper_simulator.make_strategy(name, scale).bc_normalizer == "rank"
        assert paper_simulator.env_settings(scale) == {}
    whitened = replace(paper_simulator.SCALES["tiny"], bc_normalizer="whiten", kernel_std=2.0, position_in_inputs=True)
    assert paper_simulator.make_strategy("maxent", whitened).bc_normalizer == "whiten"
    assert paper_simulator.make_strategy("maxent", whitened).kernel_std == 2.0
    assert paper_simulator.env_settings(whitened) == {"env_kwargs": {"position_in_observation": True}}


def test_make_figures_redraws_committed_run_folders_only():
    """Every folder `make figures` redraws is a committed experiment output (a summary.json that
    names the experiment the target runs), so the target cannot point at a run that is not there."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with open(os.path.join(root, "Makefile")) as handle:
        target = handle.read().split("\nfigures:", 1)[1].split("\n\n", 1)[0].replace("\\\n", " ")
    loop = re.search(r"for run in ([^;]+); do (.*?) \|\| exit 1; done", target)
    commands = [loop.group(2).replace("$$run", name) for name in loop.group(1).split()]
    commands += [line.strip() for line in target.splitlines() if "benchmarks run" in line and "$$run" not in line]
    assert len(commands) > 20
    for command in commands:
        experiment = re.search(r"benchmarks run (\S+)", command).group(1)
        out = re.search(r"--out (\S+)", command)
        folder = out.group(1) if out else "results/why-forward"
        with open(os.path.join(root, folder, "summary.json")) as handle:
            assert json.load(handle)["experiment"] == experiment, command


def test_gradient_noise_draws_independent_training_gradients_from_one_state(tmp_path, capsys):
    from benchmarks import gradient_noise

    make = lambda: Trainer(
        MaxVar(population_size=8, sigma=0.05, lr=0.01), "evoes/SymmetricLine-v0", horizon=10, seed=3, workers=0
    )
    run = suite.run_dir(tmp_path, "run")
    suite.train(make, 2, run, workers=0)
    grads, about = gradient_noise.gradients(run, 3, 0)
    assert about["generation"] == 2 and about["population"] == 8 and grads.shape == (3, about["parameters"])
    assert not np.allclose(grads[0], grads[1]) and not np.allclose(grads[1], grads[2])
    again, _ = gradient_noise.gradients(run, 3, 0)
    assert np.array_equal(grads, again)

    trainer = Trainer.load(run_folder.checkpoint_path(run), workers=0)
    try:
        assert np.array_equal(about["mean_after"], trainer.population.mean.detach().double().numpy())
        trainer.step()  # the run's own next generation: its gradient is the first draw's
        first = np.concatenate([p.grad.detach().double().flatten().numpy() for p in trainer.population.parameters()])
    finally:
        trainer.close()
    assert np.array_equal(first, grads[0])

    out = tmp_path / "out"
    assert gradient_noise.main(["--runs", run, "--draws", "3", "--workers", "0", "--out", str(out)]) == 0
    (entry,) = json.loads(capsys.readouterr().out.splitlines()[-1])["runs"].values()
    assert (
        entry["strategy"] == "maxvar" and entry["draws"] == 3 and -1 <= entry["cosine_min"] <= entry["cosine_max"] <= 1
    )
    with pytest.raises(SystemExit):
        gradient_noise.main(["--runs", str(tmp_path / "nothing"), "--out", str(out)])
    with pytest.raises(SystemExit):
        gradient_noise.main(["--runs", run, "--draws", "1", "--out", str(out)])


def test_gradient_agreement_recovers_the_population_of_cosine_one_half():
    from benchmarks import gradient_noise

    rng = np.random.default_rng(0)
    signal = rng.standard_normal(20_000)
    signal /= np.linalg.norm(signal)
    population, half = 200, 600  # noise variance v / n with v / |g|^2 = 600
    noise = rng.standard_normal((6, signal.size)) * np.sqrt(half / population / signal.size)
    found = gradient_noise.agreement(signal + noise, population)
    assert found["cosine_mean"] == pytest.approx(1 / (1 + half / population), rel=0.05)
    assert found["cosine_standard_error"] < 0.01 and found["cosine_of_random_directions_sd"] == 1 / np.sqrt(20_000)
    assert found["population_for_cosine_one_half"] == pytest.approx(half, rel=0.1)
    assert found["cosine_predicted_at_paper_population"] == pytest.approx(1 / (1 + half / 10_000), rel=0.01)
    pure_noise = gradient_noise.agreement(rng.standard_normal((4, 1000)), population)
    assert (
        abs(pure_noise["cosine_mean"]) < 4 * pure_noise["cosine_standard_error"]
        and abs(pure_noise["same_sign_median"] - 0.5) < 0.06
    )


def test_distance_of_the_statistics_is_an_option_and_must_be_positive(capsys):
    scale, _ = suite.parse("ant", ant.SCALES, ["--scale", "tiny", "--distance", "0.5"])
    assert scale.distance == 0.5 and suite.parse("ant", ant.SCALES, ["--scale", "tiny"])[0].distance == 0.05
    for bad in ("0", "-1", "nan"):
        with pytest.raises(SystemExit):
            suite.parse("ant", ant.SCALES, ["--distance", bad])
        assert "--distance must be a positive number of metres" in capsys.readouterr().err
