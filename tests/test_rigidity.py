"""Rigidity matrix, counting and states of self stress (jamming.rigidity).

Closed forms on hand-built frameworks (triangle, triangle with a centre disc, hypercubic
lattices with PBC, fcc), invariance under relabelling, the checks of SCIENCE.md section 3
on Goodrich's jammed packings (an independent source), dense SVD against the sparse
route, the rigidity_series file round trip and resume, and the failure modes.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest

from jamming.io import load_goodrich
from jamming import rigidity as rg
from jamming.packings.contacts import count_contacts, find_contacts, shrink_to_delta_z
from jamming.io import FileFormatError, hdf5_atomic, provenance

GOODRICH_FILES = [
    "2d_polyuniform_N64_Lp-1.0.nc",
    "2d_polyuniform_N64_Lp-4.0.nc",
    "3d_bi_N128_Lp-1.0.nc",
    "3d_bi_N128_Lp-4.0.nc",
]


def goodrich(goodrich_dir, name, index):
    """(positions, diameters, box_length) of one Goodrich packing (README of the fixtures)."""
    packing = load_goodrich(goodrich_dir / name, index)
    return packing.positions, packing.diameters, packing.box_length


def dense_left_kernel(R):
    """Independent reference: scipy's null_space of R^T."""
    import scipy.linalg

    return scipy.linalg.null_space(R.toarray().T)


def hypercubic(n, d, spacing=1.0, diameter=1.02):
    positions = np.array(list(itertools.product(range(n), repeat=d)), dtype=float) * spacing
    return positions, np.full(len(positions), diameter), n * spacing


def fcc(n, diameter_factor=1.01):
    """fcc crystal of n^3 cubic cells (4 n^3 particles), nearest-neighbour distance 1."""
    a = math.sqrt(2.0)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    cells = np.array(list(itertools.product(range(n), repeat=3)), dtype=float)
    positions = ((cells[:, None, :] + basis[None]) * a).reshape(-1, 3)
    return positions, np.full(len(positions), diameter_factor), n * a


# --------------------------------------------------------------------------- hand-built frameworks


def test_rigidity_matrix_rows_follow_the_sign_convention():
    # Two discs in 2D, i = 0 at the origin, j = 1 along x: row = [-n, +n] with n = e_x.
    pairs = np.array([[0, 1]])
    normals = np.array([[1.0, 0.0]])
    R = rg.rigidity_matrix(pairs, normals, np.array([True, True])).toarray()
    np.testing.assert_array_equal(R, [[-1.0, 0.0, 1.0, 0.0]])
    # A rattler (particle 1) has no columns: particle 2 takes columns 2, 3.
    R = rg.rigidity_matrix(np.array([[0, 2]]), normals, np.array([True, False, True])).toarray()
    np.testing.assert_array_equal(R, [[-1.0, 0.0, 1.0, 0.0]])


def test_bare_triangle_has_no_self_stress_and_one_rotation():
    # Three discs pressed together pairwise: two non-parallel forces cannot balance at a
    # vertex, so ker(R^T) = 0; rank 3 = 2 N - 3 (two translations and one rotation).
    angles = np.array([90.0, 210.0, 330.0]) * np.pi / 180
    x = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    pairs = np.array([[0, 1], [0, 2], [1, 2]])
    sep = x[pairs[:, 1]] - x[pairs[:, 0]]
    normals = sep / np.linalg.norm(sep, axis=1)[:, None]
    result = rg.analyze_network(pairs, normals, np.ones(3, bool), method="dense")
    assert result.rank == 3
    assert result.n_sss == 0 and result.sss.shape == (3, 0)
    # In the periodic counting a free triangle is floppy (its rotation), and says so.
    assert "floppy" in result.flag and not result.counting_ok


