"""Why one mean does not run forwards as far as Standard ES: every condition's reach
towards +x and -x against a Standard ES trained in that direction, at equal generations, from the
committed run folders (no training). ``python -m benchmarks run why-forward``.

For each condition, at the last generation G that its Evolvability ES and Standard ES runs share:
the forward ratio (max x of the Evolvability ES samples over max x of Standard ES's towards +x, of
the Standard ES runs with the same seeds where the condition ran fewer seeds than the baseline),
the paper's backward measure (-min x over Standard ES's forward max x: figure 1 compares both
directions with Standard ES travelling forwards) and the backward ratio (-min x over -min x of a
Standard ES towards -x, only where one ran in the same env setting),
once of the generation's training samples (the runs' ``bcs``, medians over seeds) and once of the
evaluated final samples where both runs kept them at G (the first k of each, k the smaller count,
so that both maxima are over as many samples). The figure draws each run's per-generation reach in
both directions beside the Standard ES trained that way.

Where the reach comes from: a generation's farthest sample is its centre (median x) plus some
multiple of its spread (standard deviation of x). Each condition also gives both for its
Evolvability ES and its Standard ES at G, and the growth of the spread and of Standard ES's centre
per generation over the second half of the shared generations: one mean reaches as far forwards as
Standard ES only if its spread grows about as fast as Standard ES's centre moves.
"""

import argparse
import os

import numpy as np

from benchmarks import suite

RESULTS = "results"
BACKWARD = "why-forward/backward-ceiling"
#: condition -> (the Evolvability ES runs' experiment folder, the Standard ES runs' folder, the folder
#: of a Standard ES trained towards -x in the same env setting, or None where none was run).
CONDITIONS = {
    "baseline (60 generations)": ("cheetah", "cheetah", BACKWARD),
    "100 generations": ("why-forward/like-for-like", "why-forward/like-for-like", BACKWARD),
    "deterministic resets": ("why-forward/deterministic-resets", "why-forward/deterministic-resets", None),
    "no absolute position": ("why-forward/no-position", "why-forward/no-position", None),
    "horizon 330": ("why-forward/horizon-330", "why-forward/horizon-330", None),
    "rank-normalised BCs": ("why-forward/rank", "cheetah", BACKWARD),
    "authors' setting on MuJoCo": ("why-forward/authors-setting", "why-forward/authors-setting", None),
    "population 100": ("why-forward/population-100", "cheetah", BACKWARD),
    "population 400": ("why-forward/population-400", "cheetah", BACKWARD),
    "population 1000": ("why-forward/population-1000", "cheetah", BACKWARD),
    "PyBullet HalfCheetah, the authors' setting": ("why-forward/bullet-cheetah", "why-forward/bullet-cheetah", None),
}
EVOLVABILITY = ("maxent", "maxvar")


def seeds(root: str, folder: str, strategy: str) -> list[str]:
    path = os.path.join(root, folder, strategy)
    if not os.path.isdir(path):
        return []
    return [
        os.path.join(path, s)
        for s in sorted(os.listdir(path))
        if s.startswith("seed") and os.path.exists(os.path.join(path, s, "bcs"))
    ]


def paired(reference: list[str], runs: list[str]) -> list[str]:
    """The reference runs with the seeds of ``runs`` (same seed, same starting mean), all of them
    where none shares a seed."""
    names = {os.path.basename(r) for r in runs}
    matched = [r for r in reference if os.path.basename(r) in names]
    return matched or reference


def reach_curves(run: str) -> tuple[np.ndarray, np.ndarray]:
    """Max x and -min x of each generation's training samples."""
    bcs, _ = suite.load_bcs(run)
    return np.array([b[:, 0].max() for b in bcs]), np.array([-b[:, 0].min() for b in bcs])


def centre_and_spread(run: str) -> tuple[np.ndarray, np.ndarray]:
    """Median x and standard deviation of x of each generation's training samples."""
    bcs, _ = suite.load_bcs(run)
    return np.array([np.median(b[:, 0]) for b in bcs]), np.array([b[:, 0].std() for b in bcs])


def shape(runs: list[str], standard: list[str], g: int) -> dict:
    """Centre and spread at generation index ``g`` (medians over seeds), and their growth per
    generation from index ``g // 2`` to ``g``: the spread's, and Standard ES's centre's."""
    own = [centre_and_spread(r) for r in runs]
    reference = [centre_and_spread(r) for r in standard]
    h = g // 2

    def at(curves, which: int, generation: int) -> float:
        return float(np.median([c[which][generation] for c in curves]))

    out = {
        "centre_training": at(own, 0, g),
        "spread_training": at(own, 1, g),
        "standard_centre_training": at(reference, 0, g),
        "standard_spread_training": at(reference, 1, g),
    }
    if g > h:
        out["growth_from_generation"] = h + 1
        out["spread_growth_per_generation"] = (out["spread_training"] - at(own, 1, h)) / (g - h)
        out["standard_centre_growth_per_generation"] = (out["standard_centre_training"] - at(reference, 0, h)) / (g - h)
    return out


