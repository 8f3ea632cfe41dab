"""What the paper's experiments share: scales, resumable seeded runs, statistics and figures."""

import json
import os
import sys
from dataclasses import asdict, dataclass, replace

import numpy as np

from benchmarks.common import command_line, machine  # noqa: F401  (also sets the Agg backend)
from evoes import Trainer
from evoes.run import run_folder
from evoes.outputs.plotting import (  # noqa: F401  (the experiments' figures)
    Generations,
    Samples,
    axis_limit,
    band_line,
    heatmaps_1d,
    heatmaps_2d,
    histograms_1d,
    note_outside,
    seed_bands,
    seed_text,
)


@dataclass(frozen=True)
class Scale:
    """One experiment's size. ``distance`` is d (1-D) or r (2-D) of the summary statistics."""

    population: int
    sigma: float
    lr: float
    l2: float
    horizon: int
    generations: int
    seeds: int
    distance: float
    adapt_generations: int = 20
    kernel_std: float = 1.0
    workers: int | None = None
    final_samples: int = 2000
    #: The locomotion experiments' settings of the authors' code, off by default: every episode
    #: reset with the run's seed, no absolute position in the inputs, MaxVar/MaxEnt's BC normaliser.
    deterministic_resets: bool = False
    position_in_inputs: bool = True
    bc_normalizer: str = "whiten"
    #: Ant-v5 ends an episode when the torso rises above 1.0 m; PyBullet's Ant has no such bound.
    upper_height_bound: bool = True


PAPER = dict(
    population=10_000,
    sigma=0.02,
    lr=0.01,
    l2=0.05,
    horizon=1000,
    generations=100,
    seeds=6,
    adapt_generations=20,
    final_samples=10_000,
)
FINAL_SAMPLES = "final_samples.npz"


def choose_scale(scales: dict, name: str, **overrides) -> Scale:
    if name not in scales:
        raise SystemExit(f"unknown scale {name!r}; choose from {sorted(scales)}")
    return replace(scales[name], **{k: v for k, v in overrides.items() if v is not None})


def domain(argv, domains: dict) -> tuple[str, list[str]]:
    """The ``--domain`` among ``argv`` (the first of ``domains`` by default), and ``argv``; the
    experiment's scales depend on it, so it is read before the other options."""
    import argparse

    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--domain", default=next(iter(domains)), choices=sorted(domains))
    argv = list(sys.argv[1:] if argv is None else argv)
    return parser.parse_known_args(argv)[0].domain, argv


