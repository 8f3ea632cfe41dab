"""The numbers that ``results/RESULTS.md`` quotes beside its figures, recomputed from the committed run
folders (``final_samples.npz``, ``bcs/``, ``history.jsonl``) and summaries, as JSON lines:
``python -m benchmarks.results_numbers``.

Shares are rounded by one rule everywhere (``share``): two decimals, half up, on the exact value.
Every ratio names the generations of both of its runs.
"""

import json
import os
from decimal import ROUND_HALF_UP, Decimal

import numpy as np

from benchmarks import suite
from benchmarks.common import emit

RESULTS = os.path.join(suite.REPOSITORY, "results")
SEEDS = (0, 1, 2)


def share(value: float) -> str:
    """A share as RESULTS.md writes it: two decimals, half up (0.125 -> 0.13)."""
    return str(Decimal(repr(float(value))).quantize(Decimal("0.01"), rounding=ROUND_HALF_UP))


def final(folder: str, strategy: str, seed: int) -> np.ndarray:
    return suite.load_final_samples(os.path.join(RESULTS, folder, strategy, f"seed{seed}"))[0][:, 0]


def generation_of(folder: str, strategy: str, seed: int) -> int:
    with np.load(os.path.join(RESULTS, folder, strategy, f"seed{seed}", suite.FINAL_SAMPLES)) as kept:
        return int(kept["generation"])


def cheetah_reach() -> None:
    """Forward and backward reach of the final samples, and the ratios to Standard ES's forward
    reach, each naming both runs' generations."""
    runs = {
        ("standard", 60): "cheetah",
        ("maxvar", 60): "cheetah",
        ("maxent", 60): "cheetah",
        ("maxvar", 100): "cheetah-maxvar-100",
    }
    reach = {}
    for (strategy, generations), folder in runs.items():
        assert all(generation_of(folder, strategy, s) == generations for s in SEEDS), (folder, strategy)
        xs = [final(folder, strategy, s) for s in SEEDS]
        reach[strategy, generations] = {
            "forward_median": float(np.median([x.max() for x in xs])),
            "backward_median": float(np.median([-x.min() for x in xs])),
            "share_plus_d": [share(np.mean(x > 20)) for x in xs],
            "share_minus_d": [share(np.mean(x < -20)) for x in xs],
            "share_plus_d_median": share(np.median([np.mean(x > 20) for x in xs])),
            "share_plus_d_range": [share(min(np.mean(x > 20) for x in xs)), share(max(np.mean(x > 20) for x in xs))],
            "share_minus_d_range": [share(min(np.mean(x < -20) for x in xs)), share(max(np.mean(x < -20) for x in xs))],
            "share_minus_d_median": share(np.median([np.mean(x < -20) for x in xs])),
        }
    standard = reach["standard", 60]["forward_median"]
    for (strategy, generations), r in reach.items():
        emit(
            {
                "what": "cheetah reach of the final samples",
                "strategy": strategy,
                "generations": generations,
                **r,
                "ratio_to": "Standard ES's forward reach at 60 generations",
                "forward_ratio": round(r["forward_median"] / standard, 2),
                "backward_ratio": round(r["backward_median"] / standard, 2),
            }
        )


def training_reach_at(folder: str, strategy: str, seed: int, generation: int) -> tuple[float, float]:
    bcs = suite.load_bcs(os.path.join(RESULTS, folder, strategy, f"seed{seed}"))[0]
    x = bcs[generation][:, 0]
    return float(x.max()), float(-x.min())


def s2a_pairs() -> None:
    """S2a: the farthest final distance (|x|) of Standard ES against each Evolvability ES run, every
    pair of seeds, at the same generation: the final populations' 2,000 samples (after 60
    generations) and generation 59's 200 training samples; the gap in per cent of Standard ES's."""
    for source in ("final samples after 60 generations", "training samples of generation 59"):

        def farthest(strategy, seed):
            if source.startswith("final"):
                return float(np.abs(final("cheetah", strategy, seed)).max())
            return max(training_reach_at("cheetah", strategy, seed, 59))

        standard = {s: farthest("standard", s) for s in SEEDS}
        for strategy in ("maxvar", "maxent"):
            other = {s: farthest(strategy, s) for s in SEEDS}
            gaps = [100 * (standard[a] - other[b]) / standard[a] for a in SEEDS for b in SEEDS]
            emit(
                {
                    "what": "S2a pairs",
                    "samples": source,
                    "strategy": strategy,
                    "pairs": len(gaps),
                    "standard_farther_in": sum(g > 0 for g in gaps),
                    "gap_percent_min": round(min(gaps), 1),
                    "gap_percent_max": round(max(gaps), 1),
                    "standard_m": [round(v, 1) for v in standard.values()],
                    "other_m": [round(v, 1) for v in other.values()],
                }
            )


