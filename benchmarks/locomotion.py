"""Figures 1, 2 and S2: Standard ES, MaxVar and MaxEnt on HalfCheetah (final x) and Ant (final x, y)."""

import os

import numpy as np

from benchmarks import suite
from evoes import MaxEnt, MaxVar, StandardES, Trainer

STRATEGIES = ("standard", "maxvar", "maxent")


def make_strategy(name: str, scale: suite.Scale):
    shared = dict(population_size=scale.population, sigma=scale.sigma, lr=scale.lr, l2=scale.l2)
    if name == "standard":
        return StandardES(fitness="final_x", **shared)
    if name == "maxvar":
        return MaxVar(**shared)
    return MaxEnt(kernel_std=scale.kernel_std, **shared)


def train_all(env: str, scale: suite.Scale, out: str, strategies=STRATEGIES) -> dict:
    """Every strategy on every seed; returns {strategy: [run directory per seed]}."""
    runs = {}
    for name in strategies:
        runs[name] = []
        for seed in range(scale.seeds):
            directory = suite.run_dir(out, name, f"seed{seed}")
            suite.train(
                lambda: Trainer(make_strategy(name, scale), env, horizon=scale.horizon, seed=seed, workers=scale.workers),
                scale.generations,
                directory,
            )
            runs[name].append(directory)
    return runs


def summarise(runs: dict, two_d: bool, distance: float) -> tuple[dict, dict]:
    """Per strategy: the max-distance band over seeds and the final generation's statistics."""
    bands, summary = {}, {}
    for name, directories in runs.items():
        per_seed = [suite.load_bcs(d)[0] for d in directories]
        bands[name] = suite.band([[suite.max_distance(b) for b in bcs] for bcs in per_seed])
        finals = [bcs[-1] for bcs in per_seed]
        stats = [suite.two_d_coverage(b, distance) if two_d else suite.one_d_shares(b, distance) for b in finals]
        summary[name] = {
            "final_max_distance": {k: v[-1] for k, v in bands[name].items()},
            "final_max_x_median": float(np.median([b[:, 0].max() for b in finals])),
            "final_min_x_median": float(np.median([b[:, 0].min() for b in finals])),
            **{key: float(np.median([s[key] for s in stats])) for key in stats[0]},
        }
    return bands, summary


def figures(runs: dict, bands: dict, two_d: bool, out: str, env_name: str) -> list[str]:
    import matplotlib.pyplot as plt

    paths = []
    first = {name: suite.load_bcs(directories[0])[0] for name, directories in runs.items()}
    limit = float(np.percentile(np.abs(np.concatenate([np.concatenate(b) for b in first.values()])), 99.5)) or 1.0
    if two_d:
        generations = len(next(iter(first.values())))
        chosen = sorted({0, generations // 2, generations - 1})
        fig, axes = plt.subplots(len(first), len(chosen), figsize=(3.4 * len(chosen), 3.2 * len(first)), squeeze=False)
        for row, (name, bcs) in enumerate(first.items()):
            for col, g in enumerate(chosen):
                suite.heatmap_2d(axes[row][col], bcs[g], limit, title=f"{name}, generation {g}")
        paths.append(suite.save(fig, out, "heatmaps.png"))
    else:
        fig, axes = plt.subplots(1, len(first), figsize=(4.2 * len(first), 3.4), squeeze=False)
        for ax, (name, bcs) in zip(axes[0], first.items()):
            suite.heatmap_1d(ax, bcs, limit=limit, title=f"{name}: final x of the population's samples")
        paths.append(suite.save(fig, out, "heatmaps.png"))
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    suite.curves(ax, bands, title=f"{env_name}: max final distance (median, range over seeds)")
    paths.append(suite.save(fig, out, "max_distance.png"))
    return paths


def run(experiment: str, env: str, two_d: bool, scale: suite.Scale, out: str, strategies=STRATEGIES) -> dict:
    runs = train_all(env, scale, out, strategies)
    bands, summary = summarise(runs, two_d, scale.distance)
    plots = figures(runs, bands, two_d, out, env.split("/")[-1])
    return {"experiment": experiment, "env": env, "scale": suite.describe(scale), "strategies": summary,
            "plots": plots, "out": os.path.abspath(out), "command": suite.command_line(), "machine": suite.machine()}


def main_for(experiment: str, env: str, two_d: bool, scales: dict, argv=None, doc=None) -> int:
    scale, args = suite.parse(experiment, scales, argv, doc, strategies=STRATEGIES)
    return suite.finish(run(experiment, env, two_d, scale, args.out, tuple(args.strategies)))
