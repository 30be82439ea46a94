"""The ``jamming`` command line: one subcommand per single task of the workflow.

Each stage module that has a command line lives in ``jamming.commands.<name>`` and
exposes ``register(subparsers)``, which adds its subparser and sets ``func``. This file
only lists them; it holds no science and no argument logic of its own.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from jamming import __version__

# Stage commands, in workflow order. A stage adds its line when its command lands.
COMMAND_MODULES: list[str] = [
    "packings",
    "rigidity",
    "forcevolume",
    "localpressure",
    "angoricity",
    "scaling",
    "figures",
    "workprecision",
    "docs",
    "cluster",
]


class UsageError(ValueError):
    """Bad command-line input; printed without a traceback and exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jamming",
        description=(
            "Force configurational entropy of jammed sphere packings: single tasks of "
            "the workflow (the Snakefile runs them all)."
        ),
    )
    parser.add_argument("--version", action="version", version=f"jamming {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"jamming.commands.{name}").register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        result = args.func(args)
    except (UsageError, ValueError) as exc:
        # Bad input (arguments, config, a foreign file) is reported in one line.
        print(f"jamming {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return int(result or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
