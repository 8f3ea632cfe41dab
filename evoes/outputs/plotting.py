"""Figures of a run: where the population's samples end up (BC heat-maps) and how it got there.

The heat-maps are the paper's figures 1 and 2; ``benchmarks`` draws its figures with them too.
Every figure drawn here follows one rule, so that a figure hides nothing:
- every sample is drawn, or the axes it is drawn on say how many of them fall outside (``note_outside``);
- the heat-maps of one figure share one colour scale, logarithmic where one cell holds far more than
  the others (``colour_scale``), with one colour bar;
- titles say the seed(s), the number of samples and the generation (``Samples``, ``Generations``);
- a band "range over seeds" is drawn only where there is more than one seed (``seed_bands``).
"""

from dataclasses import dataclass
from typing import Sequence

import numpy as np

#: A heat-map is drawn on a log colour scale when its fullest cell holds more than this many times
#: the median of the non-empty cells (one cell, such as the origin's, would otherwise wash out the rest).
DOMINANT_CELL = 20.0


def axis_limit(values) -> float:
    """The half-width of a heat-map's axes for ``values``: the 99.5th percentile of their absolute
    values, so a few outliers do not squeeze the rest into the middle; 1 when they are all 0.
    The samples beyond it are counted on the figure (``note_outside``)."""
    return float(np.percentile(np.abs(values), 99.5)) or 1.0


def seed_text(seeds) -> str:
    """``seed 0``, ``seeds 0–2`` or ``seeds 0, 3``; ``seed not known`` for None."""
    if seeds is None:
        return "seed not known"
    seeds = [int(s) for s in np.atleast_1d(seeds)]
    if len(seeds) == 1:
        return f"seed {seeds[0]}"
    if seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"seeds {seeds[0]}–{seeds[-1]}"
    return "seeds " + ", ".join(map(str, seeds))


def generation_text(generation) -> str:
    """An int is a training generation's samples (``generation 59``); a string is said as it is
    (``after 60 generations`` for samples of a final population)."""
    return f"generation {generation}" if isinstance(generation, (int, np.integer)) else str(generation)


@dataclass(frozen=True)
class Samples:
    """One set of samples' BCs for a panel, with what its title must say: what they are
    (``label``), their seed and their generation."""

    bc: np.ndarray
    label: str
    seed: int | Sequence[int] | None
    generation: int | str

    def title(self) -> str:
        return f"{self.label}\n{seed_text(self.seed)}, {len(self.bc):,} samples, {generation_text(self.generation)}"


@dataclass(frozen=True)
class Generations:
    """One run's samples generation by generation (a 1-D heat-map's columns)."""

    bcs: list
    generations: list
    label: str
    seed: int | None

    def title(self) -> str:
        sizes = sorted({len(b) for b in self.bcs})
        each = f"{sizes[0]:,}" if len(sizes) == 1 else f"{sizes[0]:,}–{sizes[-1]:,}"
        return (
            f"{self.label}\n{seed_text(self.seed)}, {each} samples a generation, "
            f"generations {self.generations[0]}–{self.generations[-1]}"
        )


def outside(values: np.ndarray, limit: float) -> np.ndarray:
    """Which rows of ``values`` (samples × coordinates drawn) lie beyond ±``limit`` in any coordinate."""
    values = np.asarray(values).reshape(len(values), -1)
    return (np.abs(values) > limit).any(axis=1)


def note_outside(ax, values: np.ndarray, limit: float, unit: str = "m"):
    """Write on ``ax`` how many of ``values`` (samples × the coordinates drawn) fall outside ±``limit``,
    and how far the farthest of them is; nothing when all are inside. Returns the text artist or None."""
    values = np.asarray(values).reshape(len(values), -1)
    beyond = outside(values, limit)
    if not beyond.any():
        return None
    if values.shape[1] == 1:
        low, high = float(values.min()), float(values.max())
        extent = f"x from {low:+.0f} to {high:+.0f} {unit}"
    else:
        extent = f"farthest {float(np.linalg.norm(values, axis=1).max()):.1f} {unit} from the origin"
    share = 100 * beyond.mean()
    text = f"{int(beyond.sum()):,} of {len(values):,} samples ({share:.1f} %) outside the axes,\n{extent}"
    return ax.text(
        0.02,
        0.98,
        text,
        transform=ax.transAxes,
        ha="left",
        va="top",
        fontsize=6.5,
        bbox=dict(boxstyle="round,pad=0.2", facecolor="white", alpha=0.8, linewidth=0),
    )


