"""NS-ES against Standard ES on a deceptive U-maze: how much of the maze their samples' final
positions cover after the same env steps. ``python -m benchmarks run novelty [--scale default]``.

The maze is ``evoes/PointMaze-v0`` (gymnasium-robotics PointMaze) with the start in the upper arm
of the U and the goal in the lower arm, under the wall; the reward is the dense exp(-distance to
the goal), so Standard ES (fitness: the episode return) is drawn to the wall straight below the
start. NS-ES (BC: the final x, y) rewards ending where the archive has not been. Coverage is the
share of the maze's free 0.25 × 0.25 cells that hold a sample's final position.
"""

import functools
import os

import numpy as np

from benchmarks import suite
from evoes import NoveltyES, StandardES, Trainer
from evoes.policies import MLPPolicy

ENV = "evoes/PointMaze-v0"
#: U-maze: start (r) in the upper arm, goal (g) in the lower arm, a wall between them.
MAZE = [
    [1, 1, 1, 1, 1],
    [1, "r", 0, 0, 1],
    [1, 1, 1, 0, 1],
    [1, "g", 0, 0, 1],
    [1, 1, 1, 1, 1],
]
GOAL = np.array([-1.0, -1.0])
CELL = 0.25
STRATEGIES = ("standard", "novelty")
SCALES = {
    "default": suite.Scale(
        population=40, sigma=0.05, lr=0.03, l2=0.0, horizon=150, generations=30, seeds=2, distance=0.45
    ),
    "tiny": suite.Scale(
        population=8, sigma=0.05, lr=0.03, l2=0.0, horizon=10, generations=2, seeds=1, distance=0.45, workers=0
    ),
}


def make_strategy(name: str, scale: suite.Scale):
    shared = dict(population_size=scale.population, sigma=scale.sigma, lr=scale.lr, l2=scale.l2)
    return StandardES(**shared) if name == "standard" else NoveltyES(k=10, **shared)


def make_trainer(name: str, scale: suite.Scale, seed: int) -> Trainer:
    return Trainer(
        make_strategy(name, scale),
        ENV,
        policy=functools.partial(MLPPolicy, hidden=(32, 32)),
        seed=seed,
        horizon=scale.horizon,
        workers=scale.workers,
        env_kwargs={"maze_map": MAZE, "reward_type": "dense"},
    )


def free_cells() -> set:
    """The CELL-sized grid cells, keyed by integer (i, j), whose centres lie in the maze's open area."""
    rows, cols = len(MAZE), len(MAZE[0])
    cells = set()
    for i in range(int(cols / CELL)):
        for j in range(int(rows / CELL)):
            x, y = (i + 0.5) * CELL - cols / 2, (j + 0.5) * CELL - rows / 2
            if MAZE[int(rows / 2 - y)][int(x + cols / 2)] != 1:
                cells.add((i, j))
    return cells


def cells_of(bc: np.ndarray) -> set:
    rows, cols = len(MAZE), len(MAZE[0])
    return set(map(tuple, np.floor((bc[:, :2] + [cols / 2, rows / 2]) / CELL).astype(int).tolist()))


def coverage_curve(bcs: list[np.ndarray]) -> list[float]:
    """Per generation: the share of free cells reached by any sample so far."""
    free, seen, curve = free_cells(), set(), []
    for bc in bcs:
        seen |= cells_of(bc) & free
        curve.append(len(seen) / len(free))
    return curve


def summarise(runs: dict, scale: suite.Scale) -> dict:
    summary = {}
    for name, directories in runs.items():
        per_seed = [suite.load_bcs(d)[0] for d in directories]
        histories = [suite.load_history(d) for d in directories]
        closest = [min(float(np.linalg.norm(b[:, :2] - GOAL, axis=1).min()) for b in bcs) for bcs in per_seed]
        summary[name] = {
            "coverage": float(np.median([coverage_curve(bcs)[-1] for bcs in per_seed])),
            "final_generation_coverage": float(
                np.median([len(cells_of(bcs[-1]) & free_cells()) / len(free_cells()) for bcs in per_seed])
            ),
            "closest_to_goal": float(np.median(closest)),
            "reached_goal": f"{sum(c <= scale.distance for c in closest)}/{len(closest)}",
            "env_steps": int(np.median([sum(r["env_steps"] for r in h) for h in histories])),
            "per_seed_coverage": [coverage_curve(bcs)[-1] for bcs in per_seed],
        }
    return summary


