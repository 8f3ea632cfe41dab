"""Figures 1, 2 and S2: Standard ES, MaxVar and MaxEnt on HalfCheetah (final x) and Ant (final x, y)."""

import json
import math
import os
from dataclasses import replace

import numpy as np

from benchmarks import suite
from evoes import MaxEnt, MaxVar, StandardES, Trainer
from evoes.envs.presets import preset_for
from evoes.run import run_folder

STRATEGIES = ("standard", "maxvar", "maxent")
#: Run only when asked for: Standard ES trained towards -x (fitness minus the final x), the
#: backward reach that Evolvability ES's backward side is compared with.
BACKWARD = "standard-backward"
#: Ant-v5's healthy torso height (m); an episode ends outside it.
ANT_HEALTHY_Z = (0.2, 1.0)
#: The same without its upper bound: PyBullet's Ant ends an episode only when the torso falls.
ANT_NO_UPPER_BOUND = (ANT_HEALTHY_Z[0], math.inf)


def make_strategy(name: str, scale: suite.Scale):
    shared = dict(population_size=scale.population, sigma=scale.sigma, lr=scale.lr, l2=scale.l2)
    if name == "standard":
        return StandardES(fitness="final_x", **shared)
    if name == BACKWARD:
        return StandardES(fitness="backward_x", **shared)
    if name == "maxvar":
        return MaxVar(bc_normalizer=scale.bc_normalizer, **shared)
    return MaxEnt(kernel_std=scale.kernel_std, bc_normalizer=scale.bc_normalizer, **shared)


def on_bullet(env: str) -> bool:
    """Whether ``env`` is one of the PyBullet presets, whose observation has no position unless asked
    for and whose Ant ends an episode only when the torso falls."""
    preset = preset_for(env)
    return preset is not None and preset.entry_point.startswith("evoes.envs.bullet:")


def run_settings(scale: suite.Scale, env: str) -> dict:
    """The Trainer settings a scale fixes beyond the strategy: the horizon, and the authors' code's
    deterministic resets and observation without the absolute position, and Ant without its upper
    height bound, where the scale asks. On PyBullet the position is appended where the scale keeps
    it (the MuJoCo presets' observation has it, PyBullet's has not), and no bound is to be dropped."""
    settings = dict(horizon=scale.horizon, deterministic_resets=scale.deterministic_resets)
    env_kwargs = {}
    if on_bullet(env):
        if scale.position_in_inputs:
            env_kwargs["position_in_observation"] = True
    else:
        if not scale.position_in_inputs:
            env_kwargs["exclude_current_positions_from_observation"] = True
        if not scale.upper_height_bound:
            env_kwargs["healthy_z_range"] = ANT_NO_UPPER_BOUND
    return {**settings, "env_kwargs": env_kwargs} if env_kwargs else settings


