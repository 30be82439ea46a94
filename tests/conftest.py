"""Shared pytest fixtures: paths of the repository and its data, the reference packings
(and their SSS bases by dense SVD), and the venv's tools. Test helpers shared by several
test files (``job_stats`` of a Snakemake dry run) live here or in ``jamming.testsystems``
(closed-form systems, also used by benchmarks and the workflow).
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


def job_stats(text: str) -> dict[str, int]:
    """The first 'Job stats' table a Snakemake dry run prints: rule -> job count, and 'total'."""
    table = text.split("Job stats:", 1)[1]
    counts = {}
    for line in table.splitlines()[3:]:
        parts = line.split()
        if len(parts) != 2 or not parts[1].isdigit():
            break
        counts[parts[0]] = int(parts[1])
    return counts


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
def sss_basis(goodrich):
    """``sss_basis(name, i)``: orthonormal SSS basis of a reference packing by dense SVD of
    the rigidity matrix (docs/science.md section 3), with Delta Z and the contact forces."""
    import numpy as np
    import scipy.linalg

    from jamming.packings.contacts import count_contacts

    def basis(name: str, i: int):
        packing = goodrich(name, i)
        pos, diam, box = packing.positions, packing.diameters, packing.box_length
        contacts, stable, count = count_contacts(pos, diam, box)
        n, d = pos.shape
        index = -np.ones(n, dtype=int)
        index[stable] = np.arange(stable.sum())
        R = np.zeros((contacts.n_contacts, d * int(stable.sum())))
        for q, (a, b) in enumerate(contacts.pairs):
            R[q, d * index[b] : d * index[b] + d] += contacts.normals[q]
            R[q, d * index[a] : d * index[a] + d] -= contacts.normals[q]
        F = scipy.linalg.null_space(R.T, rcond=1e-9)
        assert F.shape[1] == count.delta_z + 1
        forces = (2 / contacts.contact_distances) * (
            1 - contacts.distances / contacts.contact_distances
        )
        return F, count.delta_z, forces

    return basis


@pytest.fixture(scope="session")
def snakemake_bin() -> Path:
    return BIN / "snakemake"
