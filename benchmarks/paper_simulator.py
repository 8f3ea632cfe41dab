"""Standard ES, MaxVar and MaxEnt on PyBullet's HalfCheetah (``evoes/HalfCheetahBullet-v0``), the authors' setting.

    python -m benchmarks run paper-simulator [--strategies standard maxent] [--generations 60]
        [--workers 2] [--out results/why-forward/bullet-cheetah]

The setting of the authors' code (uber-research/Evolvability-ES) as far as evoes has it: the paper's
simulator with PyBullet's own observation (no absolute position), BCs centred-ranked
(``bc_normalizer="rank"``), MaxEnt's kernel exp(-‖Δ‖²/1²) (``kernel="authors"``, bandwidth 1.0),
L2 0.005, σ 0.02, lr 0.01, horizon 1,000; population 200 where theirs is 10,000. Every episode is
reset with the run's seed, as the authors' ``--env-deterministic`` does (``--random-resets`` draws
PyBullet's reset, joints uniform in ±0.1, with a fresh seed per mirrored pair, as evoes does by
default).

Each strategy's run folder (``OUT/STRATEGY/seed0``) resumes where it stopped, so ``--generations``
can grow in steps and strategies can run in separate processes into one ``--out``. The summary
covers every strategy folder in ``--out``: per generation, the max and min final x over the
generation's training samples, and each strategy's forward ratio, its max x over Standard ES's at
the same generation, for the generations both have.
"""

import os
from dataclasses import replace


from benchmarks import suite
from evoes import MaxEnt, MaxVar, StandardES, Trainer
from evoes.run import run_folder

ENV = "evoes/HalfCheetahBullet-v0"
STRATEGIES = ("standard", "maxvar", "maxent")
SCALES = {
    "default": suite.Scale(
        population=200,
        sigma=0.02,
        lr=0.01,
        l2=0.005,
        horizon=1000,
        generations=60,
        seeds=1,
        distance=5.0,
        workers=2,
        final_samples=0,
        deterministic_resets=True,
        position_in_inputs=False,
        bc_normalizer="rank",
    ),
    "tiny": suite.Scale(
        population=8,
        sigma=0.02,
        lr=0.01,
        l2=0.005,
        horizon=10,
        generations=2,
        seeds=1,
        distance=0.01,
        workers=0,
        final_samples=0,
        deterministic_resets=True,
        position_in_inputs=False,
        bc_normalizer="rank",
    ),
}


def make_strategy(name: str, scale: suite.Scale):
    """The authors' strategies; the scale's ``bc_normalizer`` and ``kernel_std`` are what its summary records."""
    shared = dict(population_size=scale.population, sigma=scale.sigma, lr=scale.lr, l2=scale.l2)
    if name == "standard":
        return StandardES(fitness="final_x", **shared)
    if name == "maxvar":
        return MaxVar(bc_normalizer=scale.bc_normalizer, **shared)
    return MaxEnt(bc_normalizer=scale.bc_normalizer, kernel="authors", kernel_std=scale.kernel_std, **shared)


def env_settings(scale: suite.Scale) -> dict:
    """PyBullet's observation as it is, or with the body's x appended where the scale's ``position_in_inputs`` asks."""
    return {"env_kwargs": {"position_in_observation": True}} if scale.position_in_inputs else {}


def curves(directory: str) -> dict:
    """Per generation: the max and min final x of the training samples."""
    bcs, _ = suite.load_bcs(directory)
    return {"max_x": [float(b[:, 0].max()) for b in bcs], "min_x": [float(b[:, 0].min()) for b in bcs]}


def found_runs(out: str, seeds: int) -> dict:
    """{strategy: its seeds' run folders} for every strategy with all ``seeds`` under ``out``."""
    return {
        name: [os.path.join(out, name, f"seed{s}") for s in range(seeds)]
        for name in STRATEGIES
        if all(os.path.isdir(os.path.join(out, name, f"seed{s}", "bcs")) for s in range(seeds))
    }


