"""``evoes train`` and ``evoes resume``: a run directory from a config, and going on with it."""

import os
import sys

from evoes import Trainer, __version__
from evoes.run import fit_loop
from evoes.cli import config as configs
from evoes.cli.help import command
from evoes.run.run_folder import CONFIG, checkpoint_path

TRAIN_HELP = """\
CONFIG is a YAML file (see configs/ for the paper's experiments):

  strategy:               # a registered name, or a name and its hyperparameters
    name: maxent
    population_size: 8
    sigma: 0.02
    lr: 0.01
  env: evoes/HalfCheetah-v5   # a Gymnasium id, or {id: ..., kwargs: {...}}
  horizon: 10
  workers: 0
  seed: 0
  generations: 2

Any keyword argument of Trainer (policy, behavior, seed, workers, horizon, init_from, ...) and of
Trainer.fit (generations, checkpoint_every) is a key; omitted keys take the Python API's defaults.
RUN_DIR receives the resolved config, history.jsonl, TensorBoard events, checkpoint.evoes and each
generation's BCs (bcs/)."""


def add_commands(subparsers) -> None:
    train = command(
        subparsers,
        "train",
        "train a population from a YAML config",
        TRAIN_HELP,
        "evoes train configs/cheetah.yaml --set strategy.population_size=200 --set horizon=250 --out runs/cheetah",
    )
    train.add_argument("config", metavar="CONFIG.yaml")
    train.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a key (dotted for sections: strategy.sigma=0.05, env.kwargs.reset_noise_scale=0); repeatable",
    )
    train.add_argument("--out", metavar="RUN_DIR", help="the run directory (default: runs/<config name>)")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(run=run_train)

    resume = command(
        subparsers,
        "resume",
        "go on with a run from its last checkpoint, bit for bit",
        "Without --generations, the run goes on to the generations its config asks for (after an\n"
        "interruption); with it, N more generations are run and the config's target moves with them.",
        "evoes resume runs/cheetah --generations 20",
    )
    resume.add_argument("run_dir", metavar="RUN_DIR")
    resume.add_argument("--generations", type=_positive, metavar="N", help="run N more generations")
    resume.add_argument(
        "--workers", type=_non_negative, metavar="N", help="worker processes this time (0: in this process)"
    )
    resume.add_argument("--quiet", action="store_true", help="no progress bar")
    resume.set_defaults(run=run_resume)


def run_train(args) -> int:
    config = configs.read(args.config, args.overrides)
    run_dir = args.out or os.path.join("runs", os.path.splitext(os.path.basename(args.config))[0])
    if os.path.exists(os.path.join(run_dir, CONFIG)) or os.path.exists(checkpoint_path(run_dir)):
        raise configs.ConfigError(
            f"{run_dir} already holds a run: `evoes resume {run_dir}` goes on with it, or pass another --out"
        )
    trainer = configs.build_trainer(config, args.config)
    try:  # everything fit would refuse, refused before the run directory is made, and kept for the run
        fit = _prepared(trainer, configs.fit_arguments(config), run_dir, args.quiet)
    except (TypeError, ValueError) as error:
        raise configs.ConfigError(f"{args.config}: {error}") from None
    os.makedirs(run_dir, exist_ok=True)
    note = f"resolved by evoes {__version__} from {args.config}" + (
        f" with --set {' '.join(args.overrides)}" if args.overrides else ""
    )
    configs.write(configs.resolved(config, trainer, fit), os.path.join(run_dir, CONFIG), note)
    return _fit(trainer, fit, run_dir)


def run_resume(args) -> int:
    path = os.path.join(args.run_dir, CONFIG)
    if not os.path.exists(args.run_dir):
        raise configs.ConfigError(f"{args.run_dir} does not exist")
    if not os.path.isdir(args.run_dir):
        raise configs.ConfigError(f"{args.run_dir} is a file, not a run directory")
    if not os.path.exists(path):
        raise configs.ConfigError(
            f"{args.run_dir} is not a run directory of `evoes train` or `fit(log_dir=)`: it has no {CONFIG}"
        )
    plain = _read_plain(path)
    env = plain.get("env")
    if isinstance(env, dict) and "id" in env and env["id"] is None:
        raise configs.ConfigError(
            f"{args.run_dir} was trained on an env instance or factory, which has no Gymnasium id for `evoes resume` to "
            f"build: go on in Python with Trainer.load({os.fspath(args.run_dir)!r}, env=YOUR_ENV).fit(), or register the env "
            f"with gymnasium.register and set its id under env: in {path}"
        )
    plain.pop("init_from", None)  # the run starts from its own checkpoint now, wherever its source went
    config = configs.check(plain, path)
    overrides = {} if args.workers is None else {"workers": args.workers}
    trainer = configs.resume_trainer(args.run_dir, config, path, **overrides)
    configs.check_resumed_fit(trainer, config, path)
    fit = configs.fit_arguments(config)
    if args.generations is not None:
        fit["generations"] = args.generations
        config["generations"] = trainer.generation + args.generations
        configs.write(
            {**_read_plain(path), "generations": config["generations"]},
            path,
            f"resolved by evoes {__version__}; generations raised by `evoes resume --generations {args.generations}`",
        )
    elif "generations" in config and config["generations"] is not None:
        fit["generations"] = config["generations"] - trainer.generation
        if fit["generations"] <= 0:
            print(
                f"{args.run_dir} is at generation {trainer.generation} of {config['generations']}: "
                f"pass --generations N to go on",
                file=sys.stderr,
            )
            return 0
    try:
        prepared = _prepared(trainer, fit, args.run_dir, args.quiet)
    except BaseException:
        trainer.close()
        raise
    return _fit(trainer, prepared, args.run_dir)


def _prepared(trainer: Trainer, fit: dict, run_dir: str, quiet: bool) -> fit_loop.FitArguments:
    """``fit``'s arguments for a run in ``run_dir``, checked as ``Trainer.fit`` checks them (the
    trainer encoded once, to prove it can be saved): what ``_fit`` then runs."""
    return fit_loop.prepare(
        trainer, **fit, log_dir=run_dir, checkpoint_path=checkpoint_path(run_dir), progress=not quiet
    )


def _fit(trainer: Trainer, fit: fit_loop.FitArguments, run_dir: str) -> int:
    """Run ``fit``, as ``Trainer.fit`` does, and say where the run is."""
    checkpoint = checkpoint_path(run_dir)
    with trainer:
        fit_loop.run(trainer, fit)
    if trainer.budget.stopped_by is None and trainer.budget.exhausted() is None:
        return 130  # Ctrl-C: fit saved the checkpoint and said how to resume
    last = trainer.history[-1] if trainer.history else {}
    print(
        f"{run_dir}: generation {trainer.generation}"
        + (f", fitness max {last['fitness_max']:.4g}, BC std {[round(s, 4) for s in last['bc_std']]}" if last else "")
        + f"\n  checkpoint {checkpoint}\n  next: evoes plot {run_dir} | evoes resume {run_dir} --generations N"
        f" | evoes render {run_dir} --samples 4 --out video.mp4 | evoes export {run_dir} --out policy.npz"
    )
    return 0


def _read_plain(path: str) -> dict:
    config = configs.read_yaml(path)
    if not isinstance(config, dict):
        raise configs.ConfigError(f"{path}: a config is a mapping of keys to values")
    return config


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise ValueError(text)
    return value


def _non_negative(text: str) -> int:
    value = int(text)
    if value < 0:
        raise ValueError(text)
    return value