def colour_scale(images: list[np.ndarray]):
    """One colour scale for all ``images`` of a figure: linear from 0, or logarithmic from the
    smallest non-empty cell where the fullest cell holds more than ``DOMINANT_CELL`` times the
    median non-empty cell."""
    from matplotlib.colors import LogNorm, Normalize

    values = np.concatenate([np.ravel(i) for i in images])
    filled = values[values > 0]
    if not len(filled):
        return Normalize(0, 1)
    if filled.max() > DOMINANT_CELL * np.median(filled):
        return LogNorm(filled.min(), filled.max())
    return Normalize(0, filled.max())


def _draw_images(axes, images, extents, label: str):
    """``images`` on ``axes`` with one shared scale (empty cells white) and one colour bar."""
    import matplotlib

    norm = colour_scale(images)
    cmap = matplotlib.colormaps["magma"].with_extremes(bad="white")
    shown = None
    for ax, image, extent in zip(axes, images, extents):
        masked = np.ma.masked_where(image <= 0, image)
        shown = ax.imshow(
            masked, origin="lower", aspect="auto", extent=extent, cmap=cmap, norm=norm, interpolation="nearest"
        )
    scale = "log scale" if type(norm).__name__ == "LogNorm" else "linear"
    bar = axes[0].figure.colorbar(
        shown, ax=list(axes), label=f"{label} ({scale})", shrink=0.8 if len(axes) < 4 else 0.6
    )
    return bar


def heatmaps_1d(axes, runs: list[Generations], limit: float | None = None, bins: int = 60, ylabel: str = "final x"):
    """Generations along x, the histogram of the first BC along y (share of each generation's
    samples), one panel a run as in figure 1, on one colour scale; the samples beyond ±``limit``
    (default: ``axis_limit`` of all of them) are counted on each panel. Returns the colour bar."""
    axes = list(np.ravel(axes))
    every = np.concatenate([np.concatenate([b[:, 0] for b in run.bcs]) for run in runs])
    limit = limit or axis_limit(every)
    edges = np.linspace(-limit, limit, bins + 1)
    images, extents = [], []
    for run in runs:
        images.append(np.stack([np.histogram(b[:, 0], edges)[0] / len(b) for b in run.bcs], axis=1))
        first = run.generations[0]
        extents.append((first - 0.5, first + len(run.bcs) - 0.5, -limit, limit))
    bar = _draw_images(axes, images, extents, "share of the generation's samples")
    for ax, run in zip(axes, runs):
        ax.set_title(run.title(), fontsize=9)
        ax.set(xlabel="generation", ylabel=ylabel)
        note_outside(ax, np.concatenate([b[:, 0] for b in run.bcs]), limit)
        integer_ticks(ax)
    return bar


def heatmaps_2d(
    axes,
    panels: list[Samples],
    limit: float | None = None,
    bins: int = 50,
    labels: Sequence[str] = ("final x", "final y"),
):
    """The 2-D histograms of final (x, y) as in figure 2 (share of each panel's samples), on one
    colour scale with one colour bar; the samples beyond ±``limit`` (default: ``axis_limit`` of
    all of them) are counted on each panel. Returns the colour bar."""
    axes = list(np.ravel(axes))
    limit = limit or axis_limit(np.concatenate([p.bc[:, :2] for p in panels]))
    edges = np.linspace(-limit, limit, bins + 1)
    images = [np.histogram2d(p.bc[:, 0], p.bc[:, 1], [edges, edges])[0].T / max(len(p.bc), 1) for p in panels]
    bar = _draw_images(axes, images, [(-limit, limit, -limit, limit)] * len(panels), "share of the panel's samples")
    for ax, panel in zip(axes, panels):
        ax.set_title(panel.title(), fontsize=9)
        ax.set(xlabel=labels[0], ylabel=labels[1], aspect="equal")
        note_outside(ax, panel.bc[:, :2], limit)
    return bar


