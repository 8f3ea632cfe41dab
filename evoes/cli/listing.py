"""``evoes list``: what names a config can use."""

from evoes.cli.help import command

SECTIONS = ("strategies", "behaviors", "policies", "envs")


def add_commands(subparsers) -> None:
    listing = command(
        subparsers,
        "list",
        "list the registered strategies, behaviours, policies and evoes envs",
        "Third-party packages add their own through the evoes.strategies and evoes.behaviors\n"
        "entry-point groups; they are listed here too.",
        "evoes list",
        "evoes list strategies",
    )
    listing.add_argument("section", nargs="?", choices=SECTIONS, help="only this section")
    listing.set_defaults(run=run)


def entries() -> dict[str, list[tuple[str, str]]]:
    """Section → (name, one-line description)."""
    from evoes.behaviors import BEHAVIORS
    from evoes.cli.config import policy_class, policy_names
    from evoes.envs import PRESETS
    from evoes.strategies import STRATEGIES

    return {
        "strategies": [(name, _first_line(STRATEGIES.get(name))) for name in STRATEGIES.names()],
        "behaviors": [(name, _first_line(BEHAVIORS.get(name))) for name in BEHAVIORS.names()],
        "policies": [(name, _first_line(policy_class(name))) for name in policy_names()],
        "envs": [(env_id, preset.description) for env_id, preset in sorted(PRESETS.items())],
    }


def run(args) -> int:
    for section, items in entries().items():
        if args.section not in (None, section):
            continue
        print(f"{section}:")
        width = max(len(name) for name, _ in items)
        for name, text in items:
            print(f"  {name:<{width}}  {text}")
    return 0


def _first_line(obj, width: int = 100) -> str:
    """The docstring's first sentence, shortened at a word to ``width`` characters."""
    text = " ".join((getattr(obj, "__doc__", None) or "").strip().split("\n\n")[0].split())
    text = text.split(". ")[0].rstrip(".").replace("``", "")
    return text if len(text) <= width else text[:width].rsplit(" ", 1)[0] + " …"
