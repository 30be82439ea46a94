"""The `jamming` console script: help, version, and one-line errors for bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from jamming import __version__

JAMMING = Path(sys.executable).parent / "jamming"


def test_version():
    run = subprocess.run([str(JAMMING), "--version"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0
    assert run.stdout.strip() == f"jamming {__version__}"


def test_help_lists_every_stage_command():
    from jamming.cli import build_parser

    commands = build_parser()._subparsers._group_actions[0].choices
    assert {"ladder", "rigidity", "forcevolume", "localpressure", "angoricity", "scaling", "figure"} <= set(commands)
    run = subprocess.run([str(JAMMING), "--help"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0
    for name in commands:
        assert name in run.stdout
        sub = subprocess.run([str(JAMMING), name, "--help"], capture_output=True, text=True, timeout=60)
        assert sub.returncode == 0 and "usage" in sub.stdout


def test_unknown_command_fails():
    run = subprocess.run([str(JAMMING), "no-such-command"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