def final_reach(run: str, generation: int, k: int | None = None) -> tuple[float, float, int] | None:
    if not os.path.exists(os.path.join(run, suite.FINAL_SAMPLES)):
        return None
    with np.load(os.path.join(run, suite.FINAL_SAMPLES)) as kept:
        if int(kept["generation"]) != generation:
            return None
        x = kept["bc"][:k, 0]
    return float(x.max()), float(-x.min()), len(x)


def training_ratio(runs: list[str], standard: list[str], generations: int) -> float | None:
    """The median max x of ``runs`` over Standard ES's, of the training samples of generation
    ``generations`` (counted from 1); None if a run is shorter."""
    forward = [reach_curves(r)[0] for r in runs]
    reference = [reach_curves(r)[0] for r in standard]
    if min(len(c) for c in forward + reference) < generations:
        return None
    return float(np.median([c[generations - 1] for c in forward]) / np.median([c[generations - 1] for c in reference]))


def compare(runs: list[str], standard: list[str], backward: list[str]) -> dict:
    """The ratios of ``runs`` (one strategy, several seeds) against Standard ES at equal generations."""
    curves = [reach_curves(r) for r in runs]
    forward_std = [reach_curves(r)[0] for r in standard]
    backward_std = [reach_curves(r)[1] for r in backward]
    g = min(len(c[0]) for c in curves + [(f, f) for f in forward_std]) - 1
    ratio_curve = np.median([c[0][: g + 1] for c in curves], 0) / np.median([f[: g + 1] for f in forward_std], 0)
    out = {
        "seeds": len(runs),
        "generations": g + 1,
        "standard_generations": g + 1,
        "standard_seeds": len(standard),
        "forward_ratio_training_range_from_generation_20": [
            float(ratio_curve[20:].min()),
            float(ratio_curve[20:].max()),
        ]
        if g > 20
        else None,
        "forward_training": float(np.median([c[0][g] for c in curves])),
        "backward_training": float(np.median([c[1][g] for c in curves])),
        "standard_forward_training": float(np.median([f[g] for f in forward_std])),
    }
    out["forward_ratio_training"] = out["forward_training"] / out["standard_forward_training"]
    out.update(shape(runs, standard, g))
    out["backward_over_standard_forward_training"] = out["backward_training"] / out["standard_forward_training"]
    if backward_std and all(len(b) > g for b in backward_std):
        out["standard_backward_training"] = float(np.median([b[g] for b in backward_std]))
        out["backward_ratio_training"] = out["backward_training"] / out["standard_backward_training"]
    elif backward_std:  # the -x run is shorter: both ratios at its last generation
        h = min(len(b) for b in backward_std) - 1
        out["at_standard_backward_generations"] = {
            "generations": h + 1,
            "backward_training": float(np.median([c[1][h] for c in curves])),
            "standard_backward_training": float(np.median([b[h] for b in backward_std])),
            "backward_ratio_training": float(
                np.median([c[1][h] for c in curves]) / np.median([b[h] for b in backward_std])
            ),
            "forward_ratio_training": float(ratio_curve[h]),
        }
    finals = [final_reach(r, g + 1) for r in runs]
    standard_finals = [final_reach(r, g + 1) for r in standard]
    if None not in finals and None not in standard_finals:
        k = min(n for *_, n in finals + standard_finals)
        finals = [final_reach(r, g + 1, k) for r in runs]
        standard_finals = [final_reach(r, g + 1, k) for r in standard]
        out.update(
            final_samples_each=k,
            forward_final=float(np.median([f[0] for f in finals])),
            backward_final=float(np.median([f[1] for f in finals])),
            standard_forward_final=float(np.median([f[0] for f in standard_finals])),
        )
        out["forward_ratio_final"] = out["forward_final"] / out["standard_forward_final"]
        backward_finals = [final_reach(r, g + 1, k) for r in backward]
        if backward_finals and None not in backward_finals:
            out["standard_backward_final"] = float(np.median([f[1] for f in backward_finals]))
            out["backward_ratio_final"] = out["backward_final"] / out["standard_backward_final"]
    return out


