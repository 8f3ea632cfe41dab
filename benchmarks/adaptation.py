"""Figures 3, S3, S4: fast adaptation. Pre-trained MaxVar and MaxEnt populations and a random
initialisation are each adapted with Standard ES to run in one direction; stable-baselines3 PPO
from scratch on the same task is the baseline, drawn by env steps beside the ES curves.

    python -m benchmarks run adaptation [--domain cheetah|ant] [--scale paper] [--pretrained DIR] [--strategies maxvar]

``--domain cheetah`` (the default): HalfCheetah populations pre-trained by the ``cheetah``
experiment adapt towards +x and, separately, towards -x for 20 generations; the target of each
direction is the reach that the random start has at its last generation (median over seeds), so
the summary's first generation reaching it says how much sooner a pre-trained start gets there.
PPO runs one seed per direction for ``ppo_steps`` env steps (about 30 minutes here).
``--domain ant``: the ``ant`` experiment's populations towards +x only, target 10 m, PPO with the
ES adaptation's env steps. Pre-trained populations are taken from ``--pretrained`` (the domain's
experiment output) when their checkpoints are there, and trained otherwise; ``--strategies`` picks
which of them start (the random start always runs, as the target's reference).
"""

import json
import multiprocessing as mp
import os
import sys
from dataclasses import dataclass, replace

import numpy as np

from benchmarks import ant, cheetah, suite
from benchmarks.locomotion import make_strategy
from evoes import StandardES, Trainer
from evoes.run import run_folder

PRETRAINED = ("maxvar", "maxent")
CAPTION = "Evolvability pre-training is not counted (as in meta-learning comparisons); PPO starts from scratch."
#: Each direction's ES fitness (a registered behaviour) and sign of x.
DIRECTIONS = {"+x": ("final_x", 1), "-x": ("backward_x", -1)}


@dataclass(frozen=True)
class Domain:
    env: str
    scales: dict
    directions: tuple
    pretrained: str
    out: str
    two_d: bool
    #: The target reach is the random start's final reach (median over seeds), else the scale's distance.
    target_from_random: bool
    #: PPO's env steps per direction, or None for as many as the ES adaptation took.
    ppo_steps: int | None
    ppo_seeds: int | None


TINY = suite.Scale(
    population=8,
    sigma=0.02,
    lr=0.01,
    l2=0.05,
    horizon=10,
    generations=2,
    seeds=1,
    distance=0.05,
    adapt_generations=2,
    workers=0,
    final_samples=16,
)
DOMAINS = {
    "cheetah": Domain(
        cheetah.ENV,
        {**cheetah.SCALES, "tiny": TINY},
        ("+x", "-x"),
        "results/cheetah",
        "results/adaptation-cheetah",
        two_d=False,
        target_from_random=True,
        ppo_steps=1_000_000,
        ppo_seeds=1,
    ),
    "ant": Domain(
        ant.ENV,
        {**ant.SCALES, "default": replace(ant.SCALES["default"], distance=10.0), "tiny": TINY},
        ("+x",),
        "results/ant",
        "results/adaptation",
        two_d=True,
        target_from_random=False,
        ppo_steps=None,
        ppo_seeds=None,
    ),
}
TINY_PPO_STEPS = 256


def pretrained(env: str, name: str, seed: int, scale: suite.Scale, source: str, out: str) -> str:
    """The checkpoint of a pre-trained population: from ``source`` if finished there, else trained."""
    candidate = run_folder.checkpoint_path(os.path.join(source, name, f"seed{seed}"))
    if os.path.exists(candidate) and Trainer.load(candidate, workers=0).generation >= scale.generations:
        return candidate
    directory = suite.run_dir(out, "pretrain", name, f"seed{seed}")
    suite.train(
        lambda: Trainer(make_strategy(name, scale), env, horizon=scale.horizon, seed=seed, workers=scale.workers),
        scale.generations,
        directory,
        workers=scale.workers,
    )
    return run_folder.checkpoint_path(directory)


