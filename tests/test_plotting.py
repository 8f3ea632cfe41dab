"""The run figure: the objective beside fitness and spread, colour bars, whole-number generations; and the
rule every figure follows: each sample drawn or counted on the figure, one colour scale for the heat-maps of
a figure, titles that say seed, samples and generation, and no "range over seeds" for one seed."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from evoes.outputs.plotting import (  # noqa: E402
    Generations,
    Samples,
    heatmaps_1d,
    heatmaps_2d,
    histograms_1d,
    run_figure,
    seed_bands,
)


def records(n):
    return [
        {
            "generation": g,
            "bc_mean": [0.0],
            "bc_std": [1.0 + g],
            "bc_min": [-1.0],
            "bc_max": [1.0],
            "fitness_max": g,
            "fitness_mean": g / 2,
            "objective": 0.1 * g,
        }
        for g in range(n)
    ]


def test_the_figure_shows_the_objective_with_markers_when_generations_are_few():
    bcs = [np.random.default_rng(g).normal(size=(20, 1)) for g in range(5)]
    fig = run_figure(records(5), bcs, [np.zeros(20)] * 5, list(range(5)))
    titles = [ax.get_title() for ax in fig.axes]
    assert any(t.startswith("objective") for t in titles)
    objective = next(ax for ax in fig.axes if ax.get_title().startswith("objective"))
    assert objective.lines[0].get_marker() == "o" and list(objective.lines[0].get_ydata()) == [
        0.1 * g for g in range(5)
    ]
    assert isinstance(objective.xaxis.get_major_locator(), MaxNLocator)
    assert any(ax.get_ylabel().startswith("share of the generation's samples") for ax in fig.axes)  # the colour bar


def test_long_runs_are_drawn_without_markers_and_final_samples_add_a_panel():
    bcs = [np.random.default_rng(g).normal(size=(20, 2)) for g in range(40)]
    plain = run_figure(records(40), bcs, [np.zeros(20)] * 40, list(range(40)))
    final = run_figure(records(40), bcs, [np.zeros(20)] * 40, list(range(40)), final=(bcs[-1], np.zeros(20), 40))
    objective = next(ax for ax in plain.axes if ax.get_title().startswith("objective"))
    assert objective.lines[0].get_marker() in (None, "None", "")
    assert len(final.axes) == len(plain.axes) + 1


def hidden(ax, values: np.ndarray, along_y: bool = False) -> int:
    """How many samples lie outside what ``ax`` shows, read from its limits: rows of (x, y), of x
    along the x axis, or (``along_y``) of a BC along the y axis, as in a heat-map over generations."""
    (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
    if along_y:
        return int(((values[:, 0] < y0) | (values[:, 0] > y1)).sum())
    x = values[:, 0]
    out = (x < x0) | (x > x1)
    if values.shape[1] > 1:
        out |= (values[:, 1] < y0) | (values[:, 1] > y1)
    return int(out.sum())


def assert_drawn_or_counted(ax, values: np.ndarray, along_y: bool = False) -> None:
    """Every sample is inside the axes, or a text on them says how many are not."""
    missing = hidden(ax, values, along_y)
    if missing:
        texts = [t.get_text() for t in ax.texts]
        assert any(f"{missing:,} of {len(values):,} samples" in t for t in texts), (missing, texts)


def population(n=1000, far=(250.0, 0.0), seed=0):
    """A cloud near the origin and one sample far out, beyond the 99.5th percentile of |BC|."""
    bc = np.random.default_rng(seed).normal(size=(n, 2))
    bc[0] = far
    return bc


def test_a_sample_beyond_a_2d_heatmaps_axes_is_counted_on_it():
    import matplotlib.pyplot as plt

    bc = population()
    fig, ax = plt.subplots()
    heatmaps_2d([ax], [Samples(bc, "maxent", 0, 59)])
    assert hidden(ax, bc) >= 1  # the far sample is beyond the axis rule's limit
    assert_drawn_or_counted(ax, bc)
    plt.close(fig)


def test_samples_beyond_a_1d_heatmaps_axes_are_counted_over_its_generations():
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(1)
    bcs = [rng.normal(size=(200, 1)) for _ in range(10)]
    bcs[4][:3] = 300.0
    fig, ax = plt.subplots()
    heatmaps_1d([ax], [Generations(bcs, list(range(10)), "standard", 0)])
    values = np.concatenate(bcs)
    assert hidden(ax, values, along_y=True) >= 3
    assert_drawn_or_counted(ax, values, along_y=True)
    plt.close(fig)


def test_nothing_is_written_when_every_sample_is_inside():
    import matplotlib.pyplot as plt

    bc = np.random.default_rng(2).uniform(-1, 1, size=(100, 2))
    fig, ax = plt.subplots()
    heatmaps_2d([ax], [Samples(bc, "maxvar", 0, 3)], limit=2.0)
    assert hidden(ax, bc) == 0 and not ax.texts
    plt.close(fig)


def test_a_histogram_draws_every_sample_even_a_far_single_one():
    import matplotlib.pyplot as plt

    bc = population()[:, :1]
    fig, ax = plt.subplots()
    histograms_1d(ax, [Samples(bc, "standard", 0, "after 60 generations")])
    assert hidden(ax, bc) == 0
    assert ax.get_yscale() == "log"  # one sample in a bin shows beside bins of hundreds
    assert "seed 0, after 60 generations" in ax.get_title() and "(1,000)" in ax.get_legend().get_texts()[0].get_text()
    plt.close(fig)


def test_the_heatmaps_of_one_figure_share_one_colour_scale_and_one_colour_bar():
    import matplotlib.pyplot as plt

    dense = np.random.default_rng(3).normal(scale=0.5, size=(2000, 2))
    sparse = np.random.default_rng(4).normal(scale=5.0, size=(2000, 2))
    fig, axes = plt.subplots(1, 2)
    heatmaps_2d(axes, [Samples(dense, "standard", 0, 59), Samples(sparse, "maxent", 0, 59)])
    images = [ax.images[0] for ax in axes]
    scales = {(im.norm.vmin, im.norm.vmax, type(im.norm).__name__) for im in images}
    assert len(scales) == 1
    highest = max(float(np.ma.max(im.get_array())) for im in images)
    assert images[0].norm.vmax == highest  # the scale spans the fullest cell of either panel
    colour_bars = [ax for ax in fig.axes if ax not in axes]
    assert len(colour_bars) == 1 and colour_bars[0].get_ylabel().startswith("share of the panel's samples")
    plt.close(fig)


def test_a_dominant_cell_puts_the_heatmaps_on_a_log_scale():
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    rng = np.random.default_rng(5)
    ring = rng.normal(size=(2000, 2))
    ring = 20 * ring / np.linalg.norm(ring, axis=1, keepdims=True)
    ring[:900] = 0.0  # perturbations that fell at the start
    fig, axes = plt.subplots(1, 2)
    heatmaps_2d(axes, [Samples(ring, "maxvar", 0, 59), Samples(rng.normal(scale=10, size=(2000, 2)), "maxent", 0, 59)])
    assert all(isinstance(ax.images[0].norm, LogNorm) for ax in axes)
    assert "log scale" in next(ax for ax in fig.axes if ax not in axes).get_ylabel()
    even, flat_axes = plt.subplots(1, 1)
    heatmaps_2d([flat_axes], [Samples(rng.uniform(-1, 1, size=(5000, 2)), "uniform", 0, 1)])
    assert not isinstance(flat_axes.images[0].norm, LogNorm)
    plt.close(fig)
    plt.close(even)


def test_titles_say_the_seed_the_samples_and_the_generation():
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2)
    heatmaps_2d(axes[:1], [Samples(population(), "maxent", 2, "after 60 generations")])
    heatmaps_1d(axes[1:], [Generations([np.zeros((200, 1))] * 5, [10, 11, 12, 13, 14], "standard", 1)])
    assert "seed 2, 1,000 samples, after 60 generations" in axes[0].get_title()
    assert "seed 1, 200 samples a generation, generations 10–14" in axes[1].get_title()
    plt.close(fig)


def test_range_over_seeds_only_with_more_than_one_seed():
    import matplotlib.pyplot as plt

    band = {"median": [1.0, 2.0, 3.0], "min": [0.5, 1.5, 2.0], "max": [1.5, 2.5, 4.0]}
    fig, (one, three) = plt.subplots(1, 2)
    seed_bands(one, {"maxent": band}, seeds=[0], title="max final distance")
    seed_bands(three, {"maxent": band}, seeds=[0, 1, 2], title="max final distance")
    assert "range" not in one.get_title() and "seed 0" in one.get_title()
    assert not one.collections  # no shaded band
    assert "range over seeds 0–2" in three.get_title() and len(three.collections) == 1
    plt.close(fig)


def _history(width, generations=3):
    return [
        {
            "generation": g,
            "bc_mean": [0.0] * width,
            "bc_std": [1.0 + j for j in range(width)],
            "bc_min": [-1.0] * width,
            "bc_max": [1.0] * width,
            "fitness_max": 1.0,
            "fitness_mean": 0.5,
            "objective": 0.1,
        }
        for g in range(generations)
    ]


@pytest.mark.parametrize(
    "behavior, width, x, y",
    [
        ("final_obs", 17, "obs[0]", "obs[1]"),
        ("final_xy", 2, "final x", "final y"),
        ("mean_xy", 2, "mean x", "mean y"),
        (None, 3, "BC 0", "BC 1"),
    ],
)
def test_a_run_figure_labels_the_axes_with_what_the_behaviour_is(behavior, width, x, y):
    import matplotlib.pyplot as plt

    from evoes.outputs.plotting import run_figure

    rng = np.random.default_rng(0)
    fig = run_figure(
        _history(width), [rng.normal(size=(20, width))] * 3, [np.zeros(20, int)] * 3, [0, 1, 2], behavior=behavior
    )
    scatter = fig.axes[0]
    assert (scatter.get_xlabel(), scatter.get_ylabel()) == (x, y)
    spread = fig.axes[3]
    labels = [t.get_text() for t in spread.get_legend().get_texts()]
    assert labels[:2] == [x, y] and len(labels) == width
    if width > 4:  # many entries: the legend sits beside the axes, not over the curves
        fig.canvas.draw()
        legend, axes = spread.get_legend().get_window_extent(), spread.get_window_extent()
        assert legend.x0 >= axes.x1
    plt.close(fig)


def test_a_behaviour_of_your_own_names_its_dimensions():
    from evoes.behaviors.builtin import dimension_names

    def reach(episode):
        return np.zeros(2)

    reach.dimensions = ("farthest x", "farthest y")
    assert dimension_names(reach, 2) == ["farthest x", "farthest y"]
    assert dimension_names("final_x", 1) == ["final x"] and dimension_names("my_bc", 2) == ["my_bc[0]", "my_bc[1]"]
