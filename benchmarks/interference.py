"""S1: MaxVar and MaxEnt on the interference pattern converge to x = 5π/2, where perturbations
change the BC the most (Tables S1, S2; Figure S1).

    python -m benchmarks run interference [--out runs/interference] [--quiet]

1,000 MaxVar then 3,000 MaxEnt generations at population 500: about 1.5 minutes on a quiet
2-core machine (16 and 57 s, results/interference), longer beside other jobs. ``make demo`` runs it.
"""

import argparse
import os
import time

import numpy as np

from benchmarks import suite
from benchmarks.common import command_line, machine
from evoes import MaxEnt, MaxVar, Trainer
from evoes.envs import MOST_SENSITIVE_X, PRESETS, interference

ENV = "evoes/InterferencePattern-v0"
TOLERANCE = 0.25


def variants(scale: float = 1.0) -> dict:
    """The paper's hyperparameters (Tables S1, S2) and the generations each variant runs (the
    preset's, which ``Trainer.fit()`` trains by default)."""
    preset = PRESETS[ENV]
    return {
        "maxvar": (MaxVar(population_size=500, sigma=0.5, lr=0.05), int(preset.default_generations("maxvar") * scale)),
        "maxent": (
            MaxEnt(population_size=500, sigma=0.5, lr=0.01, kernel_std=1.0),
            int(preset.default_generations("maxent") * scale),
        ),
    }


def train(
    strategy, generations: int, seed: int = 0, start: float = 1.0, progress: bool = False
) -> tuple[list[float], float]:
    """Train from x = ``start``; return the mean after each generation and the seconds taken."""
    trainer = Trainer(strategy, ENV, init_params=[start], seed=seed, workers=0, block_size=strategy.population_size)
    means = []
    began = time.perf_counter()
    trainer.fit(
        generations, progress=progress, callback=lambda t, _: means.append(float(t.population.mean.detach()[0]))
    )
    return means, time.perf_counter() - began


def plot(curves: dict, path: str, seed: int = 0) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 1 + len(curves), figsize=(5 * (1 + len(curves)), 3.6))
    x = np.linspace(0, 15, 3000)
    axes[0].plot(x, interference(x), lw=0.6)
    axes[0].axvline(MOST_SENSITIVE_X, ls="--", c="k")
    axes[0].set(title="(a) f(x) = 5 sin(x/5) sin(20x)", xlabel="x", ylabel="BC f(x)")
    for ax, (name, means) in zip(axes[1:], curves.items()):
        ax.plot(np.arange(1, len(means) + 1), means)
        ax.axhline(MOST_SENSITIVE_X, ls="--", c="k", label="5π/2 ≈ 7.854")
        ax.set(
            title=f"({chr(ord('b') + list(curves).index(name))}) {name}: the population's mean, seed {seed}",
            xlabel="generation",
            ylabel="population mean x",
        )
        ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(out: str = "runs/interference", seed: int = 0, scale: float = 1.0, progress: bool = False) -> dict:
    os.makedirs(out, exist_ok=True)
    curves, summary = (
        {},
        {"experiment": "interference", "target": MOST_SENSITIVE_X, "tolerance": TOLERANCE, "seed": seed},
    )
    chosen = variants(scale)
    if progress:
        plan = ", then ".join(f"{type(s).__name__} for {g:,} generations" for s, g in chosen.values())
        print(
            f"S1, the interference pattern: {plan}, population 500, from x = 1 towards 5π/2 ≈ 7.854. "
            f"About {1.5 * scale:.2g} minutes on a quiet 2-core machine.",
            flush=True,
        )
    for phase, (name, (strategy, generations)) in enumerate(chosen.items(), 1):
        if progress:
            print(f"[{phase}/{len(chosen)}] {type(strategy).__name__}", flush=True)
        means, seconds = train(strategy, generations, seed, progress=progress)
        if progress:
            print(
                f"[{phase}/{len(chosen)}] {type(strategy).__name__}: x = {means[-1]:.5f} after {generations:,} generations "
                f"({seconds:.0f} s)",
                flush=True,
            )
        curves[name] = means
        summary[name] = {
            "final_mean": means[-1],
            "error": abs(means[-1] - MOST_SENSITIVE_X),
            "converged": abs(means[-1] - MOST_SENSITIVE_X) <= TOLERANCE,
            "generations": generations,
            "seconds": round(seconds, 2),
            "ms_per_generation": round(1000 * seconds / max(generations, 1), 3),
        }
    path = os.path.join(out, "interference.png")
    plot(curves, path, seed)
    summary.update(plot=os.path.abspath(path), out=os.path.abspath(out), command=command_line(), machine=machine())
    return summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks run interference",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--out",
        default="runs/interference",
        help="where the summary and plot go (results/interference is the committed one)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--scale", type=float, default=1.0, help="multiply the generations (1.0: 1,000 MaxVar, 3,000 MaxEnt)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress, only the summary line")
    args = parser.parse_args(argv)
    summary = run(args.out, args.seed, args.scale, progress=not args.quiet)
    suite.finish(summary)
    print(f"plot written to {summary['plot']}")
    return 0 if all(summary[name]["converged"] for name in ("maxvar", "maxent")) else 1


if __name__ == "__main__":
    raise SystemExit(main())
