"""Figures S5, S6: meta-learning specialists with mixture populations. For MaxVar and MaxEnt: the
trained single component, a split of it into two components (``GMMSplit``) evolved for
``adapt_generations`` more generations, and a vanilla two-component GMM (components initialised
separately) trained from scratch for the same total number of generations.

    python -m benchmarks run gmm [--domain cheetah|ant] [--scale paper] [--pretrained DIR] [--strategies maxent]

``--domain cheetah`` (the default) splits the ``cheetah`` experiment's populations; the claim
shows if the split components specialise in opposite directions (mean final x of opposite signs,
each with most of its samples beyond d on its side) while the vanilla ones cover less.
``--domain ant`` splits the ``ant`` experiment's. The single-component runs are taken from
``--pretrained`` when there. Statistics are of each final population's evaluated samples.
"""

import os
from dataclasses import dataclass

import numpy as np

from benchmarks import adaptation, ant, cheetah, suite
from benchmarks.adaptation import pretrained
from benchmarks.locomotion import spread
from evoes import GMM, GMMSplit, Trainer

BASES = ("maxvar", "maxent")
COMPONENTS = 2


@dataclass(frozen=True)
class Domain:
    env: str
    scales: dict
    pretrained: str
    out: str
    two_d: bool


DOMAINS = {
    "cheetah": Domain(
        cheetah.ENV, {**cheetah.SCALES, "tiny": adaptation.TINY}, "results/cheetah", "results/gmm-cheetah", False
    ),
    "ant": Domain(ant.ENV, {**ant.SCALES, "tiny": adaptation.TINY}, "results/ant", "results/gmm", True),
}


def hyperparameters(base: str, scale: suite.Scale) -> dict:
    values = dict(
        base=base, components=COMPONENTS, population_size=scale.population, sigma=scale.sigma, lr=scale.lr, l2=scale.l2
    )
    if base == "maxent":
        values["kernel_std"] = scale.kernel_std
    return values


def component_statistics(bc: np.ndarray, component: np.ndarray, two_d: bool, distance: float) -> list[dict]:
    return [
        {
            "component": int(k),
            "samples": int((component == k).sum()),
            "mean_final_position": bc[component == k].mean(0).tolist(),
            **spread(bc[component == k], two_d, distance),
        }
        for k in np.unique(component)
    ]


def run(domain: Domain, scale: suite.Scale, out: str, source: str, bases=BASES) -> dict:
    summary, finals, seed0 = {}, {}, {}
    for base in bases:
        summary[base], finals[base], seed0[base] = {}, {}, {}
        for seed in range(scale.seeds):
            one = pretrained(domain.env, base, seed, scale, source, out)
            vanilla = suite.run_dir(out, "vanilla", base, f"seed{seed}")
            suite.train(
                lambda: Trainer(
                    GMM(**hyperparameters(base, scale)),
                    domain.env,
                    horizon=scale.horizon,
                    seed=seed,
                    workers=scale.workers,
                ),
                scale.generations + scale.adapt_generations,
                vanilla,
                workers=scale.workers,
                final_samples=scale.final_samples,
            )
            split = suite.run_dir(out, "split", base, f"seed{seed}")
            suite.train(
                lambda: Trainer(
                    GMMSplit(**hyperparameters(base, scale)),
                    domain.env,
                    horizon=scale.horizon,
                    seed=seed,
                    init_from=one,
                    workers=scale.workers,
                ),
                scale.adapt_generations,
                split,
                workers=scale.workers,
                final_samples=scale.final_samples,
            )
            for variant, directory in (("one", os.path.dirname(one)), ("vanilla", vanilla), ("split", split)):
                finals[base].setdefault(variant, []).append(suite.final_population(directory))
                seed0[base].setdefault(variant, directory)
        for variant, items in finals[base].items():
            stats = [spread(bc, domain.two_d, scale.distance) for bc, _ in items]
            keys = [k for k in stats[0] if k not in ("d", "r")]
            summary[base][variant] = {
                **{key: float(np.median([s[key] for s in stats])) for key in keys},
                "max_distance": float(np.median([suite.max_distance(bc) for bc, _ in items])),
                "per_component": [component_statistics(bc, comp, domain.two_d, scale.distance) for bc, comp in items],
                "distance": scale.distance,
            }
    plots = [figure(seed0, domain.two_d, out)]
    return {
        "experiment": "gmm",
        "env": domain.env,
        "scale": suite.describe(scale),
        "components": COMPONENTS,
        "generations": {
            "one": scale.generations,
            "split": f"{scale.generations} + {scale.adapt_generations}",
            "vanilla": scale.generations + scale.adapt_generations,
        },
        "variants": summary,
        "plots": plots,
        "out": os.path.abspath(out),
        "command": suite.command_line(),
        "machine": suite.machine(),
    }


