"""Figures 1, 2 and S2: Standard ES, MaxVar and MaxEnt on HalfCheetah (final x) and Ant (final x, y)."""

import os

import numpy as np

from benchmarks import suite
from evoes import MaxEnt, MaxVar, StandardES, Trainer

STRATEGIES = ("standard", "maxvar", "maxent")
#: Run only when asked for: Standard ES trained towards -x (fitness minus the final x), the
#: backward reach that Evolvability ES's backward side is compared with.
BACKWARD = "standard-backward"


def make_strategy(name: str, scale: suite.Scale):
    shared = dict(population_size=scale.population, sigma=scale.sigma, lr=scale.lr, l2=scale.l2)
    if name == "standard":
        return StandardES(fitness="final_x", **shared)
    if name == BACKWARD:
        return StandardES(fitness="backward_x", **shared)
    if name == "maxvar":
        return MaxVar(bc_normalizer=scale.bc_normalizer, **shared)
    return MaxEnt(kernel_std=scale.kernel_std, bc_normalizer=scale.bc_normalizer, **shared)


def run_settings(scale: suite.Scale) -> dict:
    """The Trainer settings a scale fixes beyond the strategy: the horizon, and the authors' code's
    deterministic resets and observation without the absolute position where the scale asks."""
    settings = dict(horizon=scale.horizon, deterministic_resets=scale.deterministic_resets)
    if not scale.position_in_inputs:
        settings["env_kwargs"] = {"exclude_current_positions_from_observation": True}
    return settings


def train_all(env: str, scale: suite.Scale, out: str, strategies=STRATEGIES) -> dict:
    """Every strategy on every seed; returns {strategy: [run directory per seed]}."""
    runs = {}
    for name in strategies:
        runs[name] = []
        for seed in range(scale.seeds):
            directory = suite.run_dir(out, name, f"seed{seed}")
            suite.train(
                lambda: Trainer(make_strategy(name, scale), env, seed=seed, workers=scale.workers, **run_settings(scale)),
                scale.generations,
                directory,
                final_samples=scale.final_samples,
            )
            runs[name].append(directory)
    return runs


def spread(bc: np.ndarray, two_d: bool, distance: float) -> dict:
    """The shares beyond ±d (1-D) or the coverage beyond r and interior share (2-D) of some BCs."""
    return suite.two_d_coverage(bc, distance) if two_d else suite.one_d_shares(bc, distance)


def settled_at(curve: list[float], window: int = 10, tolerance: float = 0.05) -> int | None:
    """The first generation from which the curve's running mean (over ``window`` generations)
    stays within ``tolerance`` of its final value; None if the run is shorter than two windows."""
    if len(curve) < 2 * window:
        return None
    running = np.convolve(curve, np.ones(window) / window, mode="valid")
    moved = np.flatnonzero(np.abs(running - running[-1]) > tolerance)
    return int(moved[-1] + 1 + window - 1) if len(moved) else window - 1


def summarise(runs: dict, two_d: bool, distance: float) -> tuple[dict, dict]:
    """Per strategy: bands over seeds (max distance and spread statistics per generation) and the
    final population's statistics, from its evaluated samples where they were kept."""
    bands, summary = {}, {}
    for name, directories in runs.items():
        per_seed = [suite.load_bcs(d)[0] for d in directories]
        finals = [suite.final_population(d)[0] for d in directories]
        curves = [[spread(b, two_d, distance) for b in bcs] for bcs in per_seed]
        keys = [k for k, v in curves[0][0].items() if k not in ("d", "r")]
        bands[name] = {"max_distance": suite.band([[suite.max_distance(b) for b in bcs] for bcs in per_seed]),
                       **{key: suite.band([[c[key] for c in seed] for seed in curves]) for key in keys}}
        stats = [spread(b, two_d, distance) for b in finals]
        settled = [settled_at([c[key] for c in seed]) for seed in curves for key in keys]
        summary[name] = {
            "final_samples": int(np.median([len(b) for b in finals])),
            "final_max_distance": float(np.median([suite.max_distance(b) for b in finals])),
            "final_max_x_median": float(np.median([b[:, 0].max() for b in finals])),
            "final_min_x_median": float(np.median([b[:, 0].min() for b in finals])),
            **{key: float(np.median([s[key] for s in stats])) for key in stats[0]},
            **{f"{key}_range": [float(min(s[key] for s in stats)), float(max(s[key] for s in stats))] for key in keys},
            "settled_by_generation": None if None in settled else max(settled),
        }
    if "standard" in summary:
        forward = summary["standard"]["final_max_x_median"]
        for entry in summary.values():
            entry["forward_reach_vs_standard"] = entry["final_max_x_median"] / forward if forward > 0 else None
            entry["backward_reach_vs_standard"] = -entry["final_min_x_median"] / forward if forward > 0 else None
    if BACKWARD in summary:
        backward = -summary[BACKWARD]["final_min_x_median"]
        for entry in summary.values():
            entry["backward_reach_vs_standard_backward"] = -entry["final_min_x_median"] / backward if backward > 0 else None
    return bands, summary