def figure(root: str, out: str) -> str:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    colours = {"maxent": "tab:green", "maxvar": "tab:orange"}
    for side, ax in enumerate(axes):
        for strategy in EVOLVABILITY:
            for i, run in enumerate(seeds(root, "cheetah", strategy)):
                ax.plot(
                    reach_curves(run)[side],
                    color=colours[strategy],
                    alpha=0.7,
                    lw=1,
                    label=f"{strategy} (3 seeds)" if i == 0 else None,
                )
        reference = seeds(root, "cheetah", "standard") if side == 0 else seeds(root, BACKWARD, "standard-backward")
        for i, run in enumerate(reference):
            ax.plot(
                reach_curves(run)[side],
                color="tab:blue",
                lw=2,
                alpha=0.8,
                label=(
                    f"Standard ES towards {'+' if side == 0 else '-'}x ({len(reference)} seed{'s' * (len(reference) > 1)})"
                    if i == 0
                    else None
                ),
            )
        ax.set(
            xlabel="generation",
            ylabel="reach (m)" if side == 0 else None,
            title="forward: max x" if side == 0 else "backward: -min x",
        )
        ax.legend(fontsize="small")
    samples = len(suite.load_bcs(seeds(root, "cheetah", "standard")[0])[0][0])
    fig.suptitle(f"HalfCheetah-v5: the reach of each generation's {samples} training samples, every run drawn")
    return suite.save(fig, out, "reach_curves.png")


def conditions_figure(root: str, out: str) -> str:
    """One row per condition that has runs: the forward and backward reach of each generation's
    training samples, every run drawn, beside its Standard ES (and the -x Standard ES where one ran
    in that setting)."""
    import matplotlib.pyplot as plt

    present = [(c, f) for c, f in CONDITIONS.items() if any(seeds(root, f[0], s) for s in EVOLVABILITY)]
    fig, axes = plt.subplots(len(present), 2, figsize=(10, 2.3 * len(present)), squeeze=False)
    colours = {"maxent": "tab:green", "maxvar": "tab:orange", "standard": "tab:blue", "standard-backward": "tab:red"}
    for row, (condition, (folder, standard_folder, backward_folder)) in enumerate(present):
        for side, ax in enumerate(axes[row]):
            drawn = [(s, seeds(root, folder, s)) for s in EVOLVABILITY] + [
                ("standard", seeds(root, standard_folder, "standard"))
            ]
            if side == 1 and backward_folder:
                drawn.append(("standard-backward", seeds(root, backward_folder, "standard-backward")))
            for strategy, runs in drawn:
                for i, run in enumerate(runs):
                    ax.plot(
                        reach_curves(run)[0 if strategy == "standard" else side],
                        color=colours[strategy],
                        lw=1,
                        alpha=0.8,
                        label=f"{strategy} ({len(runs)} seed{'s' * (len(runs) > 1)})" if i == 0 else None,
                    )
            ax.set_title(
                f"{condition}: {'forward, max x' if side == 0 else 'backward, -min x (standard: its forward max x)'}",
                fontsize="small",
            )
            ax.set_ylabel("reach (m)" if side == 0 else None)
            ax.legend(fontsize="x-small")
    for ax in axes[-1]:
        ax.set_xlabel("generation")
    fig.suptitle("Every condition's reach per generation (training samples), every run drawn")
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    return suite.save(fig, out, "reach_curves_by_condition.png")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks run why-forward",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", default="results/why-forward")
    parser.add_argument("--results", default=RESULTS, help="the folder holding the experiments' outputs")
    args = parser.parse_args(argv)
    root = args.results
    table = {}
    for condition, (folder, standard_folder, backward_folder) in CONDITIONS.items():
        standard = seeds(root, standard_folder, "standard")
        backward = seeds(root, backward_folder, "standard-backward") if backward_folder else []
        for strategy in EVOLVABILITY:
            runs = seeds(root, folder, strategy)
            standard = paired(standard, runs)
            if runs and standard:
                entry = compare(runs, standard, backward)
                baseline = seeds(root, "cheetah", strategy), seeds(root, "cheetah", "standard")
                if folder != "cheetah" and all(baseline):
                    entry["baseline_forward_ratio_training_at_these_generations"] = training_ratio(
                        *baseline, entry["generations"]
                    )
                table[f"{condition}: {strategy}"] = {
                    "runs": os.path.join(root, folder, strategy),
                    "standard": os.path.join(root, standard_folder, "standard"),
                    **entry,
                }
    os.makedirs(args.out, exist_ok=True)
    summary = {
        "experiment": "why-forward",
        "conditions": table,
        "plots": ([figure(root, args.out)] if seeds(root, BACKWARD, "standard-backward") else [])
        + [conditions_figure(root, args.out)],
        "out": os.path.abspath(args.out),
        "command": suite.command_line(),
        "machine": suite.machine(),
    }
    return suite.finish(summary)


if __name__ == "__main__":
    raise SystemExit(main())