@pytest.mark.parametrize("method", ["dense", "sparse"])
def test_triangle_with_centre_disc_has_the_known_self_stress(method):
    # Equilateral triangle + centre: 6 bonds, rank 2*4 - 3 = 5, one SSS with
    # spoke force = -sqrt(3) x side force (balance at an outer vertex).
    angles = np.array([90.0, 210.0, 330.0]) * np.pi / 180
    x = np.vstack([np.stack([np.cos(angles), np.sin(angles)], axis=1), [0.0, 0.0]])
    pairs = np.array([[0, 1], [0, 2], [1, 2], [0, 3], [1, 3], [2, 3]])
    sep = x[pairs[:, 1]] - x[pairs[:, 0]]
    normals = sep / np.linalg.norm(sep, axis=1)[:, None]
    R = rg.rigidity_matrix(pairs, normals, np.ones(4, bool))
    expected = np.array([1, 1, 1, -math.sqrt(3), -math.sqrt(3), -math.sqrt(3)])
    expected /= np.linalg.norm(expected)
    np.testing.assert_allclose(R.T @ expected, 0, atol=1e-15)
    result = rg.analyze_network(pairs, normals, np.ones(4, bool), method="dense")
    assert result.rank == 5 and result.n_sss == 1
    assert rg.span_distance(result.sss, expected[:, None]) < 1e-14
    if method == "sparse":
        # Pinning only translations, the sparse route sees the rotation as a floppy mode
        # and refuses a basis rather than returning a wrong one.
        sparse = rg.analyze_network(pairs, normals, np.ones(4, bool), method="sparse")
        assert sparse.sss is None and sparse.rank == 5 and "floppy" in sparse.flag


@pytest.mark.parametrize("d, n", [(2, 5), (3, 3)])
def test_hypercubic_lattice_with_pbc_has_one_self_stress_per_lattice_line(d, n):
    # Only the bonds along a line balance each other, so ker(R^T) is spanned by the
    # d n^(d-1) indicator vectors of the lattice lines; rank = d N - d n^(d-1), i.e.
    # d n^(d-1) - d floppy modes beyond the translations.
    positions, diameters, box = hypercubic(n, d)
    result = rg.analyze(positions, diameters, box, method="dense")
    N = n**d
    assert result.n_stable == N and result.n_contacts == d * N
    assert result.delta_z == d * N - (d * (N - 1) + 1) == d - 1
    assert result.rank == d * N - d * n ** (d - 1)
    assert "floppy" in result.flag and f"{d * n ** (d - 1) - d} floppy" in result.flag
    lines = {}
    for q, (i, j) in enumerate(result.contacts):
        axis = int(np.argmax(np.abs(result.normals[q])))
        key = (axis, tuple(np.delete(positions[i], axis)))
        lines.setdefault(key, []).append(q)
    assert len(lines) == d * n ** (d - 1)
    expected = np.zeros((result.n_contacts, len(lines)))
    for column, members in enumerate(lines.values()):
        expected[members, column] = 1 / math.sqrt(len(members))
    assert rg.span_distance(result.sss, expected) < 1e-13
    # Equal overlaps give equal forces, which lie in that span.
    assert result.checks["span_error"] < 1e-14
    np.testing.assert_allclose(result.forces, result.forces[0], rtol=1e-12)
    # The sparse route counts the same floppy modes (K is singular: shifted factor) and
    # gives no basis for a floppy network; with too few computed values it says "at least".
    sparse = rg.analyze(positions, diameters, box, method="sparse", n_singular=d * n ** (d - 1))
    assert sparse.rank == result.rank and sparse.sss is None
    assert f"{d * n ** (d - 1) - d} floppy" in sparse.flag
    few = rg.analyze(positions, diameters, box, method="sparse", n_singular=1)
    assert "at least" in few.flag


@pytest.mark.parametrize("method", ["dense", "sparse"])
def test_fcc_crystal_counting_holds_with_delta_z_3N_plus_2(method):
    positions, diameters, box = fcc(3)
    result = rg.analyze(positions, diameters, box, method=method)
    N = len(positions)
    assert result.n_stable == N and result.n_contacts == 6 * N
    assert result.delta_z == 6 * N - (3 * (N - 1) + 1) == 3 * N + 2
    assert result.counting_ok and result.flag == ""
    assert result.rank == 3 * (N - 1)
    assert result.sss.shape == (6 * N, 3 * N + 3)
    # The uniform stress (equal force on every bond) is a state of self stress.
    uniform = np.full(6 * N, 1 / math.sqrt(6 * N))
    assert np.linalg.norm(uniform - result.sss @ (result.sss.T @ uniform)) < 1e-13
    assert result.checks["sss_residual"] < 1e-12
    assert result.checks["orthonormality_error"] < 1e-12


