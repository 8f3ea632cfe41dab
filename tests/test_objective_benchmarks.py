"""Evolvability Search and the novelty experiment: the measures, a short search, and smoke runs."""

import json
import os

import numpy as np
import pytest

from benchmarks import __main__ as cli
from benchmarks import evolvability_search, novelty
from evoes.envs import MOST_SENSITIVE_X


def test_cli_lists_the_new_experiments(capsys):
    assert cli.main(["list"]) == 0
    listed = capsys.readouterr().out
    assert "evolvability-search" in listed and "novelty" in listed


def test_offspring_are_evaluated_in_the_env_around_each_candidate():
    evaluator = evolvability_search.OffspringEvaluator()
    candidates = np.array([[1.0], [7.0]])
    bcs = evaluator.offspring_bcs(candidates, 50, 0.5, np.random.default_rng(0), 0)
    evaluator.close()
    assert bcs.shape == (2, 50, 1) and evaluator.evaluations == 100
    assert np.all(np.abs(bcs[0]) <= 5 * np.sin(3.5 / 5))  # offspring of x = 1 lie within 1 ± 5σ
    assert bcs[1].var() > 4 * bcs[0].var()  # the envelope 5 sin(x/5) is wider at 7 than at 1


def test_evolvability_measures_rank_a_spread_above_a_point():
    rng = np.random.default_rng(1)
    wide, narrow = rng.normal(0, 3.0, (200, 1)), rng.normal(0, 0.3, (200, 1))
    bcs = np.stack([narrow, wide])
    assert np.allclose(evolvability_search.evolvability(bcs, "maxvar"), [narrow.var(), wide.var()])
    entropy = evolvability_search.evolvability(bcs, "maxent")
    assert entropy[1] > entropy[0]


def test_evolvability_search_reaches_the_most_sensitive_point():
    settings = evolvability_search.Search(candidates=10, offspring=30, max_evaluations=30_000)
    result = evolvability_search.evolvability_search("maxvar", 0, settings)
    assert result["reached"] and abs(result["final_x"] - MOST_SENSITIVE_X) <= 0.25
    assert result["evaluations"] == 300 * result["generations"] <= 30_000


def test_evolvability_search_smoke(tmp_path, capsys):
    argv = [
        "--seeds",
        "1",
        "--candidates",
        "4",
        "--offspring",
        "10",
        "--max-evaluations",
        "200",
        "--max-generations",
        "2",
        "--es-populations",
        "10",
        "--out",
        str(tmp_path),
    ]
    assert evolvability_search.main(argv) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.startswith("{")]
    summary = lines[-1]
    assert set(summary["methods"]) == {
        "maxvar",
        "maxent",
        "maxvar-population10",
        "maxent-population10",
        "evolvability-search-maxvar",
        "evolvability-search-maxent",
    }
    assert [r["generations"] for r in lines[:-1] if r["method"] == "maxvar"] == [2]
    assert all(
        r["evaluations"] is None or r["evaluations"] <= 200
        for r in lines[:-1]
        if r["method"].startswith("evolvability-search")
    )
    assert json.load(open(tmp_path / "summary.json"))["experiment"] == "evolvability-search"


def test_maze_cells_and_coverage():
    free = novelty.free_cells()
    assert len(free) == 7 * 16
    start = np.array([[-1.0, 1.0]])
    assert novelty.cells_of(start) <= free and novelty.cells_of(np.array([[-1.0, 0.0]])).isdisjoint(free)
    curve = novelty.coverage_curve([start, start, np.array([[1.0, -1.0], [-1.0, 1.0]])])
    assert curve == [1 / 112, 1 / 112, 2 / 112]


def test_novelty_smoke(tmp_path, capsys):
    assert novelty.main(["--scale", "tiny", "--out", str(tmp_path)]) == 0
    summary = json.loads([line for line in capsys.readouterr().out.splitlines() if line.startswith("{")][-1])
    assert set(summary["strategies"]) == {"standard", "novelty"}
    assert summary["strategies"]["standard"]["env_steps"] == summary["strategies"]["novelty"]["env_steps"] == 2 * 8 * 10
    assert os.path.getsize(summary["plots"][0]) > 1000


def test_search_settings_are_checked():
    with pytest.raises(ValueError, match="elite must be in"):
        evolvability_search.Search(candidates=2, elite=2)
    with pytest.raises(ValueError, match="offspring must be at least 2"):
        evolvability_search.Search(offspring=1)
    with pytest.raises(ValueError, match="sigma and mutation must be positive"):
        evolvability_search.Search(mutation=0.0)
