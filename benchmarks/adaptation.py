"""Figures 3, S3, S4: fast adaptation. Pre-trained MaxVar and MaxEnt Ant populations and a random
initialisation are each adapted with Standard ES towards +x; stable-baselines3 PPO from scratch on
the same +x task with the same number of env steps as the adaptation phase is the baseline.

    python -m benchmarks run adaptation [--scale paper] [--pretrained results/ant]

Pre-trained populations are taken from ``--pretrained`` (the ``ant`` experiment's output) when
their checkpoints are there, and trained otherwise.
"""

import json
import multiprocessing as mp
import os
from dataclasses import replace

import numpy as np

from benchmarks import suite
from benchmarks.ant import ENV
from benchmarks.ant import SCALES as ANT_SCALES
from benchmarks.locomotion import make_strategy
from evoes import StandardES, Trainer

SCALES = dict(ANT_SCALES)
SCALES["default"] = replace(ANT_SCALES["default"], distance=10.0)  # the target final x: 5 at horizon 200 before
SCALES["tiny"] = suite.Scale(population=8, sigma=0.02, lr=0.01, l2=0.05, horizon=10, generations=2, seeds=1,
                             distance=0.05, adapt_generations=2, workers=0)
STARTS = ("maxvar", "maxent", "random")
CAPTION = "Evolvability pre-training is not counted (as in meta-learning comparisons); PPO starts from scratch."


def pretrained(name: str, seed: int, scale: suite.Scale, source: str, out: str) -> str:
    """The checkpoint of a pre-trained population: from ``source`` if finished there, else trained."""
    candidate = os.path.join(source, name, f"seed{seed}", "checkpoint.pt")
    if os.path.exists(candidate) and Trainer.load(candidate, workers=0).generation >= scale.generations:
        return candidate
    directory = suite.run_dir(out, "pretrain", name, f"seed{seed}")
    suite.train(lambda: Trainer(make_strategy(name, scale), ENV, horizon=scale.horizon, seed=seed, workers=scale.workers),
                scale.generations, directory)
    return os.path.join(directory, "checkpoint.pt")


def adapt(start: str, seed: int, scale: suite.Scale, source: str, out: str) -> str:
    strategy = StandardES(fitness="final_x", population_size=scale.population, sigma=scale.sigma, lr=scale.lr, l2=scale.l2)
    init_from = None if start == "random" else pretrained(start, seed, scale, source, out)
    directory = suite.run_dir(out, start, f"seed{seed}")
    suite.train(lambda: Trainer(strategy, ENV, horizon=scale.horizon, seed=100 + seed, init_from=init_from, workers=scale.workers),
                scale.adapt_generations, directory)
    return directory