def adapt(
    domain: Domain,
    direction: str,
    start: str,
    seed: int,
    scale: suite.Scale,
    source: str,
    out: str,
    figures_only: bool = False,
) -> str:
    parts = (start,) if len(domain.directions) == 1 else (direction, start)
    if figures_only:
        return suite.existing_run(out, *parts, f"seed{seed}", samples=False)
    fitness = DIRECTIONS[direction][0]
    strategy = StandardES(
        fitness=fitness, population_size=scale.population, sigma=scale.sigma, lr=scale.lr, l2=scale.l2
    )
    init_from = None if start == "random" else pretrained(domain.env, start, seed, scale, source, out)
    directory = suite.run_dir(out, *parts, f"seed{seed}")
    suite.train(
        lambda: Trainer(
            strategy, domain.env, horizon=scale.horizon, seed=100 + seed, init_from=init_from, workers=scale.workers
        ),
        scale.adapt_generations,
        directory,
        workers=scale.workers,
    )
    return directory


def ppo(args) -> list[tuple[int, float]]:
    """PPO (SB3 defaults) on the task of ``direction`` for ``steps`` env steps; (steps, signed
    final x) along the way."""
    steps, seed, horizon, evaluations, env_id, direction = args
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    import evoes.envs

    torch.set_num_threads(1)

    def make():
        return evoes.envs.ForwardProgressReward(
            evoes.envs.make_env(env_id, max_episode_steps=horizon), direction=direction
        )

    evaluation_env = make()

    def reach(model) -> float:
        obs, info = evaluation_env.reset(seed=seed)
        for _ in range(horizon):
            obs, _, terminated, truncated, info = evaluation_env.step(model.predict(obs, deterministic=True)[0])
            if terminated or truncated:
                break
        return direction * float(info["x_position"])

    curve = []
    every = max(steps // evaluations, 1)

    class Evaluate(BaseCallback):
        def _on_step(self):
            if self.num_timesteps % every == 0:
                curve.append((self.num_timesteps, reach(self.model)))
            return True

    model = PPO(
        "MlpPolicy", make(), seed=seed, device="cpu", verbose=0, n_steps=min(2048, max(steps // 2, 64)), batch_size=64
    )
    curve.append((0, reach(model)))
    model.learn(total_timesteps=steps, callback=Evaluate())
    if curve[-1][0] != model.num_timesteps:
        curve.append((model.num_timesteps, reach(model)))
    return curve


def ppo_baselines(jobs: list[tuple], out: str, parallel: bool, figures_only: bool = False) -> list:
    """PPO curves per job, kept in ``ppo/<direction>seedK.json`` so a rerun with the same job reuses
    them; ``figures_only`` reads the kept curves whatever their job and trains none."""
    paths = [os.path.join(out, "ppo", f"{'' if job[5] > 0 else 'backward-'}seed{job[1]}.json") for job in jobs]
    cached = {}
    for path, job in zip(paths, jobs):
        if os.path.exists(path):
            with open(path) as handle:
                saved = json.load(handle)
            if saved["job"] == list(job) or figures_only:
                cached[path] = [tuple(point) for point in saved["curve"]]
        elif figures_only:
            raise SystemExit(f"--figures-only: no PPO curve {path}")
    os.makedirs(os.path.join(out, "ppo"), exist_ok=True)
    todo = [(path, job) for path, job in zip(paths, jobs) if path not in cached]
    if len(todo) > 1 and parallel:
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


def reach_curve(history: list[dict], sign: int) -> list[float]:
    """The paper's measure in one direction: the farthest final x over the samples, each generation."""
    return [r["bc_max"][0] if sign > 0 else -r["bc_min"][0] for r in history]


def run(
    domain: Domain, scale: suite.Scale, out: str, source: str, pretrained_starts=PRETRAINED, figures_only: bool = False
) -> dict:
    """Adapt each of ``pretrained_starts`` and the random start (always: it sets the target);
    ``figures_only`` reads the runs under ``out`` and returns only the figures' paths."""
    starts = (*pretrained_starts, "random")
    summary, reach, steps, runs, ppo_curves, targets = {}, {}, {}, {}, {}, {}
    jobs = []
    for direction in domain.directions:
        sign = DIRECTIONS[direction][1]
        runs[direction] = {
            s: [adapt(domain, direction, s, seed, scale, source, out, figures_only) for seed in range(scale.seeds)]
            for s in starts
        }
        histories = {s: [suite.load_history(d) for d in dirs] for s, dirs in runs[direction].items()}
        reach[direction] = {s: [reach_curve(h, sign) for h in hs] for s, hs in histories.items()}
        steps[direction] = {
            s: [np.cumsum([r["env_steps"] for r in h]).tolist() for h in hs] for s, hs in histories.items()
        }
        random_final = float(np.median([c[-1] for c in reach[direction]["random"]]))
        targets[direction] = random_final if domain.target_from_random else scale.distance
        budget = domain.ppo_steps or int(np.mean([s[-1] for s in steps[direction]["random"]]))
        if scale.workers == 0:
            budget = min(budget, TINY_PPO_STEPS)
        seeds = range(domain.ppo_seeds if domain.ppo_seeds is not None else scale.seeds)
        jobs += [(budget, seed, scale.horizon, 10, domain.env, sign) for seed in seeds]
    curves = ppo_baselines(jobs, out, parallel=scale.workers != 0, figures_only=figures_only)
    for direction in domain.directions:
        ppo_curves[direction] = [c for job, c in zip(jobs, curves) if job[5] == DIRECTIONS[direction][1]]
        target, entry = targets[direction], {}
        for start in starts:
            band = suite.band(reach[direction][start])
            entry[start] = {
                "initial_reach": {k: v[0] for k, v in band.items()},
                "final_reach": {k: v[-1] for k, v in band.items()},
                "first_generation_reaching_target": [first_reaching(c, target) for c in reach[direction][start]],
                "env_steps": int(np.mean([s[-1] for s in steps[direction][start]])),
            }
        finals = [c[-1][1] for c in ppo_curves[direction]]
        entry["ppo"] = {
            "env_steps": int(ppo_curves[direction][0][-1][0]),
            "final_reach": {"median": float(np.median(finals)), "min": min(finals), "max": max(finals)},
            "first_steps_reaching_target": [
                next((s for s, x in c if x >= target), None) for c in ppo_curves[direction]
            ],
            "evaluation": "signed final x of one deterministic episode of the PPO policy",
        }
        summary[direction] = {"target_reach": target, "starts": entry}
    plots = figures(domain, starts, runs, reach, steps, ppo_curves, targets, out, scale.population)
    if figures_only:
        return {"plots": plots}
    return {
        "experiment": "adaptation",
        "env": domain.env,
        "scale": suite.describe(scale),
        "measure": "reach: the farthest final x over the samples in the direction of the task",
        "directions": summary,
        "caption": CAPTION,
        "plots": plots,
        "out": os.path.abspath(out),
        "command": suite.command_line(),
        "machine": suite.machine(),
    }


def figures(domain: Domain, starts, runs, reach, steps, ppo_curves, targets, out, population: int) -> list[str]:
    """The reach curves by generation and by env steps (with PPO) and seed 0's heat-maps; every
    figure follows ``evoes.outputs.plotting``'s rule."""
    import matplotlib.pyplot as plt

    name = domain.env.split("/")[-1]
    rows = len(domain.directions)
    direction = domain.directions[0]
    seeds = [suite.seed_of(d) for d in runs[direction]["random"]]
    fig, axes = plt.subplots(rows, 2, figsize=(12, 4.4 * rows), squeeze=False)
    for (by_generation, ax), direction in zip(axes, domain.directions):
        target = targets[direction]
        for start in starts:
            band = suite.band(reach[direction][start])
            x = np.median([s[: len(band["median"])] for s in steps[direction][start]], axis=0)
            suite.band_line(ax, x, band, seeds, f"Standard ES from {start}")
        suite.seed_bands(
            by_generation,
            {f"from {s}": suite.band(reach[direction][s]) for s in starts},
            seeds,
            ylabel=f"reach towards {direction}",
            title=f"{name}: Standard ES towards {direction}",
        )
        curves = ppo_curves[direction]
        length = min(len(c) for c in curves)
        px = [curves[0][i][0] for i in range(length)]
        py = np.array([[c[i][1] for i in range(length)] for c in curves])
        ppo_seeds = list(range(len(curves)))
        suite.band_line(
            ax,
            px,
            {"median": np.median(py, 0), "min": py.min(0), "max": py.max(0)},
            ppo_seeds,
            f"PPO from scratch ({suite.seed_text(ppo_seeds)})",
            color="k",
            linestyle="--",
        )
        for a in (by_generation, ax):
            a.axhline(target, color="grey", lw=0.8, ls=":")
        said = f"median and range over {suite.seed_text(seeds)}" if len(seeds) > 1 else suite.seed_text(seeds)
        ax.set(
            xlabel="environment steps during adaptation",
            ylabel=f"reach towards {direction}",
            title=f"by environment steps, with PPO from scratch\n(ES: {said})",
        )
        ax.legend(fontsize=8)
    fig.text(
        0.01,
        0.005,
        f"{CAPTION} Reach: the farthest of each generation's {population} samples in the task's direction.",
        fontsize=7,
    )
    paths = [suite.save(fig, out, "adaptation_curves.png")]

    pretrained = [s for s in starts if s != "random"]
    direction = domain.directions[0]
    kept = all(run_folder.load_bcs(runs[d][s][0])[1] for d in domain.directions for s in pretrained)
    if not kept:
        print(
            f"{out}: the adaptation runs kept no per-sample BCs (bcs/), so there are no heat-maps to draw",
            file=sys.stderr,
        )
        return paths
    if domain.two_d:
        first = {s: run_folder.load_bcs(runs[direction][s][0]) for s in pretrained}
        length = min(len(bcs) for _, bcs, _ in first.values())
        chosen = sorted({0, length // 4, length // 2, length - 1})
        panels = [
            suite.Samples(
                first[s][1][g],
                f"from {s}, adapting",
                suite.seed_of(runs[direction][s][0]),
                f"adaptation generation {first[s][0][g]}",
            )
            for s in pretrained
            for g in chosen
        ]
        fig, axes = plt.subplots(
            len(pretrained),
            len(chosen),
            figsize=(3.5 * len(chosen) + 1, 3.4 * len(pretrained)),
            squeeze=False,
            layout="constrained",
        )
        suite.heatmaps_2d(axes.ravel(), panels)
    else:
        fig, axes = plt.subplots(
            rows, len(pretrained), figsize=(4.6 * len(pretrained) + 1, 3.6 * rows), squeeze=False, layout="constrained"
        )
        panels = []
        for d in domain.directions:
            for start in pretrained:
                generations, bcs, _ = run_folder.load_bcs(runs[d][start][0])
                panels.append(
                    suite.Generations(bcs, generations, f"from {start}, towards {d}", suite.seed_of(runs[d][start][0]))
                )
        suite.heatmaps_1d(axes.ravel(), panels)
    fig.suptitle(f"{name}: Standard ES adapting the pre-trained populations (adaptation generations)")
    paths.append(suite.save(fig, out, "adaptation_heatmaps.png"))
    return paths


def main(argv=None) -> int:
    domain_name, argv = suite.domain(argv, DOMAINS)
    domain = DOMAINS[domain_name]
    scale, args = suite.parse(
        "adaptation",
        domain.scales,
        argv,
        __doc__,
        pretrained=domain.pretrained,
        out=domain.out,
        domains=tuple(DOMAINS),
        strategies=PRETRAINED,
    )
    if args.figures_only:
        starts = tuple(
            s
            for s in args.strategies
            if any(
                os.path.isdir(os.path.join(args.out, *parts, s)) for parts in ((), *((d,) for d in domain.directions))
            )
        )
        plots = run(domain, scale, args.out, args.pretrained, starts, figures_only=True)["plots"]
        return suite.figures_finished("adaptation", args.out, plots)
    return suite.finish(run(domain, scale, args.out, args.pretrained, tuple(args.strategies)))


if __name__ == "__main__":
    raise SystemExit(main())