def train_all(env: str, scale: suite.Scale, out: str, strategies=STRATEGIES) -> dict:
    """Every strategy on every seed; returns {strategy: [run directory per seed]}."""
    runs = {}
    for name in strategies:
        runs[name] = []
        for seed in range(scale.seeds):
            directory = suite.run_dir(out, name, f"seed{seed}")
            suite.train(
                lambda: Trainer(
                    make_strategy(name, scale), env, seed=seed, workers=scale.workers, **run_settings(scale, env)
                ),
                scale.generations,
                directory,
                workers=scale.workers,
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
        bands[name] = {
            "max_distance": suite.band([[suite.max_distance(b) for b in bcs] for bcs in per_seed]),
            **{key: suite.band([[c[key] for c in seed] for seed in curves]) for key in keys},
        }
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
            entry["backward_reach_vs_standard_backward"] = (
                -entry["final_min_x_median"] / backward if backward > 0 else None
            )
    return bands, summary


def figures(runs: dict, bands: dict, two_d: bool, out: str, env_name: str, distance: float) -> list[str]:
    """Seed 0's heat-maps (per generation, and of the final populations) and the curves over seeds;
    every figure follows ``evoes.outputs.plotting``'s rule (samples beyond the axes counted on them)."""
    import matplotlib.pyplot as plt

    paths = []
    seeds = {name: [suite.seed_of(d) for d in directories] for name, directories in runs.items()}
    first = {name: run_folder.load_bcs(directories[0]) for name, directories in runs.items()}
    seed = {name: suite.seed_of(directories[0]) for name, directories in runs.items()}
    finals = [suite.final_panel(directories[0], name) for name, directories in runs.items()]
    if two_d:
        length = min(len(bcs) for _, bcs, _ in first.values())
        chosen = sorted({0, length // 2, length - 1})
        panels = [
            suite.Samples(bcs[g], name, seed[name], generations[g])
            for name, (generations, bcs, _) in first.items()
            for g in chosen
        ]
        fig, axes = plt.subplots(
            len(first),
            len(chosen),
            figsize=(3.6 * len(chosen) + 1, 3.5 * len(first)),
            squeeze=False,
            layout="constrained",
        )
        suite.heatmaps_2d(axes.ravel(), panels)
        fig.suptitle(f"{env_name}: final (x, y) of the training samples")
        paths.append(suite.save(fig, out, "heatmaps.png"))
        fig, axes = plt.subplots(
            1, len(finals), figsize=(4.0 * len(finals) + 1, 3.9), squeeze=False, layout="constrained"
        )
        suite.heatmaps_2d(axes[0], finals)
        fig.suptitle(f"{env_name}: the final populations")
        paths.append(suite.save(fig, out, "final_population.png"))
    else:
        fig, axes = plt.subplots(
            1, len(first), figsize=(4.4 * len(first) + 1, 3.8), squeeze=False, layout="constrained"
        )
        suite.heatmaps_1d(
            axes[0],
            [suite.Generations(bcs, generations, name, seed[name]) for name, (generations, bcs, _) in first.items()],
        )
        fig.suptitle(f"{env_name}: final x of the population's samples")
        paths.append(suite.save(fig, out, "heatmaps.png"))
        fig, ax = plt.subplots(figsize=(6.4, 3.9))
        suite.histograms_1d(ax, finals, title=f"{env_name}: the final populations' samples")
        for sign in (-1, 1):
            ax.axvline(sign * distance, color="grey", linestyle=":")
        paths.append(suite.save(fig, out, "final_population.png"))
    together = sorted({s for ss in seeds.values() for s in ss})
    each = len(next(iter(first.values()))[1][0])
    fig, ax = plt.subplots(figsize=(5.5, 3.9))
    suite.seed_bands(
        ax,
        {name: b["max_distance"] for name, b in bands.items()},
        together,
        title=f"{env_name}: max final distance of the {each} training samples a generation",
    )
    paths.append(suite.save(fig, out, "max_distance.png"))
    keys = [k for k in next(iter(bands.values())) if k != "max_distance"]
    fig, axes = plt.subplots(1, len(keys), figsize=(5.2 * len(keys), 3.8), squeeze=False)
    for ax, key in zip(axes[0], keys):
        suite.seed_bands(
            ax,
            {name: b[key] for name, b in bands.items()},
            together,
            ylabel=key.replace("_", " "),
            title=f"{key.replace('_', ' ')} ({'r' if two_d else 'd'} = {distance:g}), {each} training samples a generation",
        )
    paths.append(suite.save(fig, out, "coverage.png" if two_d else "shares.png"))
    return paths


def existing_runs(scale: suite.Scale, out: str, strategies=STRATEGIES) -> dict:
    """{strategy: [run directory per seed]} of runs already under ``out``."""
    return {name: [suite.existing_run(out, name, f"seed{seed}") for seed in range(scale.seeds)] for name in strategies}


def redraw(experiment: str, two_d: bool, scale: suite.Scale, out: str, strategies=STRATEGIES) -> int:
    """The figures of the runs under ``out`` (``--figures-only``), the strategies that have run folders there."""
    present = tuple(name for name in strategies if os.path.isdir(os.path.join(out, name)))
    if not present:
        raise SystemExit(f"--figures-only: {out} holds no run folder of {', '.join(strategies)}")
    runs = existing_runs(scale, out, present)
    bands, _ = summarise(runs, two_d, scale.distance)
    with open(os.path.join(out, "summary.json")) as handle:
        env = json.load(handle)["env"]
    return suite.figures_finished(experiment, out, figures(runs, bands, two_d, out, env.split("/")[-1], scale.distance))


def run(experiment: str, env: str, two_d: bool, scale: suite.Scale, out: str, strategies=STRATEGIES) -> dict:
    runs = train_all(env, scale, out, strategies)
    bands, summary = summarise(runs, two_d, scale.distance)
    plots = figures(runs, bands, two_d, out, env.split("/")[-1], scale.distance)
    return {
        "experiment": experiment,
        "env": env,
        "scale": suite.describe(scale),
        "strategies": summary,
        "plots": plots,
        "out": os.path.abspath(out),
        "command": suite.command_line(),
        "machine": suite.machine(),
    }


def main_for(experiment: str, env: str, two_d: bool, scales: dict, argv=None, doc=None, variants: tuple = ()) -> int:
    """An experiment's command line; ``variants`` are other env ids it may run instead of ``env``
    (``--env``)."""
    scale, args = suite.parse(
        experiment,
        scales,
        argv,
        doc,
        strategies=STRATEGIES,
        envs=(env, *variants),
        more_strategies=(BACKWARD,),
        settings=True,
    )
    if args.figures_only:
        return redraw(experiment, two_d, scale, args.out, tuple(args.strategies))
    if not scale.upper_height_bound and "Ant" not in args.env:
        raise SystemExit(f"--no-upper-height-bound: only Ant's episodes end at an upper height; {args.env} has none")
    if on_bullet(args.env):
        scale = replace(scale, upper_height_bound=False)
    return suite.finish(run(experiment, args.env, two_d, scale, args.out, tuple(args.strategies)))