def heatmap_1d(ax, run: Generations, limit: float | None = None, bins: int = 60, ylabel: str = "final x"):
    """One run's 1-D heat-map over generations (``heatmaps_1d`` with one panel)."""
    return heatmaps_1d([ax], [run], limit, bins, ylabel)


def histograms_1d(
    ax,
    panels: list[Samples],
    bins: int = 100,
    xlabel: str = "final x",
    title: str = "",
    styles: Sequence[dict] | None = None,
):
    """Step histograms of the first BC of each panel's samples over the whole range of all of them
    (every sample drawn), counts on a log axis so that a single far sample shows; the title says the
    seed(s), the number of samples and the generation of the panels."""
    values = np.concatenate([p.bc[:, 0] for p in panels])
    edges = np.linspace(values.min(), values.max(), bins + 1) if values.min() < values.max() else bins
    one_seed = len({seed_text(p.seed) for p in panels}) == 1
    one_generation = len({generation_text(p.generation) for p in panels}) == 1
    for i, panel in enumerate(panels):
        said = (
            [f"{len(panel.bc):,}"]
            + ([] if one_seed else [seed_text(panel.seed)])
            + ([] if one_generation else [generation_text(panel.generation)])
        )
        ax.hist(
            panel.bc[:, 0],
            edges,
            histtype="step",
            label=f"{panel.label} ({', '.join(said)})",
            **(styles[i] if styles else {}),
        )
    ax.set_yscale("log")
    common = ([seed_text(panels[0].seed)] if one_seed else []) + (
        [generation_text(panels[0].generation)] if one_generation else []
    )
    said = ", ".join(common + ["every sample drawn"])
    ax.set(xlabel=xlabel, ylabel="samples (log scale)", title="\n".join(t for t in (title, said) if t))
    ax.legend(fontsize=7, framealpha=0.6)


def band_line(ax, x, band: dict, seeds: Sequence[int], label: str, **kwargs):
    """One curve: the median over ``seeds``, with the range over them shaded only where there is
    more than one seed (one seed has no range)."""
    (drawn,) = ax.plot(x, band["median"][: len(x)], label=label, **kwargs)
    if len(seeds) > 1:
        ax.fill_between(x, band["min"][: len(x)], band["max"][: len(x)], alpha=0.25, color=drawn.get_color())
    return drawn


def seed_bands(
    ax,
    bands: dict,
    seeds: Sequence[int],
    xlabel: str = "generation",
    ylabel: str = "max final distance",
    title: str = "",
):
    """Curves over generations, one a name: median and range over ``seeds`` when there are several,
    the one seed's curve (and its number in the title) when there is one."""
    for name, band in bands.items():
        band_line(ax, np.arange(len(band["median"])), band, seeds, name)
    said = f"median and range over {seed_text(seeds)}" if len(seeds) > 1 else seed_text(seeds)
    ax.set(xlabel=xlabel, ylabel=ylabel, title=f"{title}\n({said})" if title else said)
    ax.legend(fontsize="small")


def integer_ticks(ax) -> None:
    """Generations on the x axis are whole numbers."""
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def line(ax, x, y, **kwargs):
    """A curve over generations, with markers where there are few."""
    return ax.plot(x, y, marker="o" if len(x) <= 20 else None, markersize=3, **kwargs)


def scatter_2d(
    ax, panel: Samples, components: np.ndarray | None = None, labels: Sequence[str] = ("final x", "final y")
):
    """Final (x, y) of each sample (every one drawn: the axes fit them all), coloured by mixture
    component where there are several."""
    bc = panel.bc
    several = components is not None and len(np.unique(components)) > 1
    if several:
        for k in np.unique(components):
            ax.scatter(bc[components == k, 0], bc[components == k, 1], s=8, alpha=0.7, label=f"component {k}")
        ax.legend(fontsize="small")
    else:
        ax.scatter(bc[:, 0], bc[:, 1], s=8, alpha=0.7)
    ax.set(title=panel.title(), xlabel=labels[0], ylabel=labels[1], aspect="equal")


