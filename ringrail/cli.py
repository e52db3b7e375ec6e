"""The ``ringrail`` command.

Each subsystem contributes its subcommands through a ``register(subparsers)`` function
in its own commands module, so that this file stays a thin dispatcher and heavy imports
(MuJoCo, scikit-learn, matplotlib) happen only when a command runs.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ringrail import __version__
from ringrail.errors import RingRailError

# Modules providing ``register(subparsers)``; each adds its commands with
# ``parser.set_defaults(func=handler)`` where ``handler(args) -> int``.
COMMAND_MODULES = (
    "ringrail.envs.commands",  # render
    "ringrail.demos.commands",  # collect, info
    "ringrail.eval.commands",  # evaluate, sweep
    "ringrail.eval.study2d_commands",  # study2d
    "ringrail.geometry.commands",  # rails
)


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser with every available subcommand."""
    parser = argparse.ArgumentParser(
        prog="ringrail",
        description="Ring-and-rail testbed for learning from imperfect demonstrations.",
    )
    parser.add_argument("--version", action="version", version=f"ringrail {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (RingRailError, ValueError, FileNotFoundError) as exc:
        print(f"ringrail {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
