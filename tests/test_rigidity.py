"""Rigidity matrix, counting and states of self stress of one packing (jamming.rigidity).

Closed forms on hand-built frameworks (triangle, triangle with a centre disc, hypercubic
lattices with PBC, fcc), the rattler rule and delta z = 2 Delta Z / N, invariance under
relabelling, the checks of docs/science.md section 3 on Goodrich's jammed packings (an
independent source), dense SVD against the sparse route, and the failure modes. The
series file, its resume and the command are in tests/test_rigidity_series.py.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from conftest import GOODRICH_FILES

from jamming import rigidity as rg
from jamming.packings.contacts import count_contacts, find_contacts, shrink_to_delta_z, stable_mask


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
    for q, (i, _j) in enumerate(result.contacts):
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


# --------------------------------------------------------------------------- rattlers and dz


def test_rattler_rule_removes_a_particle_with_exactly_d_contacts():
    # d = 2: K4 (every degree 3 = d + 1) is stable; particle 4 has exactly d = 2 contacts
    # and goes; particle 5 has d + 1 = 3 and stays; particle 7 has 2 and goes, and then
    # particle 6 (3 contacts, one of them with 7) has 2 and goes too (the rule is iterated).
    k4 = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    pairs = np.array(k4 + [(0, 4), (1, 4), (0, 5), (1, 5), (2, 5), (2, 6), (3, 6), (6, 7), (0, 7)])
    stable = stable_mask(8, 2, pairs)
    np.testing.assert_array_equal(stable, [True, True, True, True, False, True, False, False])
    # d = 3: exactly 3 contacts is a rattler, 4 is not (K5 has degree 4 = d + 1).
    k5 = [(i, j) for i in range(5) for j in range(i + 1, 5)]
    stable = stable_mask(
        7, 3, np.array(k5 + [(0, 5), (1, 5), (2, 5), (0, 6), (1, 6), (2, 6), (3, 6)])
    )
    np.testing.assert_array_equal(stable, [True] * 5 + [False, True])


@pytest.mark.parametrize(
    "corner, diameter, n_touching, is_stable",
    [
        ((0.5, 0.2), 0.2, 2, False),  # touches the two sites below it: exactly d contacts
        ((0.3, 0.3), 0.7, 3, True),  # touches three sites of its cell: d + 1 contacts
    ],
)
def test_count_contacts_drops_a_disc_with_exactly_d_contacts(
    corner, diameter, n_touching, is_stable
):
    # A square lattice (4 contacts per site) with one extra disc inside a cell.
    positions, diameters, box = hypercubic(5, 2)
    positions = np.vstack([positions, corner])
    diameters = np.append(diameters, diameter)
    contacts, stable, count = count_contacts(positions, diameters, box)
    assert (
        np.sum(np.any(find_contacts(positions, diameters, box).pairs == 25, axis=1)) == n_touching
    )
    assert np.sum(np.any(contacts.pairs == 25, axis=1)) == (n_touching if is_stable else 0)
    assert bool(stable[25]) is is_stable and stable[:25].all()
    assert count.n_stable == 25 + is_stable
    assert count.n_contacts == 2 * 25 + (n_touching if is_stable else 0)
    result = rg.analyze(positions, diameters, box, basis=False)
    assert result.n_stable == count.n_stable and result.delta_z == count.delta_z


def test_dz_is_two_delta_z_over_all_particles_rattlers_included(packing):
    # delta z = 2 Delta Z / N with N = every particle (the paper's definition), not N_stable.
    positions, diameters, box = packing("3d_bi_N128_Lp-4.0.nc", 1)
    result = rg.analyze(positions, diameters, box, basis=False)
    _, stable, count = count_contacts(positions, diameters, box)
    n = len(positions)
    assert count.n_stable == result.n_stable < n  # this packing has rattlers
    assert result.delta_z == count.delta_z > 0
    assert result.dz == 2 * count.delta_z / n
    assert result.dz != 2 * count.delta_z / count.n_stable


# --------------------------------------------------------------------------- real packings


@pytest.mark.parametrize("name", GOODRICH_FILES)
def test_checks_hold_on_goodrich_packings(packing, name):
    for index in range(10):
        positions, diameters, box = packing(name, index)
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
            result.forces,
            2 / kept.contact_distances * (1 - kept.distances / kept.contact_distances),
        )


def test_goodrich_delta_z_matches_the_file_pressure_order(packing):
    # Sanity of the data and of the counting: p = 1e-1 packings carry far more excess
    # contacts than p = 1e-4 ones (Delta Z ~ N sqrt(P)).
    high = rg.analyze(*packing("3d_bi_N128_Lp-1.0.nc", 0), basis=False)
    low = rg.analyze(*packing("3d_bi_N128_Lp-4.0.nc", 0), basis=False)
    assert high.sss is None and low.sss is None
    assert high.delta_z > 20 * low.delta_z > 0


def test_span_is_invariant_under_relabelling_particles(packing):
    positions, diameters, box = packing("3d_bi_N128_Lp-4.0.nc", 4)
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
def test_sparse_matches_dense(packing, name, index):
    packing = packing(name, index)
    dense = rg.analyze(*packing, method="dense", n_singular=4)
    sparse = rg.analyze(*packing, method="sparse", n_singular=4)
    assert sparse.method == "sparse" and dense.method == "dense"
    assert sparse.rank == dense.rank and sparse.sss.shape == dense.sss.shape
    assert rg.span_distance(sparse.sss, dense.sss) < 1e-12
    np.testing.assert_allclose(sparse.singular_values, dense.singular_values, rtol=1e-9)
    assert sparse.flag == dense.flag == ""
    # The margin columns of the random block project to round-off: dimension verified.
    assert sparse.checks["kernel_margin_ratio"] < 1e-12


def test_shrink_to_delta_z_hits_the_target_or_says_why(packing):
    positions, diameters, box = packing("3d_bi_N128_Lp-1.0.nc", 2)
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


def test_sparse_matches_dense_on_a_pruned_near_isostatic_network(packing):
    # Drop the weakest contacts of a p = 1e-1 packing down to Delta Z = 6 (a jammed-like
    # network, not force balanced): the sparse basis must still be ker(R^T).
    positions, diameters, box = packing("3d_bi_N128_Lp-1.0.nc", 2)
    small = shrink_to_delta_z(positions, diameters, box, 6)
    dense = rg.analyze(positions, small, box, method="dense")
    sparse = rg.analyze(positions, small, box, method="sparse")
    assert dense.delta_z == sparse.delta_z == 6
    assert dense.counting_ok and sparse.counting_ok
    assert rg.span_distance(sparse.sss, dense.sss) < 1e-12
    assert sparse.checks["sss_residual"] < 1e-13
    # Forces are no longer balanced once contacts are dropped: flagged with the reason.
    assert "out of balance" in sparse.flag and "not in span" in sparse.flag


def test_max_basis_delta_z_skips_the_basis(packing):
    packing = packing("3d_bi_N128_Lp-4.0.nc", 0)
    full = rg.analyze(*packing)
    capped = rg.analyze(*packing, max_basis_delta_z=full.delta_z - 1)
    assert capped.sss is None and np.isnan(capped.sss_gap)
    assert capped.rank == full.rank and capped.flag == ""
    assert rg.analyze(*packing, max_basis_delta_z=full.delta_z).sss is not None


def test_missed_contact_is_flagged(packing):
    # A 2D isostatic packing (Delta Z = 0) has one SSS whose support is every contact.
    # Dropping one contact removes that SSS but no rigidity (rank unchanged, Delta Z = -1,
    # no pressure could be carried); dropping a second one opens a floppy mode.
    positions, diameters, box = packing("2d_polyuniform_N64_Lp-4.0.nc", 0)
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
                result.contacts[keep],
                result.normals[keep],
                result.stable,
                forces=result.forces[keep],
                method=method,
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