def test_dilute_gas_is_flagged_not_jammed():
    rng = np.random.default_rng(3)
    positions = rng.uniform(0, 20, (30, 2))
    result = rg.analyze(positions, np.full(30, 0.1), 20.0)
    assert result.n_stable == 0 and result.sss is None
    assert "not jammed" in result.flag


# --------------------------------------------------------------------------- real packings


@pytest.mark.parametrize("name", GOODRICH_FILES)
def test_checks_hold_on_goodrich_packings(goodrich_dir, name):
    for index in range(10):
        positions, diameters, box = goodrich(goodrich_dir, name, index)
        result = rg.analyze(positions, diameters, box)
        kept, stable, count = count_contacts(positions, diameters, box)
        assert result.flag == "", (index, result.flag)
        assert result.counting_ok
        assert result.n_stable == count.n_stable and result.delta_z == count.delta_z >= 0
        assert result.rank == result.d * (result.n_stable - 1)
        assert result.n_sss == result.delta_z + 1 == result.sss.shape[1]
        if index < 3:  # independent reference for the kernel dimension and the span
            reference = dense_left_kernel(result.rigidity_matrix)
            assert reference.shape == result.sss.shape
            assert rg.span_distance(result.sss, reference) < 1e-12
        c = result.checks
        assert c["sss_residual"] <= 1e-10
        assert c["orthonormality_error"] <= 1e-12
        assert c["min_force"] > 0 and np.all(result.forces > 0)
        # Goodrich's minimiser leaves |R^T f*|/|f*| ~ 1e-10..1e-13; f* lies in span(F)
        # to the same order divided by sigma_min.
        assert c["force_balance"] < 1e-9
        assert c["span_error"] < 1e-7
        assert result.sss_gap > 1e10
        # f* = (2/s)(1 - r/s), recomputed here from the contacts module.
        np.testing.assert_allclose(
            result.forces, 2 / kept.contact_distances * (1 - kept.distances / kept.contact_distances)
        )


def test_goodrich_delta_z_matches_the_file_pressure_order(goodrich_dir):
    # Sanity of the data and of the counting: p = 1e-1 packings carry far more excess
    # contacts than p = 1e-4 ones (Delta Z ~ N sqrt(P)).
    high = rg.analyze(*goodrich(goodrich_dir, "3d_bi_N128_Lp-1.0.nc", 0), basis=False)
    low = rg.analyze(*goodrich(goodrich_dir, "3d_bi_N128_Lp-4.0.nc", 0), basis=False)
    assert high.sss is None and low.sss is None
    assert high.delta_z > 20 * low.delta_z > 0


def test_span_is_invariant_under_relabelling_particles(goodrich_dir):
    positions, diameters, box = goodrich(goodrich_dir, "3d_bi_N128_Lp-4.0.nc", 4)
    base = rg.analyze(positions, diameters, box, method="dense")
    perm = np.random.default_rng(11).permutation(len(positions))  # new index a <- old perm[a]
    moved = rg.analyze(positions[perm] + 0.37 * box, diameters[perm], box, method="sparse")
    assert moved.n_contacts == base.n_contacts and moved.delta_z == base.delta_z
    inverse = np.argsort(perm)  # old index -> new index
    where = {tuple(p): q for q, p in enumerate(moved.contacts)}
    order = [where[tuple(sorted((inverse[i], inverse[j])))] for i, j in base.contacts]
    # Shifting by 0.37 L changes r_ij in the last bits, and 1 - r/s ~ 1e-5 amplifies it.
    np.testing.assert_allclose(moved.forces[order], base.forces, rtol=1e-7)
    assert rg.span_distance(moved.sss[order], base.sss) < 1e-12
    np.testing.assert_allclose(moved.singular_values, base.singular_values, rtol=1e-10)


@pytest.mark.parametrize(
    "name, index",
    [("2d_polyuniform_N64_Lp-4.0.nc", 8), ("3d_bi_N128_Lp-1.0.nc", 0), ("3d_bi_N128_Lp-4.0.nc", 4)],
)
def test_sparse_matches_dense(goodrich_dir, name, index):
    packing = goodrich(goodrich_dir, name, index)
    dense = rg.analyze(*packing, method="dense", n_singular=4)
    sparse = rg.analyze(*packing, method="sparse", n_singular=4)
    assert sparse.method == "sparse" and dense.method == "dense"
    assert sparse.rank == dense.rank and sparse.sss.shape == dense.sss.shape
    assert rg.span_distance(sparse.sss, dense.sss) < 1e-12
    np.testing.assert_allclose(sparse.singular_values, dense.singular_values, rtol=1e-9)
    assert sparse.flag == dense.flag == ""
    # The margin columns of the random block project to round-off: dimension verified.
    assert sparse.checks["kernel_margin_ratio"] < 1e-12


