"""The ``jamming`` command line: one subcommand per single task of the workflow.

Each stage module that has a command line lives in ``jamming.commands.<name>`` and
exposes ``register(subparsers)``, which adds its subparser and sets ``func``. This file
lists them and runs the checks every command gets before its work:

- the outputs a command declares (``set_defaults(outputs=("out",), output_dirs=(...))``,
  argument dests) must be writable (:func:`jamming.io.check_writable`);
- the memory a command declares it needs (``set_defaults(memory="<stage>")``, see
  :mod:`jamming.commands`) must fit in :func:`jamming.memory.memory_limit`;
- bad input ends in one line on stderr and exit status 2, never a traceback: a
  ``ValueError`` (the project's errors: config, arguments, a foreign or corrupt file) and
  the errors a damaged input or a broken machine raise in library code (``OSError``, a
  ``KeyError`` or ``TypeError`` from a file missing or mistyping a field, NumPy's
  ``LinAlgError`` from a degenerate packing). ``JAMMING_TRACEBACK=1`` prints the
  traceback as well, to find where such an error came from.

It holds no science and no argument logic of a stage.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback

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
    "thinning",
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


def _paths(value) -> list:
    if value is None:
        return []
    return list(value) if isinstance(value, (list, tuple)) else [value]


def check_outputs(args) -> None:
    """Every declared output of ``args`` can be written (OutputError naming the option)."""
    from jamming.io import check_writable

    for dests, directory in (
        (getattr(args, "outputs", ()), False),
        (getattr(args, "output_dirs", ()), True),
    ):
        for dest in dests:
            option = "--" + dest.replace("_", "-")
            for path in _paths(getattr(args, dest, None)):
                check_writable(path, directory=directory, what=option)


def check_memory(args) -> None:
    """The declared memory need of ``args`` fits in the memory limit (UsageError with both)."""
    stage = getattr(args, "memory", None)
    if stage is None:
        return
    from jamming.commands import memory_need
    from jamming.memory import format_mb, memory_limit

    need, what = memory_need(stage, args)
    limit, source = memory_limit()
    if need > limit:
        raise UsageError(
            f"{what} needs at least {format_mb(need)} of memory, more than the"
            f" {format_mb(limit)} available ({source}); use smaller values, or a machine with"
            " more memory (JAMMING_MAX_MEMORY_MB sets the limit)"
        )


def _input_error_types() -> tuple[type[BaseException], ...]:
    import numpy as np

    return (OSError, KeyError, TypeError, np.linalg.LinAlgError)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or "(no message)"


def _describe(exc: BaseException) -> str:
    text = _one_line(exc)
    if isinstance(exc, OSError):
        return text
    hint = {
        "KeyError": "an input file lacks a field this stage reads",
        "TypeError": "an input holds a value of the wrong type",
        "LinAlgError": "a degenerate input (e.g. coincident particles)",
    }.get(type(exc).__name__, "")
    return f"{type(exc).__name__}: {text}" + (f" ({hint}?)" if hint else "")


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        check_outputs(args)
        check_memory(args)
        result = args.func(args)
    except (UsageError, ValueError) as exc:
        # Bad input (arguments, config, a foreign file) is reported in one line.
        _maybe_traceback()
        text = _describe(exc) if type(exc).__name__ == "LinAlgError" else _one_line(exc)
        print(f"jamming {args.command}: error: {text}", file=sys.stderr)
        return 2
    except MemoryError:
        _maybe_traceback()
        print(
            f"jamming {args.command}: error: out of memory (use smaller values, or a machine"
            " with more memory)",
            file=sys.stderr,
        )
        return 2
    except _input_error_types() as exc:
        # What a damaged input or the machine raise inside library code: one line too.
        _maybe_traceback()
        print(f"jamming {args.command}: error: {_describe(exc)}", file=sys.stderr)
        return 2
    return int(result or 0)


def _maybe_traceback() -> None:
    if os.environ.get("JAMMING_TRACEBACK", "") not in ("", "0"):
        traceback.print_exc()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