def l2() -> None:
    """The L2 comparison (MaxEnt seed 0, 60 generations): the final samples' shares and reach, and
    the training samples' shares over the last 10 generations."""
    for value in ("0.005", "0.05"):
        folder = f"cheetah-l2-{value}"
        x = final(folder, "maxent", 0)
        bcs = suite.load_bcs(os.path.join(RESULTS, folder, "maxent", "seed0"))[0]
        last = np.concatenate([b[:, 0] for b in bcs[-10:]])
        with open(os.path.join(RESULTS, folder, "summary.json")) as handle:
            settled = json.load(handle)["strategies"]["maxent"]["settled_by_generation"]
        emit(
            {
                "what": "L2",
                "l2": value,
                "generations": generation_of(folder, "maxent", 0),
                "final_share_plus_d": share(np.mean(x > 20)),
                "final_share_minus_d": share(np.mean(x < -20)),
                "final_max_x": round(float(x.max()), 1),
                "final_min_x": round(float(x.min()), 1),
                "last_10_generations_share_plus_d": share(np.mean(last > 20)),
                "last_10_generations_share_minus_d": share(np.mean(last < -20)),
                "last_10_generations_max_x": round(float(last.max()), 1),
                "last_10_generations_min_x": round(float(last.min()), 1),
                "settled_by_generation": settled,
            }
        )


def ant_tables() -> None:
    """The Ant tables' shares (coverage, interior) under the one rounding rule, from the summaries
    (the runs of ``ant``, ``ant-fast`` and ``gmm`` kept no per-sample BCs) and the final samples."""
    for folder in ("ant", "ant-probe", "ant-fast", "ant-fig2", "ant-fig2-60"):
        with open(os.path.join(RESULTS, folder, "summary.json")) as handle:
            strategies = json.load(handle)["strategies"]
        emit(
            {
                "what": "Ant table",
                "folder": folder,
                **{
                    name: {
                        "angular_coverage": share(v["angular_coverage"]),
                        "interior_share": share(v["interior_share"]),
                    }
                    for name, v in strategies.items()
                },
            }
        )
    with open(os.path.join(RESULTS, "gmm", "summary.json")) as handle:
        variants = json.load(handle)["variants"]
    emit(
        {
            "what": "GMM Ant table",
            **{
                base: {
                    variant: {
                        "angular_coverage": share(v["angular_coverage"]),
                        "interior_share": share(v["interior_share"]),
                        "per_component_seed0": [share(c) for c in v.get("angular_coverage_per_component_seed0", [])],
                    }
                    for variant, v in by.items()
                }
                for base, by in variants.items()
            },
        }
    )


def gmm_cheetah() -> None:
    """The cheetah GMM table's shares, median over seeds, from the summary, under the one rule."""
    with open(os.path.join(RESULTS, "gmm-cheetah", "summary.json")) as handle:
        variants = json.load(handle)["variants"]
    emit(
        {
            "what": "GMM cheetah shares",
            **{
                base: {
                    variant: [share(v["share_beyond_plus_d"]), share(v["share_beyond_minus_d"])]
                    for variant, v in by.items()
                }
                for base, by in variants.items()
            },
            "per_component": {
                base: {
                    variant: [
                        [
                            share(
                                c["share_beyond_plus_d"]
                                if c["mean_final_position"][0] > 0
                                else c["share_beyond_minus_d"]
                            )
                            for c in seed
                        ]
                        for seed in v["per_component"]
                    ]
                    for variant, v in by.items()
                    if variant != "one"
                }
                for base, by in variants.items()
            },
        }
    )


def novelty() -> None:
    """The maze coverage of the novelty table, under the one rounding rule."""
    with open(os.path.join(RESULTS, "novelty", "summary.json")) as handle:
        strategies = json.load(handle)["strategies"]
    emit(
        {
            "what": "novelty coverage",
            **{
                name: {"median": share(v["coverage"]), "per_seed": [share(c) for c in v["per_seed_coverage"]]}
                for name, v in strategies.items()
            },
        }
    )


def main() -> int:
    cheetah_reach()
    s2a_pairs()
    l2()
    ant_tables()
    gmm_cheetah()
    novelty()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