def test_shrink_to_delta_z_hits_the_target_or_says_why(goodrich_dir):
    positions, diameters, box = goodrich(goodrich_dir, "3d_bi_N128_Lp-1.0.nc", 2)
    full = count_contacts(positions, diameters, box)[2].delta_z
    for target in (full, 40, 6):
        small = shrink_to_delta_z(positions, diameters, box, target)
        ratio = small / diameters
        assert np.ptp(ratio) < 1e-15 and ratio[0] <= 1.0
        assert count_contacts(positions, small, box)[2].delta_z == target
    with pytest.raises(ValueError, match=rf"target Delta Z = {full + 1} must be in \[0, {full}\]"):
        shrink_to_delta_z(positions, diameters, box, full + 1)
    with pytest.raises(ValueError, match="must be in"):
        shrink_to_delta_z(positions, diameters, box, -1)
    with pytest.raises(ValueError, match="not reached by shrinking"):  # the bracket is too narrow
        shrink_to_delta_z(positions, diameters, box, 0, lowest=0.9999999)


def test_sparse_matches_dense_on_a_pruned_near_isostatic_network(goodrich_dir):
    # Drop the weakest contacts of a p = 1e-1 packing down to Delta Z = 6 (a jammed-like
    # network, not force balanced): the sparse basis must still be ker(R^T).
    positions, diameters, box = goodrich(goodrich_dir, "3d_bi_N128_Lp-1.0.nc", 2)
    small = shrink_to_delta_z(positions, diameters, box, 6)
    dense = rg.analyze(positions, small, box, method="dense")
    sparse = rg.analyze(positions, small, box, method="sparse")
    assert dense.delta_z == sparse.delta_z == 6
    assert dense.counting_ok and sparse.counting_ok
    assert rg.span_distance(sparse.sss, dense.sss) < 1e-12
    assert sparse.checks["sss_residual"] < 1e-13
    # Forces are no longer balanced once contacts are dropped: flagged with the reason.
    assert "out of balance" in sparse.flag and "not in span" in sparse.flag


def test_max_basis_delta_z_skips_the_basis(goodrich_dir):
    packing = goodrich(goodrich_dir, "3d_bi_N128_Lp-4.0.nc", 0)
    full = rg.analyze(*packing)
    capped = rg.analyze(*packing, max_basis_delta_z=full.delta_z - 1)
    assert capped.sss is None and np.isnan(capped.sss_gap)
    assert capped.rank == full.rank and capped.flag == ""
    assert rg.analyze(*packing, max_basis_delta_z=full.delta_z).sss is not None


def test_missed_contact_is_flagged(goodrich_dir):
    # A 2D isostatic packing (Delta Z = 0) has one SSS whose support is every contact.
    # Dropping one contact removes that SSS but no rigidity (rank unchanged, Delta Z = -1,
    # no pressure could be carried); dropping a second one opens a floppy mode.
    positions, diameters, box = goodrich(goodrich_dir, "2d_polyuniform_N64_Lp-4.0.nc", 0)
    result = rg.analyze(positions, diameters, box)
    assert result.delta_z == 0 and result.flag == ""
    degree = np.bincount(result.contacts.ravel(), minlength=len(positions))
    removable = [q for q, (i, j) in enumerate(result.contacts) if degree[i] > 3 and degree[j] > 3]
    assert len(removable) >= 2
    for method in ("dense", "sparse"):
        for n_missed in (1, 2):
            keep = np.ones(result.n_contacts, bool)
            keep[removable[:n_missed]] = False
            broken = rg.analyze_network(
                result.contacts[keep], result.normals[keep], result.stable,
                forces=result.forces[keep], method=method,
            )
            assert broken.delta_z == -n_missed
            assert broken.rank == result.rank - (n_missed - 1)
            assert broken.n_sss == 0 and not broken.counting_ok
            assert f"Delta Z = -{n_missed} < 0" in broken.flag
            assert ("1 floppy mode" in broken.flag) == (n_missed == 2)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="positions"):
        rg.analyze(np.zeros(5), np.ones(5), 10.0)
    with pytest.raises(ValueError, match="method"):
        rg.analyze(*hypercubic(4, 2), method="qr")
    with pytest.raises(ValueError, match="n_singular"):
        rg.analyze(*hypercubic(4, 2), n_singular=0)
    with pytest.raises(ValueError, match="stable particles only"):
        rg.rigidity_matrix(np.array([[0, 1]]), np.array([[1.0, 0.0]]), np.array([True, False]))


