"""``evoes plot``: one PNG of a run's BCs, fitness and BC spread."""

import os

from evoes.cli.help import command


def add_commands(subparsers) -> None:
    plot = command(subparsers, "plot", "plot a run's BCs, fitness and BC spread to a PNG",
                   "1-D BCs: the heat-map of the samples' BC per generation (the paper's figure 1); 2-D: the\n"
                   "final generation's scatter (or heat-map, for large populations; figure 2). Also reads the\n"
                   "run folders of `python -m benchmarks`.",
                   "evoes plot runs/cheetah", "evoes plot runs/ant --out ant.png")
    plot.add_argument("run_dir", metavar="RUN_DIR")
    plot.add_argument("--out", metavar="PNG", help="default: RUN_DIR/plot.png")
    plot.set_defaults(run=run)


def run(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from evoes.cli.config import ConfigError
    from evoes.cli.run_directory import load_bcs, load_history
    from evoes.plotting import run_figure

    history = load_history(args.run_dir)
    generations, bcs, components = load_bcs(args.run_dir)
    if not history and not bcs:
        raise ConfigError(f"{args.run_dir} has neither history.jsonl nor bcs/: is it a run directory?")
    fig = run_figure(history, bcs, components, generations, title=os.path.basename(os.path.normpath(args.run_dir)))
    out = args.out or os.path.join(args.run_dir, "plot.png")
    fig.savefig(out, dpi=110)
    plt.close(fig)
    print(out)
    return 0
