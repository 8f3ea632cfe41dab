"""``evoes export``: a checkpoint's mean policy as a numpy-only ``.npz`` (see ``evoes.load_policy``)."""

from evoes.util import validation
from evoes.cli.help import command

DESCRIPTION = """\
The file holds the layers, the observation statistics and the action bounds, and no pickle;
evoes.load_policy(path) returns a callable observation -> action for a plain Gymnasium loop:

  policy = evoes.load_policy("policy.npz")
  env = evoes.envs.make_env(policy.env_id, **policy.env_kwargs)
  obs, _ = env.reset(seed=0)
  obs, reward, terminated, truncated, info = env.step(policy(obs))"""


def add_commands(subparsers) -> None:
    export = command(
        subparsers,
        "export",
        "export the mean policy of a checkpoint for numpy-only use",
        DESCRIPTION,
        "evoes export runs/cheetah --out cheetah.npz",
        "evoes export runs/gmm/checkpoint.evoes --component 1 --out right.npz",
    )
    export.add_argument(
        "checkpoint", metavar="CHECKPOINT", help="a checkpoint, or a run directory (its checkpoint.evoes)"
    )
    export.add_argument("--out", required=True, metavar="POLICY.npz")
    export.add_argument("--component", type=int, metavar="K", help="a mixture's component (required for mixtures)")
    export.set_defaults(run=run)


def run(args) -> int:
    from evoes.cli.config import ConfigError, load_trainer
    from evoes.outputs.export import export_policy

    validation.writable_file("--out", args.out)
    trainer = load_trainer(args.checkpoint, workers=0)
    try:
        path = export_policy(trainer, args.out, component=args.component)
    except (TypeError, ValueError) as error:
        raise ConfigError(f"{args.checkpoint}: {error}") from None
    print(f"{path}: {trainer.policy.describe()}, generation {trainer.generation} of {trainer.env_id}")
    return 0