# --------------------------------------------------------------------------- series files


class FakeSeries:
    """The part of jamming.packings.ladder.PackingSeries that the rigidity stage uses (CONTRACTS.md)."""

    def __init__(self, packings, P):
        self._packings = packings
        self.table = pd.DataFrame({"k": np.arange(len(packings)) - 1, "P": P})
        self.attrs = {"d": 3, "N": 128, "seed": 0, "convention": "paper", "complete": True}

    def packing(self, k):
        return self._packings[int(k) + 1]


def fake_series(goodrich_dir):
    packs = [goodrich(goodrich_dir, "3d_bi_N128_Lp-4.0.nc", i) for i in (0, 4)]
    packs.append(goodrich(goodrich_dir, "3d_bi_N128_Lp-1.0.nc", 0))
    return FakeSeries(packs, [1e-4, 1.1e-4, 1e-1])


def test_series_file_round_trip(goodrich_dir, tmp_path):
    series = fake_series(goodrich_dir)
    out = tmp_path / "rigidity" / "seed0.h5"
    record = provenance("abc123", 0)
    rg.analyze_series(series, out, record, sss_max_delta_z=10)
    loaded = rg.load_rigidity(out)
    assert list(loaded.table["k"]) == [-1, 0, 1]  # sorted by P
    assert loaded.attrs["provenance_config_hash"] == "abc123" and loaded.attrs["d"] == 3
    for k in (-1, 0, 1):
        packing = series.packing(k)
        direct = rg.analyze(*packing, max_basis_delta_z=10, seed=k & 0x7FFFFFFF)
        step = loaded.step(k)
        assert step["delta_z"] == direct.delta_z and step["rank"] == direct.rank
        np.testing.assert_array_equal(step["stable"], direct.stable)
        np.testing.assert_array_equal(step["contacts"], direct.contacts)
        np.testing.assert_array_equal(step["forces"], direct.forces)
        np.testing.assert_array_equal(step["singular_values"], direct.singular_values)
        row = loaded.table[loaded.table["k"] == k].iloc[0]
        assert row["delta_z"] == direct.delta_z and row["flag"] == "" and row["dz"] == direct.dz
        if direct.delta_z <= 10:
            np.testing.assert_array_equal(loaded.sss(k), direct.sss)
            assert row["has_sss"] and row["sss_gap"] > 1e10
        else:
            assert loaded.sss(k) is None and step["sss"] is None and not row["has_sss"]
    assert not out.with_name(out.name + ".partial").exists()


def test_series_resumes_from_a_partial_file(goodrich_dir, tmp_path, monkeypatch):
    series = fake_series(goodrich_dir)
    out = tmp_path / "seed0.h5"
    calls = []
    real = rg.analyze

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt("killed")
        return real(*args, **kwargs)

    monkeypatch.setattr(rg, "analyze", failing)
    with pytest.raises(KeyboardInterrupt):
        rg.analyze_series(series, out, provenance(None, 0), sss_max_delta_z=10)
    assert not out.exists() and out.with_name(out.name + ".partial").exists()
    calls.clear()
    monkeypatch.setattr(rg, "analyze", lambda *a, **kw: (calls.append(1), real(*a, **kw))[1])
    rg.analyze_series(series, out, provenance(None, 0), sss_max_delta_z=10)
    assert len(calls) == 2  # the first step came from the partial file
    assert len(rg.load_rigidity(out).table) == 3
    # A partial file made with other settings is not reused.
    with pytest.raises(KeyboardInterrupt):
        calls.clear()
        monkeypatch.setattr(rg, "analyze", failing)
        rg.analyze_series(series, out, provenance(None, 0), sss_max_delta_z=10)
    calls.clear()
    monkeypatch.setattr(rg, "analyze", lambda *a, **kw: (calls.append(1), real(*a, **kw))[1])
    rg.analyze_series(series, out, provenance(None, 0), sss_max_delta_z=3)
    assert len(calls) == 3
    assert not rg.load_rigidity(out).table["has_sss"].iloc[-1]


