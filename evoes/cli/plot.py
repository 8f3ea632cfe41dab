"""``evoes plot``: one PNG of a run's BCs, fitness and BC spread."""

import os

from evoes.cli.help import command


def add_commands(subparsers) -> None:
    plot = command(
        subparsers,
        "plot",
        "plot a run's BCs, fitness and BC spread to a PNG",
        "1-D BCs: the heat-map of the samples' BC per generation (the paper's figure 1); 2-D: the\n"
        "final generation's scatter (or heat-map, for large populations; figure 2). Also reads the\n"
        "run folders of `python -m benchmarks`.",
        "evoes plot runs/cheetah",
        "evoes plot runs/ant --out ant.png",
        "evoes plot runs/cheetah --samples 2000",
    )
    plot.add_argument("run_dir", metavar="RUN_DIR")
    plot.add_argument("--out", metavar="PNG", help="default: RUN_DIR/plot.png")
    plot.add_argument(
        "--samples",
        metavar="N",
        type=int,
        default=0,
        help="also evaluate N fresh samples of the run's final population (from its checkpoint) "
        "and draw their BCs, as the paper's heat-maps do",
    )
    plot.add_argument("--workers", metavar="W", type=int, help="worker processes for --samples (default: one per CPU)")
    plot.set_defaults(run=run)


def run(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from evoes.cli.config import ConfigError
    from evoes.run.run_folder import load_bcs, load_history
    from evoes.outputs.plotting import run_figure

    history = load_history(args.run_dir)
    generations, bcs, components = load_bcs(args.run_dir)
    if not history and not bcs:
        raise ConfigError(f"{args.run_dir} has neither history.jsonl nor bcs/: is it a run directory?")
    final = final_population(args) if args.samples else None
    fig = run_figure(
        history,
        bcs,
        components,
        generations,
        title=os.path.basename(os.path.normpath(args.run_dir)),
        final=final,
        seed=run_seed(args.run_dir),
        behavior=run_behavior(args.run_dir),
    )
    out, kind = image_path(args.out, args.run_dir, fig.canvas.get_supported_filetypes())
    fig.savefig(out, dpi=110, format=kind)
    plt.close(fig)
    print(out)
    return 0


def _config(run_dir) -> dict:
    """The run folder's ``config.yaml``, or {} where it has none (a run of the benchmarks before
    the trainer wrote it)."""
    import yaml

    from evoes.run.run_folder import CONFIG

    path = os.path.join(run_dir, CONFIG)
    if not os.path.exists(path):
        return {}
    with open(path) as handle:
        config = yaml.safe_load(handle) or {}
    return config if isinstance(config, dict) else {}


def run_seed(run_dir):
    """The seed in the run folder's ``config.yaml``, or None where it has none."""
    return _config(run_dir).get("seed")


def run_behavior(run_dir):
    """The registered name of the run's behaviour, from its ``config.yaml``, or None."""
    behavior = _config(run_dir).get("behavior")
    return behavior if isinstance(behavior, str) else None


def image_path(out, run_dir, kinds: dict) -> tuple[str, str]:
    """(the file ``--out`` names, its image format): ``RUN_DIR/plot.png`` without ``--out``,
    ``DIR/plot.png`` for a directory, ``NAME.png`` for a name without a suffix; an unknown suffix
    is refused. The path printed is the path written."""
    from evoes.util import validation
    from evoes.cli.config import ConfigError

    if out is None or os.path.isdir(out):
        out = os.path.join(run_dir if out is None else out, "plot.png")
    suffix = os.path.splitext(out)[1].lstrip(".").lower()
    if not suffix:
        out, suffix = f"{out}.png", "png"
    if suffix not in kinds:
        raise ConfigError(
            f"--out {out}: cannot write a .{suffix} image; name a {', '.join(f'.{k}' for k in sorted(kinds))} file"
        )
    validation.writable_file("--out", out)
    return out, suffix


def final_population(args):
    """The BCs and components of ``args.samples`` samples of the checkpoint's population."""
    from evoes.cli.config import ConfigError, load_trainer

    if args.samples < 0:
        raise ConfigError(f"--samples must be a positive number of samples, got {args.samples}")
    overrides = {} if args.workers is None else {"workers": args.workers}
    with load_trainer(args.run_dir, **overrides) as trainer:
        bcs, components = trainer.sample_behaviors(args.samples, components=True)
        return bcs, components, trainer.generation
