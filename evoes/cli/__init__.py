"""evoes: train Evolvability ES from a YAML config, resume, plot, render, export, list.

evoes train configs/cheetah.yaml --set generations=10 --out runs/cheetah
evoes resume runs/cheetah --generations 10
evoes plot runs/cheetah
evoes render runs/cheetah --samples 4 --out cheetah.mp4
evoes export runs/cheetah --out cheetah.npz
evoes list
"""

import argparse
import sys

from evoes.cli import export, listing, plot, render, train
from evoes.cli.config import ConfigError
from evoes.util.errors import EvaluationError

COMMANDS = (train, listing, plot, render, export)


def parser() -> argparse.ArgumentParser:
    main = argparse.ArgumentParser(
        prog="evoes", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    main.add_argument("--version", action="version", version=f"evoes {_version()}")
    commands = main.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in COMMANDS:
        module.add_commands(commands)
    return main


def main(argv=None) -> int:
    """Run the command; a user's error (a bad config, file or argument: what evoes refuses with a
    ``ValueError``, ``TypeError`` or ``OSError``) is one line on stderr, never a traceback."""
    args = parser().parse_args(argv)
    try:
        return args.run(args) or 0
    except (ConfigError, ValueError, TypeError, OSError) as error:
        print(f"evoes {args.command}: error: {one_line(error)}", file=sys.stderr)
        return 2
    except EvaluationError as error:
        print(f"evoes {args.command}: the run stopped: {error}\n(the last checkpoint is as it was)", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(
            f"evoes {args.command}: interrupted; the last checkpoint is kept (`evoes resume RUN_DIR` goes on from it)",
            file=sys.stderr,
        )
        return 130


#: The longest error line a command prints: messages quote user data short (``validation.quoted``),
#: and a message from elsewhere (a library's, quoting a whole value) is cut to this.
MESSAGE_LIMIT = 1000


def one_line(error: BaseException) -> str:
    """The message of ``error`` on one line (an ``OSError`` as its reason and file name), at most
    ``MESSAGE_LIMIT`` characters."""
    if isinstance(error, OSError) and error.strerror and not isinstance(error, FileNotFoundError):
        message = f"{error.filename}: {error.strerror}" if error.filename else error.strerror
    else:
        message = str(error) or type(error).__name__
    if len(message) > MESSAGE_LIMIT:
        message = f"{message[: MESSAGE_LIMIT - 250]} ... {message[-150:]} ({len(message):,} characters in all)"
    return " ".join(message.split())


def _version() -> str:
    import evoes

    return evoes.__version__


__all__ = ["main", "parser", "ConfigError"]