def summarise(out: str, seeds: int) -> dict:
    found = found_runs(out, seeds)
    summary = {}
    for name, directories in found.items():
        per_seed = [curves(d) for d in directories]
        summary[name] = {"generations": min(len(c["max_x"]) for c in per_seed), "per_seed": per_seed}
    if "standard" in summary:
        reference = summary["standard"]["per_seed"]
        for name, entry in summary.items():
            ratios = []
            for own, standard in zip(entry["per_seed"], reference):
                both = min(len(own["max_x"]), len(standard["max_x"]))
                ratios.append(
                    [own["max_x"][g] / standard["max_x"][g] if standard["max_x"][g] > 0 else None for g in range(both)]
                )
            entry["forward_ratio_vs_standard"] = ratios
            entry["backward_ratio_vs_standard_forward"] = [
                [-own["min_x"][g] / standard["max_x"][g] if standard["max_x"][g] > 0 else None for g in range(len(r))]
                for own, standard, r in zip(entry["per_seed"], reference, ratios)
            ]
    return summary


def figures(out: str, seeds: int) -> list[str]:
    """Seed 0's final x per generation of each strategy as figure 1's heat-maps (one colour scale,
    every sample drawn or counted), and every run's reach each way beside Standard ES's forward
    reach, the paper's reference for both directions."""
    import matplotlib.pyplot as plt

    runs = found_runs(out, seeds)
    if not runs:
        return []
    first = {name: run_folder.load_bcs(directories[0]) for name, directories in runs.items()}
    fig, axes = plt.subplots(1, len(first), figsize=(4.4 * len(first) + 1, 3.8), squeeze=False, layout="constrained")
    suite.heatmaps_1d(
        axes[0],
        [suite.Generations(bcs, generations, name, 0) for name, (generations, bcs, _) in first.items()],
    )
    fig.suptitle(f"{ENV} (the authors' setting): final x of each generation's training samples")
    paths = [suite.save(fig, out, "heatmaps.png")]
    colours = {"standard": "tab:blue", "maxvar": "tab:orange", "maxent": "tab:green"}
    reaches = {name: [curves(d) for d in directories] for name, directories in runs.items()}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for side, ax in enumerate(axes):
        for name, per_seed in reaches.items():
            for i, curve in enumerate(per_seed):
                reach = curve["max_x"] if side == 0 or name == "standard" else [-x for x in curve["min_x"]]
                label = f"{name} ({suite.seed_text(list(range(seeds)))})" if i == 0 else None
                ax.plot(range(len(reach)), reach, color=colours[name], lw=2 if name == "standard" else 1, label=label)
        ax.set(
            xlabel="generation",
            ylabel="reach (m)" if side == 0 else None,
            title="forwards: max x" if side == 0 else "backwards: -min x (Standard ES: its forward max x)",
        )
        ax.legend(fontsize="small")
    samples = len(next(iter(first.values()))[1][0])
    fig.suptitle(f"{ENV}: the reach of each generation's {samples} training samples, every run drawn")
    paths.append(suite.save(fig, out, "reach.png"))
    return paths


def random_resets(parser) -> None:
    parser.add_argument(
        "--random-resets",
        action="store_true",
        help="a fresh reset per mirrored pair (evoes' default) instead of the authors' run-seed reset",
    )


def main(argv=None) -> int:
    scale, args = suite.parse(
        "paper-simulator",
        SCALES,
        argv,
        __doc__,
        strategies=STRATEGIES,
        out="results/why-forward/bullet-cheetah",
        extra=random_resets,
    )
    if args.figures_only:
        return suite.figures_finished("paper-simulator", args.out, figures(args.out, scale.seeds))
    if args.random_resets:
        scale = replace(scale, deterministic_resets=False)
    for name in args.strategies:
        for seed in range(scale.seeds):
            suite.train(
                lambda: Trainer(
                    make_strategy(name, scale),
                    ENV,
                    horizon=scale.horizon,
                    seed=seed,
                    workers=scale.workers,
                    deterministic_resets=scale.deterministic_resets,
                    **env_settings(scale),
                ),
                scale.generations,
                suite.run_dir(args.out, name, f"seed{seed}"),
                workers=scale.workers,
                final_samples=scale.final_samples,
            )
    return suite.finish(
        {
            "experiment": "paper-simulator",
            "env": ENV,
            "scale": suite.describe(scale),
            "strategies": summarise(args.out, scale.seeds),
            "plots": figures(args.out, scale.seeds),
            "out": os.path.abspath(args.out),
            "command": suite.command_line(),
            "machine": suite.machine(),
        }
    )


if __name__ == "__main__":
    raise SystemExit(main())