def figure(directories: dict, two_d: bool, out: str) -> str:
    """Per base: the single component, then each component of the vanilla and the split GMM
    (seed 0's run folders in ``directories[base][variant]``), following ``evoes.outputs.plotting``'s rule."""
    import matplotlib.pyplot as plt

    panels = [("one", None)] + [(v, k) for v in ("vanilla", "split") for k in range(COMPONENTS)]

    def panel(base, variant, k):
        label = f"{base}: one component" if k is None else f"{base}: {variant}, component {k}"
        return suite.final_panel(directories[base][variant], label, None if k is None else (lambda bc, comp: comp == k))

    if not two_d:
        fig, axes = plt.subplots(1, len(directories), figsize=(6.4 * len(directories), 4.0), squeeze=False)
        for ax, base in zip(axes[0], directories):
            chosen = [panel(base, variant, k) for variant, k in panels]
            styles = [{"linestyle": "--" if variant == "vanilla" else "-"} for variant, _ in panels]
            suite.histograms_1d(ax, chosen, title=f"{base}: the final populations' samples", styles=styles)
        return suite.save(fig, out, "gmm_histograms.png")
    fig, axes = plt.subplots(
        len(directories),
        len(panels),
        figsize=(3.3 * len(panels) + 1, 3.4 * len(directories)),
        squeeze=False,
        layout="constrained",
    )
    suite.heatmaps_2d(axes.ravel(), [panel(base, variant, k) for base in directories for variant, k in panels])
    return suite.save(fig, out, "gmm_heatmaps.png")


def redraw(domain: Domain, scale: suite.Scale, out: str, source: str, bases=BASES) -> int:
    """The figure of the runs under ``out`` (``--figures-only``); the single components from ``source``."""
    present = [base for base in bases if os.path.isdir(os.path.join(out, "split", base))]
    directories = {}
    for base in present:
        one = os.path.join(source, base, "seed0")
        if not os.path.isdir(one):
            one = suite.existing_run(out, "pretrain", base, "seed0")
        directories[base] = {
            "one": one,
            "vanilla": suite.existing_run(out, "vanilla", base, "seed0"),
            "split": suite.existing_run(out, "split", base, "seed0"),
        }
    return suite.figures_finished("gmm", out, [figure(directories, domain.two_d, out)])


def main(argv=None) -> int:
    domain_name, argv = suite.domain(argv, DOMAINS)
    domain = DOMAINS[domain_name]
    scale, args = suite.parse(
        "gmm",
        domain.scales,
        argv,
        __doc__,
        pretrained=domain.pretrained,
        out=domain.out,
        strategies=BASES,
        domains=tuple(DOMAINS),
    )
    if args.figures_only:
        return redraw(domain, scale, args.out, args.pretrained, tuple(args.strategies))
    return suite.finish(run(domain, scale, args.out, args.pretrained, tuple(args.strategies)))


if __name__ == "__main__":
    raise SystemExit(main())