def figure(runs: dict, out: str) -> str:
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig, axes = plt.subplots(1, len(runs) + 1, figsize=(4.2 * (len(runs) + 1), 3.9))
    rows, cols = len(MAZE), len(MAZE[0])
    for ax, (name, directories) in zip(axes, runs.items()):
        bcs = suite.load_bcs(directories[0])[0]
        for r in range(rows):
            for c in range(cols):
                if MAZE[r][c] == 1:
                    ax.add_patch(Rectangle((c - cols / 2, rows / 2 - r - 1), 1, 1, color="0.35"))
        points = np.concatenate(bcs)
        generation = np.concatenate([np.full(len(b), g) for g, b in enumerate(bcs)])
        ax.scatter(points[:, 0], points[:, 1], c=generation, s=4, cmap="viridis")
        suite.note_outside(ax, points[:, :2], cols / 2)  # the maze is square: the axes are ±cols/2 both ways
        ax.plot(*GOAL, marker="*", ms=14, c="red", ls="none", label="goal")
        ax.plot(-1.0, 1.0, marker="o", ms=8, c="white", mec="k", ls="none", label="start")
        ax.set(
            xlim=(-cols / 2, cols / 2),
            ylim=(-rows / 2, rows / 2),
            aspect="equal",
            title=f"{name}: final positions, {suite.seed_text(suite.seed_of(directories[0]))}, {len(points):,} samples\n"
            f"(generations 0–{len(bcs) - 1}; colour: generation)",
        )
        ax.legend(loc="upper right", fontsize=7)
    for name, directories in runs.items():
        curves = [coverage_curve(suite.load_bcs(d)[0]) for d in directories]
        steps = np.cumsum([r["env_steps"] for r in suite.load_history(directories[0])]) / 1000
        band = suite.band(curves)
        suite.band_line(axes[-1], steps[: len(band["median"])], band, [suite.seed_of(d) for d in directories], name)
    seeds = [suite.seed_of(d) for d in next(iter(runs.values()))]
    said = f"median and range over {suite.seed_text(seeds)}" if len(seeds) > 1 else suite.seed_text(seeds)
    axes[-1].set(xlabel="env steps (thousands)", ylabel="share of maze cells reached", title=f"coverage ({said})")
    axes[-1].legend()
    return suite.save(fig, out, "novelty.png")


def redraw(scale: suite.Scale, out: str) -> int:
    """The figure of the runs under ``out`` (``--figures-only``)."""
    runs = {name: [suite.existing_run(out, name, f"seed{seed}") for seed in range(scale.seeds)] for name in STRATEGIES}
    return suite.figures_finished("novelty", out, [figure(runs, out)])


def run(scale: suite.Scale, out: str) -> dict:
    runs = {}
    for name in STRATEGIES:
        runs[name] = []
        for seed in range(scale.seeds):
            directory = suite.run_dir(out, name, f"seed{seed}")
            suite.train(lambda: make_trainer(name, scale, seed), scale.generations, directory, workers=scale.workers)
            runs[name].append(directory)
    return {
        "experiment": "novelty",
        "env": ENV,
        "maze": MAZE,
        "scale": suite.describe(scale),
        "strategies": summarise(runs, scale),
        "plots": [figure(runs, out)],
        "out": os.path.abspath(out),
        "command": suite.command_line(),
        "machine": suite.machine(),
    }


def main(argv=None) -> int:
    scale, args = suite.parse("novelty", SCALES, argv, __doc__)
    if args.figures_only:
        return redraw(scale, args.out)
    return suite.finish(run(scale, args.out))


if __name__ == "__main__":
    raise SystemExit(main())
