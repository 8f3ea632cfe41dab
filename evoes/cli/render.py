"""``evoes render``: an offscreen mp4 of the mean policy and K sampled perturbations."""

from evoes.util import validation
from evoes.cli.help import command

DESCRIPTION = """\
One video: the mean policy's episode (each component's centre for a mixture), then K episodes of
perturbations theta + sigma * eps, recorded through Gymnasium's RecordVideo. MuJoCo renders
offscreen with MUJOCO_GL=egl (the default here; MUJOCO_GL=osmesa for software rendering).
Writing mp4 needs moviepy: pip install 'evoes[render]'."""


def add_commands(subparsers) -> None:
    render = command(
        subparsers,
        "render",
        "record a video of the mean policy and K sampled perturbations",
        DESCRIPTION,
        "evoes render runs/cheetah --samples 4 --out cheetah.mp4",
        "MUJOCO_GL=osmesa evoes render runs/ant/checkpoint.evoes --samples 2 --horizon 200 --out ant.mp4",
    )
    render.add_argument(
        "checkpoint", metavar="CHECKPOINT", help="a checkpoint, or a run directory (its checkpoint.evoes)"
    )
    render.add_argument(
        "--samples", type=int, default=4, metavar="K", help="sampled perturbations after the mean (default 4)"
    )
    render.add_argument("--out", required=True, metavar="VIDEO.mp4", help="an .mp4 or a .gif file")
    render.add_argument("--horizon", type=int, metavar="T", help="steps per episode (default: the run's horizon)")
    render.add_argument("--seed", type=int, default=0, help="seeds the perturbations and the episodes (default 0)")
    render.add_argument("--fps", type=int, help="default: the env's render_fps")
    render.add_argument("--size", type=int, nargs=2, metavar=("WIDTH", "HEIGHT"), help="frame size of MuJoCo envs")
    render.set_defaults(run=run)


def run(args) -> int:
    from evoes.cli.config import ConfigError, load_trainer
    from evoes.outputs.video import record

    validation.writable_file("--out", args.out)
    trainer = load_trainer(args.checkpoint, workers=0)
    size = {"width": args.size[0], "height": args.size[1]} if args.size else None
    try:
        episodes = record(
            trainer, args.out, args.samples, horizon=args.horizon, seed=args.seed, fps=args.fps, env_kwargs=size
        )
    except ValueError as error:
        raise ConfigError(f"{args.checkpoint}: {error}") from None
    for episode in episodes:
        print(
            f"  {episode['label']:<24} return {episode['return']:10.4g}  steps {episode['length']:5d}  frames {episode['frames'][0]}-{episode['frames'][1]}"
        )
    print(args.out)
    return 0