def _legend(ax) -> None:
    """A legend that does not cover the curves: inside for a few entries, beside the axes for many."""
    if len(ax.get_legend_handles_labels()[0]) <= 4:
        ax.legend(fontsize="small")
    else:
        ax.legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.01, 1.0), ncols=1 + len(ax.lines) // 12)


def run_figure(
    history: list[dict],
    bcs: list[np.ndarray],
    components: list[np.ndarray],
    generations: list[int],
    title: str = "",
    scatter_up_to: int = 2000,
    final: tuple | None = None,
    seed: int | None = None,
    behavior=None,
):
    """BCs (a heat-map over generations for 1-D BCs; the final generation's scatter or heat-map
    for 2-D and more), fitness (max and mean) and BC spread (std per dimension) per generation;
    with ``final`` = (BCs, components, generation) of evaluated samples, a fifth panel of them.
    ``seed`` is the run's, for the titles; ``behavior`` (its registered name or function) names
    the axes (``evoes.behaviors.builtin.dimension_names``)."""
    from evoes.behaviors.builtin import dimension_names
    import matplotlib.pyplot as plt

    panels = 5 if final is not None else 4
    fig, axes = plt.subplots(1, panels, figsize=(5 * panels, 4.4), layout="constrained")
    ax_bc, ax_objective, ax_fitness, ax_spread = axes[:4]
    heatmaps = []
    width = (
        bcs[0].shape[1]
        if bcs
        else final[0].shape[1]
        if final is not None
        else len(history[0]["bc_std"])
        if history
        else 1
    )
    labels = dimension_names(behavior, width) if behavior is not None else [f"BC {j}" for j in range(width)]
    if bcs and bcs[0].shape[1] == 1:
        heatmap_1d(ax_bc, Generations(bcs, generations, "BC of the population's samples", seed), ylabel=labels[0])
    elif bcs:
        last = bcs[-1]
        dims = f" (first 2 of {last.shape[1]} BC dimensions)" if last.shape[1] > 2 else ""
        panel = Samples(last, f"BCs{dims}", seed, generations[-1])
        if len(last) <= scatter_up_to:
            scatter_2d(ax_bc, panel, components[-1], labels[:2])
        else:
            heatmaps.append((ax_bc, panel))
    elif history:
        x = [r["generation"] for r in history]
        for j in range(len(history[0]["bc_mean"])):
            line(ax_bc, x, [r["bc_mean"][j] for r in history], label=f"{labels[j]} mean")
            ax_bc.fill_between(x, [r["bc_min"][j] for r in history], [r["bc_max"][j] for r in history], alpha=0.2)
        ax_bc.set(title="BC mean and range over the samples (no per-sample BCs kept)", xlabel="generation")
        _legend(ax_bc)
    if final is not None:
        bc, comps, generation = final
        panel = Samples(bc, "evaluated samples of the final population", seed, f"after {generation} generations")
        if bc.shape[1] == 1:
            histograms_1d(axes[4], [panel], xlabel=labels[0])
        elif len(bc) <= scatter_up_to:
            scatter_2d(axes[4], panel, comps, labels[:2])
        else:
            heatmaps.append((axes[4], panel))
    if heatmaps:
        heatmaps_2d([ax for ax, _ in heatmaps], [p for _, p in heatmaps], labels=labels[:2])
    if history:
        x = [r["generation"] for r in history]
        line(ax_objective, x, [r.get("objective", np.nan) for r in history])
        ax_objective.set(title="objective J (what the strategy maximises)", xlabel="generation")
        line(ax_fitness, x, [r["fitness_max"] for r in history], label="max")
        line(ax_fitness, x, [r["fitness_mean"] for r in history], label="mean")
        ax_fitness.set(title="fitness", xlabel="generation")
        ax_fitness.legend(fontsize="small")
        for j in range(len(history[0]["bc_std"])):
            line(ax_spread, x, [r["bc_std"][j] for r in history], label=labels[j])
        ax_spread.set(title="BC spread (std over the samples)", xlabel="generation")
        _legend(ax_spread)
        for ax in (ax_objective, ax_fitness, ax_spread):
            integer_ticks(ax)
    if title:
        fig.suptitle(f"{title} ({seed_text(seed)})")
    return fig