def parse(
    experiment: str,
    scales: dict,
    argv=None,
    doc: str | None = None,
    pretrained: str | None = None,
    strategies: tuple[str, ...] = (),
    out: str | None = None,
    domains: tuple[str, ...] = (),
    envs: tuple[str, ...] = (),
    more_strategies: tuple[str, ...] = (),
    settings: bool = False,
    extra=None,
):
    """The options every experiment takes; returns (scale, arguments). With ``strategies``, a
    ``--strategies`` option picks which of them (or of ``more_strategies``) to run (all of
    ``strategies`` by default; with ``--figures-only``, those of ``more_strategies`` too, so that a
    redraw finds every run folder there is); with ``settings``, the options of the authors' code that the
    locomotion experiments take (``--deterministic-resets``, ``--no-position``,
    ``--bc-normalizer``); with ``pretrained``, a
    ``--pretrained`` folder (that default) of the pre-trained runs; with ``domains``, ``--domain``;
    with ``envs``, ``--env`` (the first by default); ``extra(parser)`` adds an experiment's own options."""
    import argparse

    parser = argparse.ArgumentParser(
        prog=f"python -m benchmarks run {experiment}",
        description=doc,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--scale", default="default", choices=sorted(scales))
    parser.add_argument("--seeds", type=int)
    parser.add_argument("--generations", type=int)
    parser.add_argument("--population", type=int)
    parser.add_argument("--horizon", type=int)
    parser.add_argument("--workers", type=int)
    parser.add_argument("--l2", type=float, help="Adam's coupled weight decay")
    parser.add_argument(
        "--final-samples", type=int, help="samples of each final population to evaluate for the figures"
    )
    parser.add_argument(
        "--distance",
        type=float,
        help="the d (1-D) or r (2-D) of the shares and coverage the summary gives, in metres",
    )
    parser.add_argument("--out", default=out or f"results/{experiment}")
    parser.add_argument(
        "--figures-only",
        action="store_true",
        help="redraw the figures from the run folders under --out, at the scale of its summary.json; "
        "nothing is trained or evaluated and summary.json is left as it is",
    )
    if strategies:
        parser.add_argument("--strategies", nargs="+", choices=(*strategies, *more_strategies), default=None)
    if settings:
        parser.add_argument(
            "--deterministic-resets",
            action="store_true",
            default=None,
            help="reset every episode with the run's seed (the authors' code's --env-deterministic)",
        )
        parser.add_argument(
            "--no-position",
            dest="position_in_inputs",
            action="store_false",
            default=None,
            help="leave the absolute position out of the policy's inputs (PyBullet's observation has none)",
        )
        parser.add_argument(
            "--bc-normalizer",
            choices=("whiten", "rank"),
            help="MaxVar/MaxEnt's BC normaliser (default whiten; the authors' code ranks)",
        )
        parser.add_argument(
            "--no-upper-height-bound",
            dest="upper_height_bound",
            action="store_false",
            default=None,
            help="Ant only: end an episode only when the torso falls below 0.2 m, as PyBullet's Ant does "
            "(Ant-v5 also ends it above 1.0 m)",
        )
    if pretrained:
        parser.add_argument("--pretrained", default=pretrained, help="where the pre-trained populations' runs are")
    if envs:
        parser.add_argument("--env", default=envs[0], choices=envs, help="the env id (default: %(default)s)")
    if domains:
        parser.add_argument(
            "--domain", default=domains[0], choices=domains, help="the task family (default: %(default)s)"
        )
    if extra:
        extra(parser)
    args = parser.parse_args(argv)
    if args.distance is not None and not args.distance > 0:
        parser.error(f"--distance must be a positive number of metres, got {args.distance}")
    if strategies and args.strategies is None:
        args.strategies = [*strategies, *(more_strategies if args.figures_only else ())]
    if args.figures_only:
        return saved_scale(args.out), args
    scale = choose_scale(
        scales,
        args.scale,
        seeds=args.seeds,
        generations=args.generations,
        workers=args.workers,
        population=args.population,
        horizon=args.horizon,
        l2=args.l2,
        final_samples=args.final_samples,
        distance=args.distance,
        **{
            key: getattr(args, key, None)
            for key in ("deterministic_resets", "position_in_inputs", "bc_normalizer", "upper_height_bound")
        },
    )
    return scale, args


def saved_scale(out: str) -> Scale:
    """The scale that made the runs under ``out``, from its ``summary.json`` (fields it lacks, from
    runs older than them, keep the Scale's defaults; ``final_samples`` then is 0: none were kept)."""
    from dataclasses import fields

    path = os.path.join(out, "summary.json")
    if not os.path.exists(path):
        raise SystemExit(f"--figures-only: {path} does not exist; it names the scale of the runs to redraw")
    with open(path) as handle:
        saved = json.load(handle).get("scale")
    if not isinstance(saved, dict):
        raise SystemExit(f"--figures-only: {path} has no 'scale' object")
    names = {f.name for f in fields(Scale)}
    try:
        return Scale(**{"final_samples": 0, **{k: v for k, v in saved.items() if k in names}})
    except TypeError as error:
        raise SystemExit(f"--figures-only: the 'scale' of {path} is incomplete: {error}") from None


def existing_run(*parts, samples: bool = True) -> str:
    """A run folder that must already exist (``--figures-only`` reads, never trains), holding
    per-sample BCs (bcs/) unless ``samples`` is False."""
    path = os.path.join(*[str(p) for p in parts])
    if not os.path.isdir(path):
        raise SystemExit(f"--figures-only: no run folder {path}")
    if samples and not os.path.isdir(os.path.join(path, run_folder.BCS)):
        raise SystemExit(
            f"--figures-only: {path} kept no per-sample BCs ({run_folder.BCS}/), so its figures cannot be redrawn"
        )
    return path


def seed_of(directory: str) -> int:
    """The seed of a run folder named ``seedK``."""
    name = os.path.basename(os.path.normpath(directory))
    if not name.startswith("seed") or not name[4:].isdigit():
        raise ValueError(f"{directory}: a run folder of the experiments is named seedK")
    return int(name[4:])


def figures_finished(experiment: str, out: str, plots: list[str]) -> int:
    """The JSON line of a ``--figures-only`` redraw: which figures were drawn."""
    from benchmarks.common import emit

    emit(
        {
            "experiment": experiment,
            "figures_only": True,
            "out": repository_path(out),
            "plots": [repository_path(p) for p in plots],
            "command": command_line(),
        }
    )
    return 0


def run_dir(out: str, *parts) -> str:
    path = os.path.join(out, *[str(p) for p in parts])
    os.makedirs(path, exist_ok=True)
    return path


def train(make_trainer, generations: int, directory: str, *, workers: int | None, final_samples: int = 0) -> Trainer:
    """Train to ``generations`` in ``directory``, resuming from its checkpoint if one is there.

    ``workers`` is the scale's (None: one per CPU), given again because a checkpoint keeps the run,
    not how it was executed: without it a resumed run would take the default workers whatever
    ``--workers`` said.

    Writes ``checkpoint.evoes`` (or goes on with an earlier run's ``checkpoint.pt``) after every generation and the trainer's log (``history.jsonl``,
    TensorBoard events, each generation once after a resume, and each generation's per-sample
    BCs and mixture components in ``bcs/gen_NNNN.npz`` for the heat-maps); then the BCs of
    ``final_samples`` fresh samples of the final population in ``final_samples.npz``.
    """
    path = run_folder.checkpoint_path(directory)
    kwargs = {} if workers is None else {"workers": workers}
    trainer = Trainer.load(path, **kwargs) if os.path.exists(path) else make_trainer()
    remaining = generations - trainer.generation
    if remaining > 0:
        trainer.fit(remaining, progress=False, log_dir=directory, checkpoint_path=path)
    if final_samples:
        keep_final_samples(trainer, directory, final_samples)
    trainer.close()
    return trainer


def keep_final_samples(trainer: Trainer, directory: str, n: int) -> None:
    """``n`` samples of the trainer's population evaluated (``Trainer.sample_behaviors``) and kept,
    unless the file already holds as many of this generation's."""
    path = os.path.join(directory, FINAL_SAMPLES)
    if os.path.exists(path):
        with np.load(path) as kept:
            if int(kept["generation"]) == trainer.generation and len(kept["bc"]) == n:
                return
    bc, component = trainer.sample_behaviors(n, components=True)
    np.savez_compressed(
        path, bc=bc.astype(np.float32), component=component.astype(np.int8), generation=trainer.generation
    )


def load_final_samples(directory: str) -> tuple[np.ndarray, np.ndarray]:
    """The (BCs, components) that ``keep_final_samples`` kept in ``directory``."""
    with np.load(os.path.join(directory, FINAL_SAMPLES)) as kept:
        return kept["bc"], kept["component"]


def final_population(directory: str) -> tuple[np.ndarray, np.ndarray]:
    """The final population's evaluated samples and their components, or, for a run that kept
    none, its last generation's training samples."""
    if os.path.exists(os.path.join(directory, FINAL_SAMPLES)):
        return load_final_samples(directory)
    bcs, components = load_bcs(directory)
    return bcs[-1], components[-1]


def final_panel(directory: str, label: str, mask=None) -> Samples:
    """The final population's samples of a run for a figure, saying which they are: the evaluated
    samples (``after N generations``) or, for a run that kept none, the last generation's training
    samples. ``mask(bc, component)`` picks some of them (one mixture component)."""
    path = os.path.join(directory, FINAL_SAMPLES)
    if os.path.exists(path):
        with np.load(path) as kept:
            bc, component, when = kept["bc"], kept["component"], f"after {int(kept['generation'])} generations"
    else:
        generations, bcs, components = run_folder.load_bcs(directory)
        if not bcs:
            raise SystemExit(f"{directory} holds neither {FINAL_SAMPLES} nor per-sample BCs (bcs/): no samples to draw")
        bc, component, when = bcs[-1], components[-1], generations[-1]
    if mask is not None:
        bc = bc[mask(bc, component)]
    return Samples(bc, label, seed_of(directory), when)


def load_bcs(directory: str) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Each generation's per-sample BCs and mixture components, in generation order."""
    _, bcs, components = run_folder.load_bcs(directory)
    return bcs, components


load_history = run_folder.load_history


# -- statistics --------------------------------------------------------------------------------
def max_distance(bc: np.ndarray) -> float:
    """The farthest any sample ended from the origin."""
    return float(np.linalg.norm(bc, axis=1).max())


def one_d_shares(bc: np.ndarray, d: float) -> dict:
    x = bc[:, 0]
    return {"share_beyond_plus_d": float(np.mean(x > d)), "share_beyond_minus_d": float(np.mean(x < -d)), "d": d}


def two_d_coverage(bc: np.ndarray, r: float, sectors: int = 16) -> dict:
    """Angular coverage: the share of ``sectors`` direction sectors holding a sample beyond radius r;
    interior: the share of samples within r/2 of the origin (degenerate, hardly-moving policies)."""
    radius = np.linalg.norm(bc[:, :2], axis=1)
    angle = np.arctan2(bc[:, 1], bc[:, 0])
    sector = ((angle + np.pi) / (2 * np.pi) * sectors).astype(int) % sectors
    covered = np.unique(sector[radius > r])
    return {"angular_coverage": len(covered) / sectors, "interior_share": float(np.mean(radius < r / 2)), "r": r}


def band(curves: list[list[float]]) -> dict:
    """Median and range over seeds, generation by generation."""
    length = min(len(c) for c in curves)
    values = np.array([c[:length] for c in curves])
    return {"median": np.median(values, 0).tolist(), "min": values.min(0).tolist(), "max": values.max(0).tolist()}


# -- figures -------------------------------------------------------------------------------------
def save(fig, out: str, name: str) -> str:
    path = os.path.abspath(os.path.join(out, name))
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


#: The repository's root: paths under it are kept relative to it in summaries.
REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def repository_path(path: str) -> str:
    """``path`` relative to the repository if it lies inside it, else absolute."""
    path = os.path.abspath(path)
    if os.path.commonpath([path, REPOSITORY]) == REPOSITORY:
        return os.path.relpath(path, REPOSITORY)
    return path


def finish(summary: dict) -> int:
    """Print the summary as one JSON line and keep it as ``summary.json`` in the output folder,
    its ``out``, ``plot`` and ``plots`` relative to the repository, so that it reads the same on
    any machine."""
    from benchmarks.common import emit

    directory = summary["out"]
    for key in ("out", "plot"):
        if key in summary:
            summary[key] = repository_path(summary[key])
    if "plots" in summary:
        summary["plots"] = [repository_path(p) for p in summary["plots"]]
    with open(os.path.join(directory, "summary.json"), "w") as handle:
        json.dump(summary, handle, indent=1)
    emit(summary)
    return 0


def describe(scale: Scale) -> dict:
    return asdict(scale)
