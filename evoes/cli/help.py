"""Subcommand parsers whose ``--help`` ends with worked examples."""

import argparse


def command(subparsers, name: str, summary: str, description: str, *examples: str) -> argparse.ArgumentParser:
    return subparsers.add_parser(
        name,
        help=summary,
        description=f"{summary}\n\n{description}" if description else summary,
        epilog="examples:\n" + "\n".join(f"  {example}" for example in examples),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
