"""The run figure: the objective beside fitness and spread, colour bars, whole-number generations."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from evoes.plotting import run_figure  # noqa: E402


def records(n):
    return [{"generation": g, "bc_mean": [0.0], "bc_std": [1.0 + g], "bc_min": [-1.0], "bc_max": [1.0], "fitness_max": g,
             "fitness_mean": g / 2, "objective": 0.1 * g} for g in range(n)]


def test_the_figure_shows_the_objective_with_markers_when_generations_are_few():
    bcs = [np.random.default_rng(g).normal(size=(20, 1)) for g in range(5)]
    fig = run_figure(records(5), bcs, [np.zeros(20)] * 5, list(range(5)))
    titles = [ax.get_title() for ax in fig.axes]
    assert any(t.startswith("objective") for t in titles)
    objective = next(ax for ax in fig.axes if ax.get_title().startswith("objective"))
    assert objective.lines[0].get_marker() == "o" and list(objective.lines[0].get_ydata()) == [0.1 * g for g in range(5)]
    assert isinstance(objective.xaxis.get_major_locator(), MaxNLocator)
    assert any(ax.get_ylabel() == "share of the samples" for ax in fig.axes)  # the heat-map's colour bar


def test_long_runs_are_drawn_without_markers_and_final_samples_add_a_panel():
    bcs = [np.random.default_rng(g).normal(size=(20, 2)) for g in range(40)]
    plain = run_figure(records(40), bcs, [np.zeros(20)] * 40, list(range(40)))
    final = run_figure(records(40), bcs, [np.zeros(20)] * 40, list(range(40)), final=(bcs[-1], np.zeros(20), 40))
    objective = next(ax for ax in plain.axes if ax.get_title().startswith("objective"))
    assert objective.lines[0].get_marker() in (None, "None", "")
    assert len(final.axes) == len(plain.axes) + 1