def figures(runs: dict, bands: dict, two_d: bool, out: str, env_name: str, distance: float) -> list[str]:
    import matplotlib.pyplot as plt

    paths = []
    first = {name: suite.load_bcs(directories[0])[0] for name, directories in runs.items()}
    finals = {name: suite.final_population(directories[0])[0] for name, directories in runs.items()}
    limit = suite.axis_limit(np.concatenate([np.concatenate(b) for b in first.values()]))
    if two_d:
        generations = len(next(iter(first.values())))
        chosen = sorted({0, generations // 2, generations - 1})
        fig, axes = plt.subplots(len(first), len(chosen), figsize=(3.4 * len(chosen), 3.2 * len(first)), squeeze=False)
        for row, (name, bcs) in enumerate(first.items()):
            for col, g in enumerate(chosen):
                suite.heatmap_2d(axes[row][col], bcs[g], limit, title=f"{name}, generation {g}")
        paths.append(suite.save(fig, out, "heatmaps.png"))
        final_limit = suite.axis_limit(np.concatenate(list(finals.values())))
        fig, axes = plt.subplots(1, len(finals), figsize=(4.0 * len(finals), 3.4), squeeze=False)
        for ax, (name, bc) in zip(axes[0], finals.items()):
            suite.heatmap_2d(ax, bc, final_limit, title=f"{name}: {len(bc):,} final samples")
        paths.append(suite.save(fig, out, "final_population.png"))
    else:
        fig, axes = plt.subplots(1, len(first), figsize=(4.2 * len(first), 3.4), squeeze=False)
        for ax, (name, bcs) in zip(axes[0], first.items()):
            suite.heatmap_1d(ax, bcs, limit=limit, title=f"{name}: final x of the population's samples")
        paths.append(suite.save(fig, out, "heatmaps.png"))
        fig, ax = plt.subplots(figsize=(6, 3.6))
        edges = np.linspace(-limit, limit, 81)
        for name, bc in finals.items():
            ax.hist(bc[:, 0], edges, histtype="step", density=True, label=f"{name} ({len(bc)} samples)")
        for sign in (-1, 1):
            ax.axvline(sign * distance, color="grey", linestyle=":")
        ax.set(xlabel="final x", ylabel="density", title=f"{env_name}: the final population's samples (seed 0)")
        ax.legend(fontsize="small")
        paths.append(suite.save(fig, out, "final_population.png"))
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    suite.curves(ax, {name: b["max_distance"] for name, b in bands.items()},
                 title=f"{env_name}: max final distance (median, range over seeds)")
    paths.append(suite.save(fig, out, "max_distance.png"))
    keys = [k for k in next(iter(bands.values())) if k != "max_distance"]
    fig, axes = plt.subplots(1, len(keys), figsize=(5.2 * len(keys), 3.8), squeeze=False)
    for ax, key in zip(axes[0], keys):
        suite.curves(ax, {name: b[key] for name, b in bands.items()}, ylabel=key.replace("_", " "),
                     title=f"{key.replace('_', ' ')} ({'r' if two_d else 'd'} = {distance:g})")
    paths.append(suite.save(fig, out, "coverage.png" if two_d else "shares.png"))
    return paths


def run(experiment: str, env: str, two_d: bool, scale: suite.Scale, out: str, strategies=STRATEGIES) -> dict:
    runs = train_all(env, scale, out, strategies)
    bands, summary = summarise(runs, two_d, scale.distance)
    plots = figures(runs, bands, two_d, out, env.split("/")[-1], scale.distance)
    return {"experiment": experiment, "env": env, "scale": suite.describe(scale), "strategies": summary,
            "plots": plots, "out": os.path.abspath(out), "command": suite.command_line(), "machine": suite.machine()}


def main_for(experiment: str, env: str, two_d: bool, scales: dict, argv=None, doc=None, variants: tuple = ()) -> int:
    """An experiment's command line; ``variants`` are other env ids it may run instead of ``env``
    (``--env``)."""
    scale, args = suite.parse(experiment, scales, argv, doc, strategies=STRATEGIES, envs=(env, *variants),
                              more_strategies=(BACKWARD,), settings=True)
    return suite.finish(run(experiment, args.env, two_d, scale, args.out, tuple(args.strategies)))