def test_loader_refuses_foreign_files(tmp_path):
    path = tmp_path / "other.h5"
    with hdf5_atomic(path, "packing_series", provenance(None, 0)) as f:
        f.create_group("steps")
    with pytest.raises(FileFormatError, match="rigidity_series"):
        rg.load_rigidity(path)
    with pytest.raises(FileFormatError, match="no such file"):
        rg.load_rigidity(tmp_path / "missing.h5")


# --------------------------------------------------------------------------- real ladder


@pytest.fixture(scope="module")
def ladder_file(tmp_path_factory):
    ladder = pytest.importorskip("jamming.packings.ladder")
    out = tmp_path_factory.mktemp("packings") / "seed0.h5"
    settings = ladder.LadderSettings(d=3, N=32, seed=0, P_start=1e-2, P_max=3e-2, n_per_decade=5)
    ladder.run_ladder(settings, out, log=lambda line: None)
    return out


def test_cli_on_a_short_real_ladder(ladder_file, tmp_path):
    import subprocess
    import sys

    from jamming.packings.ladder import load_series

    out = tmp_path / "rigidity.h5"
    run = subprocess.run(
        [sys.executable, "-m", "jamming.cli", "rigidity", str(ladder_file), str(out),
         "--sss-max-delta-z", "6", "--config-hash", "cafe", "--seed", "0"],
        capture_output=True, text=True, timeout=300,
    )
    assert run.returncode == 0, run.stderr
    packings = load_series(ladder_file)
    result = rg.load_rigidity(out)
    assert result.attrs["provenance_config_hash"] == "cafe" and result.attrs["provenance_seed"] == "0"
    assert result.attrs["sss_max_delta_z"] == 6 and result.attrs["N"] == 32
    t, p = result.table, packings.table
    assert list(t["k"]) == list(p["k"]) and len(t) >= 5
    # The same contacts and rattlers as the ladder, and every check holds.
    np.testing.assert_array_equal(t["delta_z"], p["delta_z"])
    np.testing.assert_array_equal(t["n_stable"], p["n_stable"])
    np.testing.assert_array_equal(t["n_contacts"], p["n_contacts"])
    assert (t["flag"] == "").all(), list(t["flag"])
    assert (t["rank"] == 3 * (t["n_stable"] - 1)).all()
    # Extended-precision positions: |R^T f*|/|f*| at the ladder's residual (max net
    # force / mean contact force <= 1e-10, so the 2-norm ratio stays below ~1e-9).
    assert (t["force_balance"] < 1e-9).all()
    np.testing.assert_array_equal(t["has_sss"], t["delta_z"] <= 6)
    assert (t["span_error"][t["has_sss"]] < 1e-8).all()
    assert t["span_error"][~t["has_sss"]].isna().all()
    for k, dz in zip(t["k"], t["delta_z"]):
        F = result.sss(k)
        if dz <= 6:
            assert F.shape == (result.step(k)["n_contacts"], dz + 1)
        else:
            assert F is None
    bad = subprocess.run(
        [sys.executable, "-m", "jamming.cli", "rigidity", str(ladder_file), str(tmp_path / "x.h5"),
         "--sss-max-delta-z", "-1"],
        capture_output=True, text=True, timeout=120,
    )
    assert bad.returncode == 2 and "sss-max-delta-z" in bad.stderr


def test_extended_positions_give_the_forces_of_the_minimised_packing(ladder_file):
    from jamming.packings.ladder import load_series

    series = load_series(ladder_file)
    k = int(series.table["k"].iloc[0])
    plain = rg.analyze(*series.packing(k))
    extended = rg.analyze(*series.packing_extended(k))
    np.testing.assert_array_equal(plain.contacts, extended.contacts)
    np.testing.assert_allclose(plain.forces, extended.forces, rtol=1e-8)
    assert extended.checks["force_balance"] <= plain.checks["force_balance"] * 1.5
