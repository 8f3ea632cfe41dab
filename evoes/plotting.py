"""Figures of a run: where the population's samples end up (BC heat-maps) and how it got there.

The heat-maps are the paper's figures 1 and 2; ``benchmarks`` draws its figures with them too.
"""

import numpy as np


def axis_limit(values) -> float:
    """The half-width of a heat-map's axes for ``values``: the 99.5th percentile of their absolute
    values, so a few outliers do not squeeze the rest into the middle; 1 when they are all 0."""
    return float(np.percentile(np.abs(values), 99.5)) or 1.0


def heatmap_1d(ax, bcs: list[np.ndarray], bins: int = 60, limit: float | None = None, title: str = "",
               generations: list[int] | None = None, ylabel: str = "final x"):
    """Generations along x, the histogram of the (first) BC along y, as in figure 1."""
    values = np.concatenate([b[:, 0] for b in bcs])
    limit = limit or float(np.abs(values).max() or 1.0)
    edges = np.linspace(-limit, limit, bins + 1)
    image = np.stack([np.histogram(b[:, 0], edges)[0] / len(b) for b in bcs], axis=1)
    first = generations[0] if generations else 0
    shown = ax.imshow(image, origin="lower", aspect="auto", extent=(first, first + len(bcs), -limit, limit), cmap="magma")
    ax.figure.colorbar(shown, ax=ax, label="share of the samples")
    ax.set(title=title, xlabel="generation", ylabel=ylabel)
    integer_ticks(ax)


def integer_ticks(ax) -> None:
    """Generations on the x axis are whole numbers."""
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def line(ax, x, y, **kwargs):
    """A curve over generations, with markers where there are few."""
    return ax.plot(x, y, marker="o" if len(x) <= 20 else None, markersize=3, **kwargs)


def heatmap_2d(ax, bc: np.ndarray, limit: float, title: str = "", bins: int = 50):
    """The 2-D histogram of final (x, y), as in figure 2."""
    *_, shown = ax.hist2d(bc[:, 0], bc[:, 1], bins=bins, range=[[-limit, limit], [-limit, limit]], cmap="magma")
    ax.figure.colorbar(shown, ax=ax, label="samples", fraction=0.046, pad=0.04)
    ax.set(title=title, xlabel="final x", ylabel="final y", aspect="equal")


def scatter_2d(ax, bc: np.ndarray, components: np.ndarray | None = None, title: str = ""):
    """Final (x, y) of each sample, coloured by mixture component where there are several."""
    several = components is not None and len(np.unique(components)) > 1
    if several:
        for k in np.unique(components):
            ax.scatter(bc[components == k, 0], bc[components == k, 1], s=8, alpha=0.7, label=f"component {k}")
        ax.legend(fontsize="small")
    else:
        ax.scatter(bc[:, 0], bc[:, 1], s=8, alpha=0.7)
    ax.set(title=title, xlabel="BC 0 (final x)", ylabel="BC 1 (final y)", aspect="equal")


def final_population(ax, bc: np.ndarray, components: np.ndarray, generation: int, scatter_up_to: int = 2000):
    """The BCs of evaluated samples of a final population: a histogram (1-D), else a scatter or heat-map."""
    title = f"{len(bc)} samples of the population after generation {generation - 1}"
    if bc.shape[1] == 1:
        ax.hist(bc[:, 0], bins=60, color="k", alpha=0.7)
        ax.set(title=title, xlabel="BC", ylabel="samples")
    elif len(bc) <= scatter_up_to:
        scatter_2d(ax, bc, components, title=title)
    else:
        heatmap_2d(ax, bc, axis_limit(bc[:, :2]), title=title)


def run_figure(history: list[dict], bcs: list[np.ndarray], components: list[np.ndarray], generations: list[int],
               title: str = "", scatter_up_to: int = 2000, final: tuple | None = None):
    """BCs (a heat-map over generations for 1-D BCs; the final generation's scatter or heat-map
    for 2-D and more), fitness (max and mean) and BC spread (std per dimension) per generation;
    with ``final`` = (BCs, components, generation) of evaluated samples, a fourth panel of them."""
    import matplotlib.pyplot as plt

    panels = 5 if final is not None else 4
    fig, axes = plt.subplots(1, panels, figsize=(5 * panels, 4.2))
    ax_bc, ax_objective, ax_fitness, ax_spread = axes[:4]
    if final is not None:
        final_population(axes[4], *final, scatter_up_to=scatter_up_to)
    if bcs and bcs[0].shape[1] == 1:
        limit = axis_limit(np.concatenate(bcs))
        heatmap_1d(ax_bc, bcs, limit=limit, generations=generations, ylabel="BC",
                   title="BC of the population's samples per generation")
    elif bcs:
        final, which = bcs[-1], f"generation {generations[-1]}"
        dims = f" (first 2 of {final.shape[1]} BC dimensions)" if final.shape[1] > 2 else ""
        if len(final) <= scatter_up_to:
            scatter_2d(ax_bc, final, components[-1], title=f"BCs at {which}{dims}")
        else:
            limit = axis_limit(final[:, :2])
            heatmap_2d(ax_bc, final, limit, title=f"BCs at {which}{dims}")
    elif history:
        x = [r["generation"] for r in history]
        for j in range(len(history[0]["bc_mean"])):
            line(ax_bc, x, [r["bc_mean"][j] for r in history], label=f"BC {j} mean")
            ax_bc.fill_between(x, [r["bc_min"][j] for r in history], [r["bc_max"][j] for r in history], alpha=0.2)
        ax_bc.set(title="BC mean and range (no per-sample BCs kept)", xlabel="generation")
        ax_bc.legend(fontsize="small")
    if history:
        x = [r["generation"] for r in history]
        line(ax_objective, x, [r.get("objective", np.nan) for r in history])
        ax_objective.set(title="objective J (what the strategy maximises)", xlabel="generation")
        line(ax_fitness, x, [r["fitness_max"] for r in history], label="max")
        line(ax_fitness, x, [r["fitness_mean"] for r in history], label="mean")
        ax_fitness.set(title="fitness", xlabel="generation")
        ax_fitness.legend(fontsize="small")
        for j in range(len(history[0]["bc_std"])):
            line(ax_spread, x, [r["bc_std"][j] for r in history], label=f"BC {j}")
        ax_spread.set(title="BC spread (std over the samples)", xlabel="generation")
        ax_spread.legend(fontsize="small")
        for ax in (ax_objective, ax_fitness, ax_spread):
            integer_ticks(ax)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
