"""Figures S5, S6: meta-learning specialists with mixture populations on Ant. For MaxVar and
MaxEnt: one component, a vanilla two-component GMM (components initialised separately), and a
split of the trained single component into two, evolved for 20 more generations.

    python -m benchmarks run gmm [--scale paper] [--pretrained results/ant]

The single-component runs are taken from ``--pretrained`` (the ``ant`` experiment) when there.
"""

import os

import numpy as np

from benchmarks import suite
from benchmarks import adaptation
from benchmarks.adaptation import pretrained
from benchmarks.ant import ENV
from benchmarks.ant import SCALES as ANT_SCALES
from evoes import GMM, GMMSplit, Trainer

SCALES = {**ANT_SCALES, "tiny": adaptation.SCALES["tiny"]}  # the ant runs' sizes and radius r
BASES = ("maxvar", "maxent")
COMPONENTS = 2


def hyperparameters(base: str, scale: suite.Scale) -> dict:
    values = dict(base=base, components=COMPONENTS, population_size=scale.population, sigma=scale.sigma, lr=scale.lr, l2=scale.l2)
    if base == "maxent":
        values["kernel_std"] = scale.kernel_std
    return values


def run(scale: suite.Scale, out: str, source: str) -> dict:
    summary, finals = {}, {}
    for base in BASES:
        summary[base], finals[base] = {}, {}
        for seed in range(scale.seeds):
            one = pretrained(base, seed, scale, source, out)
            vanilla = suite.run_dir(out, "vanilla", base, f"seed{seed}")
            suite.train(lambda: Trainer(GMM(**hyperparameters(base, scale)), ENV, horizon=scale.horizon, seed=seed, workers=scale.workers),
                        scale.generations, vanilla)
            split = suite.run_dir(out, "split", base, f"seed{seed}")
            suite.train(lambda: Trainer(GMMSplit(**hyperparameters(base, scale)), ENV, horizon=scale.horizon, seed=seed,
                                        init_from=one, workers=scale.workers),
                        scale.adapt_generations, split)
            one_dir = os.path.dirname(one)
            for variant, directory in (("one", one_dir), ("vanilla", vanilla), ("split", split)):
                bcs, components = suite.load_bcs(directory)
                finals[base].setdefault(variant, []).append((bcs[-1], components[-1]))
        for variant, items in finals[base].items():
            stats = [suite.two_d_coverage(bc, scale.distance) for bc, _ in items]
            per_component = [
                [suite.two_d_coverage(bc[comp == k], scale.distance)["angular_coverage"] for k in np.unique(comp)] for bc, comp in items
            ]
            summary[base][variant] = {
                "angular_coverage": float(np.median([s["angular_coverage"] for s in stats])),
                "interior_share": float(np.median([s["interior_share"] for s in stats])),
                "max_distance": float(np.median([suite.max_distance(bc) for bc, _ in items])),
                "angular_coverage_per_component_seed0": per_component[0],
                "r": scale.distance,
            }
    plots = [figure(finals, out)]
    return {"experiment": "gmm", "env": ENV, "scale": suite.describe(scale), "components": COMPONENTS, "variants": summary,
            "plots": plots, "out": os.path.abspath(out), "command": suite.command_line(), "machine": suite.machine()}


def figure(finals: dict, out: str) -> str:
    """Per base: the single component, then each component of the vanilla and the split GMM (seed 0)."""
    import matplotlib.pyplot as plt

    panels = [("one", None)] + [(v, k) for v in ("vanilla", "split") for k in range(COMPONENTS)]
    everything = np.concatenate([bc for base in finals.values() for items in base.values() for bc, _ in items])
    limit = float(np.percentile(np.abs(everything), 99.5)) or 1.0
    fig, axes = plt.subplots(len(finals), len(panels), figsize=(3.1 * len(panels), 3.1 * len(finals)), squeeze=False)
    for row, (base, variants) in enumerate(finals.items()):
        for col, (variant, k) in enumerate(panels):
            bc, comp = variants[variant][0]
            chosen = bc if k is None else bc[comp == k]
            title = f"{base}: one component" if k is None else f"{base}: {variant}, component {k}"
            suite.heatmap_2d(axes[row][col], chosen, limit, title=title)
    return suite.save(fig, out, "gmm_heatmaps.png")


def main(argv=None) -> int:
    scale, args = suite.parse("gmm", SCALES, argv, __doc__, pretrained=True)
    return suite.finish(run(scale, args.out, args.pretrained))


if __name__ == "__main__":
    raise SystemExit(main())