def ppo(args) -> list[tuple[int, float]]:
    """PPO (SB3 defaults) on the +x task for ``steps`` env steps; (steps, final x) along the way."""
    steps, seed, horizon, evaluations = args
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    import evoes.envs

    torch.set_num_threads(1)

    def make():
        return evoes.envs.ForwardProgressReward(evoes.envs.make_env(ENV, max_episode_steps=horizon))

    evaluation_env = make()

    def final_x(model) -> float:
        obs, info = evaluation_env.reset(seed=seed)
        for _ in range(horizon):
            obs, _, terminated, truncated, info = evaluation_env.step(model.predict(obs, deterministic=True)[0])
            if terminated or truncated:
                break
        return float(info["x_position"])

    curve = []
    every = max(steps // evaluations, 1)

    class Evaluate(BaseCallback):
        def _on_step(self):
            if self.num_timesteps % every == 0:
                curve.append((self.num_timesteps, final_x(self.model)))
            return True

    model = PPO("MlpPolicy", make(), seed=seed, device="cpu", verbose=0, n_steps=min(2048, max(steps // 2, 64)), batch_size=64)
    curve.append((0, final_x(model)))
    model.learn(total_timesteps=steps, callback=Evaluate())
    if curve[-1][0] != model.num_timesteps:
        curve.append((model.num_timesteps, final_x(model)))
    return curve


def ppo_baselines(jobs: list[tuple], out: str, parallel: bool) -> list:
    """PPO curves per job, kept in ``ppo/seedK.json`` so a rerun with the same budget reuses them."""
    paths = [os.path.join(suite.run_dir(out, "ppo"), f"seed{job[1]}.json") for job in jobs]
    cached = {}
    for path, job in zip(paths, jobs):
        if os.path.exists(path):
            with open(path) as handle:
                saved = json.load(handle)
            if saved["job"] == list(job):
                cached[path] = [tuple(point) for point in saved["curve"]]
    todo = [(path, job) for path, job in zip(paths, jobs) if path not in cached]
    if todo and parallel:
        with mp.get_context("spawn").Pool(min(len(todo), os.cpu_count() or 1)) as pool:
            results = pool.map(ppo, [job for _, job in todo])
    else:
        results = [ppo(job) for _, job in todo]
    for (path, job), curve in zip(todo, results):
        with open(path, "w") as handle:
            json.dump({"job": list(job), "curve": curve}, handle)
        cached[path] = curve
    return [cached[path] for path in paths]


def first_reaching(values: list[float], target: float):
    hits = [i for i, v in enumerate(values) if v >= target]
    return hits[0] if hits else None


def run(scale: suite.Scale, out: str, source: str, ppo_seeds: int | None = None) -> dict:
    runs = {start: [adapt(start, seed, scale, source, out) for seed in range(scale.seeds)] for start in STARTS}
    histories = {start: [suite.load_history(d) for d in dirs] for start, dirs in runs.items()}
    max_x = {start: [[r["bc_max"][0] for r in h] for h in hs] for start, hs in histories.items()}
    steps = {start: [np.cumsum([r["env_steps"] for r in h]).tolist() for h in hs] for start, hs in histories.items()}
    budget = int(np.mean([s[-1] for s in steps["random"]]))
    seeds = range(ppo_seeds if ppo_seeds is not None else scale.seeds)
    ppo_curves = ppo_baselines([(budget, seed, scale.horizon, 10) for seed in seeds], out, parallel=scale.workers != 0)

    target = scale.distance
    summary = {}
    for start in STARTS:
        band = suite.band(max_x[start])
        summary[start] = {
            "initial_max_x": {k: v[0] for k, v in band.items()},
            "final_max_x": {k: v[-1] for k, v in band.items()},
            "first_generation_reaching_target": [first_reaching(c, target) for c in max_x[start]],
            "env_steps": int(np.mean([s[-1] for s in steps[start]])),
        }
    summary["ppo"] = {
        "env_steps": budget,
        "final_x": {"median": float(np.median([c[-1][1] for c in ppo_curves])), "min": min(c[-1][1] for c in ppo_curves),
                    "max": max(c[-1][1] for c in ppo_curves)},
        "first_steps_reaching_target": [next((s for s, x in c if x >= target), None) for c in ppo_curves],
        "evaluation": "final x of one deterministic episode of the PPO policy",
    }
    plots = figures(runs, max_x, steps, ppo_curves, target, out)
    return {"experiment": "adaptation", "env": ENV, "scale": suite.describe(scale), "target_x": target, "starts": summary,
            "caption": CAPTION, "plots": plots, "out": os.path.abspath(out), "command": suite.command_line(),
            "machine": suite.machine()}


def figures(runs, max_x, steps, ppo_curves, target, out) -> list[str]:
    import matplotlib.pyplot as plt

    fig, (by_generation, ax) = plt.subplots(1, 2, figsize=(12, 4.4))
    for start in STARTS:
        band = suite.band(max_x[start])
        x = np.median([s[: len(band["median"])] for s in steps[start]], axis=0)
        ax.plot(x, band["median"], label=f"Standard ES from {start}")
        ax.fill_between(x, band["min"], band["max"], alpha=0.25)
    suite.curves(by_generation, {f"from {start}": suite.band(max_x[start]) for start in STARTS}, ylabel="max final x over the population",
                 title="Ant: Standard ES towards +x (median, range over seeds)")
    by_generation.axhline(target, color="grey", lw=0.8, ls=":")
    length = min(len(c) for c in ppo_curves)
    px = [ppo_curves[0][i][0] for i in range(length)]
    py = np.array([[c[i][1] for i in range(length)] for c in ppo_curves])
    ax.plot(px, np.median(py, 0), "k--", label="PPO from scratch (final x)")
    ax.fill_between(px, py.min(0), py.max(0), color="k", alpha=0.1)
    ax.axhline(target, color="grey", lw=0.8, ls=":")
    ax.set(xlabel="environment steps during adaptation", ylabel="max final x over the population",
           title="by environment steps, with PPO from scratch")
    ax.legend(fontsize=8)
    fig.text(0.01, 0.005, CAPTION, fontsize=7)
    paths = [suite.save(fig, out, "adaptation_curves.png")]

    rows = [s for s in ("maxent", "maxvar") if runs[s]]
    first = {s: suite.load_bcs(runs[s][0])[0] for s in rows}
    generations = len(first[rows[0]])
    chosen = sorted({0, generations // 4, generations // 2, generations - 1})
    limit = float(np.percentile(np.abs(np.concatenate([np.concatenate(b) for b in first.values()])), 99.5)) or 1.0
    fig, axes = plt.subplots(len(rows), len(chosen), figsize=(3.3 * len(chosen), 3.2 * len(rows)), squeeze=False)
    for r, start in enumerate(rows):
        for c, g in enumerate(chosen):
            suite.heatmap_2d(axes[r][c], first[start][g], limit, title=f"from {start}, adaptation gen {g}")
    paths.append(suite.save(fig, out, "adaptation_heatmaps.png"))
    return paths


def main(argv=None) -> int:
    scale, args = suite.parse("adaptation", SCALES, argv, __doc__, pretrained=True)
    return suite.finish(run(scale, args.out, args.pretrained))


if __name__ == "__main__":
    raise SystemExit(main())
