"""Shared pytest fixtures: paths of the repository and its data, the reference packings,
and the venv's tools. Test helpers shared by several test files live here or in
``jamming.testsystems`` (closed-form systems, also used by benchmarks and the workflow).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# External reference packings (Goodrich, via jax-md's test data; see its README).
GOODRICH = REPO / "data" / "goodrich_packings"
GOODRICH_FILES = (
    "2d_polyuniform_N64_Lp-1.0.nc",
    "2d_polyuniform_N64_Lp-4.0.nc",
    "3d_bi_N128_Lp-1.0.nc",
    "3d_bi_N128_Lp-4.0.nc",
)
# Data made by this project for the tests only (see tests/data/README.md).
TEST_DATA = REPO / "tests" / "data"
BIN = Path(sys.executable).parent

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def test_data() -> Path:
    return TEST_DATA


@pytest.fixture(scope="session")
def goodrich_dir() -> Path:
    if not GOODRICH.is_dir():
        pytest.skip(f"reference packings not found at {GOODRICH}")
    return GOODRICH


@pytest.fixture(scope="session")
def goodrich(goodrich_dir):
    """``goodrich(name, i)``: packing i of a reference file (a jamming.io.GoodrichPacking)."""
    from jamming.io import load_goodrich

    def load(name: str, index: int):
        return load_goodrich(goodrich_dir / name, index)

    return load


@pytest.fixture(scope="session")
def packing(goodrich):
    """``packing(name, i)``: (positions, diameters, box_length) of a reference packing."""

    def load(name: str, index: int):
        p = goodrich(name, index)
        return p.positions, p.diameters, p.box_length

    return load


@pytest.fixture(scope="session")
def snakemake_bin() -> Path:
    return BIN / "snakemake"
