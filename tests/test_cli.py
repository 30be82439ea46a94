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
    from jamming.cli import COMMAND_MODULES

    run = subprocess.run([str(JAMMING), "--help"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0
    for name in COMMAND_MODULES:
        assert name in run.stdout


def test_unknown_command_fails():
    run = subprocess.run([str(JAMMING), "no-such-command"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
