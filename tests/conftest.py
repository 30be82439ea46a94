"""Shared pytest fixtures: paths of the repository, the fixtures, and the venv's tools."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# External reference packings (Goodrich, via jax-md's test data; see its README).
GOODRICH = REPO / "tests" / "fixtures" / "goodrich_packings"
BIN = Path(sys.executable).parent

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def goodrich_dir() -> Path:
    if not GOODRICH.is_dir():
        pytest.skip(f"reference fixtures not found at {GOODRICH}")
    return GOODRICH


@pytest.fixture(scope="session")
def snakemake_bin() -> Path:
    return BIN / "snakemake"
