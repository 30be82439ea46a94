"""The sparse route's factorizations of K = R'^T R' (jamming.linalg.cholesky, .ordering,
jamming.rigidity.kernel): the nested dissection against its separator property, the multifrontal
Cholesky against scipy and the Numba extend-add against numpy (also on trees with
children that own no pivots or reach nothing later, and on a d = 5 step whose dissection
leaves the pinned particle alone in a leaf), its refusal of invalid trees, both factorizations
against the dense SVD on real and pruned networks (span distance, singular values), the
counting on rigid and floppy networks, the failure modes (a singular or indefinite K, a
factorisation that fails twice) and the option switch.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from jamming import rigidity as rg
from jamming.linalg.cholesky import MultifrontalCholesky, NotPositiveDefinite, extend_add
from jamming.linalg.ordering import check_dissection, nested_dissection, particle_graph
from jamming.packings.contacts import shrink_to_delta_z
from jamming.rigidity import kernel

FACTORIZATIONS = ["multifrontal", "superlu"]


def network_of(positions, diameters, box):
    """(graph, coords, K, R, d) of a packing's stable contact network."""
    net = rg.contact_network(positions, diameters, box)
    R = rg.rigidity_matrix(net.pairs, net.normals, net.stable)
    d = positions.shape[1]
    column = np.cumsum(net.stable) - 1
    graph = particle_graph(column[net.pairs], int(net.stable.sum()))
    coords = np.mod(positions[net.stable], box)
    return graph, coords, R, d


def dissection_factor(K, graph, coords, box, d, leaf=4):
    """MultifrontalCholesky of an unpinned-style K (n = d n_particles) in dissection order."""
    diss = nested_dissection(graph, coords, box, leaf=leaf)
    perm = (diss.order[:, None] * d + np.arange(d)).ravel()
    return MultifrontalCholesky(K, perm, diss.start * d, diss.parent), diss


# --------------------------------------------------------------------------- ordering


@pytest.mark.parametrize("geometric", [True, False])
def test_dissection_separates_and_orders_every_particle(packing, geometric):
    graph, coords, _, _ = network_of(*packing("3d_bi_N128_Lp-1.0.nc", 0))
    diss = nested_dissection(
        graph, coords if geometric else None, 1.0 * packing("3d_bi_N128_Lp-1.0.nc", 0)[2], leaf=8
    )
    check_dissection(graph, diss)  # every contact joins a node to itself or an ancestor
    nodes = np.arange(diss.parent.size)
    assert np.all(diss.parent[diss.parent >= 0] > nodes[diss.parent >= 0])  # postorder
    assert diss.parent[-1] == -1 and diss.start[-1] == graph.shape[0]
    assert diss.parent.size > 3  # it did split


def test_check_dissection_catches_a_contact_across_parts():
    # Path 0-1-2 with 1 as separator is valid; the same order claiming 0 and 2 are
    # separated by nothing (two roots) is not.
    graph = particle_graph(np.array([[0, 1], [1, 2]]), 3)
    good = rg_dissection([0], [2], [1], parents=[2, 2, -1])
    check_dissection(graph, good)
    bad = rg_dissection([0], [1], [2], parents=[2, 2, -1])  # 0-1 joins two siblings
    with pytest.raises(ValueError, match="neither an ancestor"):
        check_dissection(graph, bad)


def rg_dissection(*pieces, parents):
    from jamming.linalg.ordering import Dissection

    order = np.concatenate([np.asarray(p) for p in pieces]).astype(np.int64)
    start = np.concatenate([[0], np.cumsum([len(p) for p in pieces])])
    return Dissection(order, start, np.asarray(parents))


def test_geometric_dissection_beats_breadth_first_on_a_periodic_packing(packing):
    # The point of the geometric split: smaller fronts, less fill (a real 3D packing).
    graph, coords, R, d = network_of(*packing("3d_bi_N128_Lp-1.0.nc", 0))
    K = (R.T @ R + sp.identity(R.shape[1])).tocsc()
    box = packing("3d_bi_N128_Lp-1.0.nc", 0)[2]
    geometric, _ = dissection_factor(K, graph, coords, box, d)
    breadth, _ = dissection_factor(K, graph, None, None, d)
    assert geometric.flops < breadth.flops


# --------------------------------------------------------------------------- multifrontal


def test_extend_add_kernel_matches_numpy():
    rng = np.random.default_rng(4)
    block = np.asfortranarray(rng.standard_normal((9, 7)))
    C = np.asfortranarray(rng.standard_normal((6, 6)))
    rows, cols = np.array([0, 2, 3, 5, 8]), np.array([1, 4, 6])
    expected = block.copy()
    expected[np.ix_(rows, cols)] += C[1 : 1 + rows.size, 2 : 2 + cols.size]
    out = block.copy(order="F")
    extend_add(out, rows, cols, C, 1, 2, False)
    np.testing.assert_array_equal(out, expected)
    # lower: only entries with i >= j of the (rows x cols) pattern
    square = np.asfortranarray(rng.standard_normal((9, 9)))
    expected = square.copy()
    idx = np.array([1, 3, 4, 8])
    for j in range(idx.size):
        for i in range(j, idx.size):
            expected[idx[i], idx[j]] += C[2 + i, 2 + j]
    out = square.copy(order="F")
    extend_add(out, idx, idx, C, 2, 2, True)
    np.testing.assert_array_equal(out, expected)


def test_multifrontal_solves_like_scipy_on_a_real_stiffness_matrix(packing):
    graph, coords, R, d = network_of(*packing("3d_bi_N128_Lp-1.0.nc", 1))
    K = (R.T @ R + 1e-3 * sp.identity(R.shape[1])).tocsc()  # SPD without pinning
    box = packing("3d_bi_N128_Lp-1.0.nc", 1)[2]
    factor, _ = dissection_factor(K, graph, coords, box, d)
    B = np.random.default_rng(0).standard_normal((K.shape[0], 3))
    reference = sp.linalg.spsolve(K, B)
    np.testing.assert_allclose(factor.solve(B), reference, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(factor.solve(B[:, 0]), reference[:, 0], rtol=1e-9, atol=1e-9)
    n = K.shape[0]
    assert K.nnz // 2 < factor.nnz < n * (n + 1) // 2 and factor.flops < n**3 / 3


def test_multifrontal_refuses_an_indefinite_matrix(packing):
    graph, coords, R, d = network_of(*packing("2d_polyuniform_N64_Lp-1.0.nc", 0))
    K = (R.T @ R).tocsc()  # unpinned: the d translations make K singular
    box = packing("2d_polyuniform_N64_Lp-1.0.nc", 0)[2]
    with pytest.raises(NotPositiveDefinite, match="not positive definite"):
        dissection_factor(K - 1e-3 * sp.identity(K.shape[0]), graph, coords, box, d)


def test_indefinite_mode_solves_and_counts_the_negative_eigenvalues(packing):
    """L D L^T of a symmetric matrix with a third of its spectrum below zero (a real
    stiffness matrix shifted between two eigenvalues): solves like scipy, and the
    inertia from the pivot blocks equals the count of negative dense eigenvalues."""
    name = "3d_bi_N128_Lp-1.0.nc"
    graph, coords, R, d = network_of(*packing(name, 1))
    K = (R.T @ R).toarray()
    values = np.linalg.eigvalsh(K)
    k = K.shape[0] // 3
    shift = 0.5 * (values[k - 1] + values[k])
    A = sp.csc_matrix(K - shift * np.eye(K.shape[0]))
    diss = nested_dissection(graph, coords, packing(name, 1)[2], leaf=4)
    perm = (diss.order[:, None] * d + np.arange(d)).ravel()
    factor = MultifrontalCholesky(A, perm, diss.start * d, diss.parent, indefinite=True)
    assert factor.negative == k
    B = np.random.default_rng(1).standard_normal((A.shape[0], 2))
    reference = np.linalg.solve(A.toarray(), B)
    scale = np.abs(reference).max()
    assert np.abs(factor.solve(B) - reference).max() <= 1e-8 * scale
    assert np.abs(factor.solve(B[:, 1]) - reference[:, 1]).max() <= 1e-8 * scale
    # a positive definite matrix: no negative eigenvalue, the Cholesky's solution
    spd = sp.csc_matrix(K + 1e-3 * np.eye(K.shape[0]))
    ldl = MultifrontalCholesky(spd, perm, diss.start * d, diss.parent, indefinite=True)
    chol = MultifrontalCholesky(spd, perm, diss.start * d, diss.parent)
    assert ldl.negative == chol.negative == 0
    np.testing.assert_allclose(ldl.solve(B), chol.solve(B), rtol=1e-8, atol=1e-10)


def test_negative_eigenvalues_reads_one_and_two_by_two_blocks():
    from scipy.linalg.lapack import dsytrf

    from jamming.linalg.cholesky import negative_eigenvalues

    rng = np.random.default_rng(3)
    for _ in range(20):
        M = rng.standard_normal((7, 7))
        M = M + M.T
        M[0, 0] = M[1, 1] = 0.0  # zero diagonal: Bunch-Kaufman takes a 2 x 2 pivot
        ldu, ipiv, info = dsytrf(np.asfortranarray(M), lower=1)
        assert info == 0
        assert negative_eigenvalues(ldu, ipiv) == int(np.sum(np.linalg.eigvalsh(M) < 0))


def test_indefinite_mode_refuses_a_singular_matrix():
    from jamming.linalg import SingularPivotBlock

    A = sp.csc_matrix(np.diag([2.0, 0.0, 1.0, -1.0]))
    with pytest.raises(SingularPivotBlock, match="singular"):
        MultifrontalCholesky(A, np.arange(4), np.array([0, 2, 4]), np.array([1, -1]), True)


def test_multifrontal_assembles_children_without_pivots_or_update():
    # A tree whose leaf 0 owns no pivots (as the pinned particle 0 alone in a leaf leaves
    # it) and whose leaf 1 couples to nothing later (a part that misses its separator):
    # both are children of the root and must assemble as empty updates (the old factor
    # kept no update for them and failed with KeyError at the root).
    path = sp.diags([-np.ones(3), 3 * np.ones(4), -np.ones(3)], [-1, 0, 1])
    K = sp.block_diag([[[4.0, 1.0], [1.0, 5.0]], path]).tocsc()  # rows 0-1 apart
    start, parent = np.array([0, 0, 2, 4, 6]), np.array([3, 3, 3, -1])
    factor = MultifrontalCholesky(K, np.arange(6), start, parent)
    assert [u.size for u in factor.update] == [0, 0, 1, 0]
    B = np.random.default_rng(1).standard_normal((6, 2))
    np.testing.assert_allclose(factor.solve(B), np.linalg.solve(K.toarray(), B), rtol=1e-12)


def test_multifrontal_refuses_an_invalid_tree():
    K = sp.csc_matrix(np.array([[2.0, 1.0, 0.0], [1.0, 2.0, 1.0], [0.0, 1.0, 2.0]]))
    with pytest.raises(ValueError, match="later node"):
        MultifrontalCholesky(K, np.arange(3), np.array([0, 1, 3]), np.array([0, -1]))
    # Rows 0 and 2 as siblings under 1 is valid; 0 and 1 as siblings under 2 is not (0-1).
    with pytest.raises(ValueError, match="not a valid assembly tree"):
        MultifrontalCholesky(K, np.arange(3), np.array([0, 1, 2, 3]), np.array([2, 2, -1]))


def test_d5_step_with_the_pinned_particle_alone_in_a_leaf(test_data):
    # Step k = +5 of the d = 5, N = 144, seed 5 series: the geometric dissection puts
    # particle 0 alone in leaf 0, which pinning leaves without pivots (KeyError: 0 in the
    # old multifrontal factor). Both factorizations must agree with the dense SVD.
    step = np.load(test_data / "rigidity_d5_N144_seed5_k+5.npz")
    positions, diameters, box = step["positions"], step["diameters"], float(step["box_length"])
    graph, coords, _, _ = network_of(positions, diameters, box)
    diss = nested_dissection(graph, coords, box)
    check_dissection(graph, diss)
    assert diss.order[diss.start[0]] == 0 and diss.start[1] - diss.start[0] == 1
    assert diss.parent[0] >= 0  # leaf 0 is a child, so its (empty) update is assembled
    dense = rg.analyze(positions, diameters, box, method="dense", n_singular=4)
    for factorization in FACTORIZATIONS:
        run = rg.analyze(
            positions, diameters, box, method="sparse", n_singular=4, factorization=factorization
        )
        assert run.rank == dense.rank and run.n_sss == dense.n_sss and run.flag == dense.flag
        np.testing.assert_allclose(run.singular_values, dense.singular_values, rtol=1e-9)
        if dense.sss is not None:
            assert rg.span_distance(run.sss, dense.sss) < 1e-12


def test_multifrontal_refuses_a_permutation_that_does_not_cover_k():
    K = sp.identity(4, format="csc")
    with pytest.raises(ValueError, match="cover all 4 rows"):
        MultifrontalCholesky(K, np.arange(3), np.array([0, 3]), np.array([-1]))


# --------------------------------------------------------------------------- routes vs dense


@pytest.mark.parametrize("factorization", FACTORIZATIONS)
@pytest.mark.parametrize(
    "name, index", [("2d_polyuniform_N64_Lp-4.0.nc", 3), ("3d_bi_N128_Lp-1.0.nc", 5)]
)
def test_factorizations_match_the_dense_svd(packing, factorization, name, index):
    p = packing(name, index)
    dense = rg.analyze(*p, method="dense", n_singular=4)
    sparse = rg.analyze(*p, method="sparse", n_singular=4, factorization=factorization)
    assert sparse.factorization == factorization and dense.factorization == ""
    assert sparse.rank == dense.rank and sparse.sss.shape == dense.sss.shape
    assert rg.span_distance(sparse.sss, dense.sss) < 1e-12
    np.testing.assert_allclose(sparse.singular_values, dense.singular_values, rtol=1e-9)
    assert sparse.checks["sss_residual"] < 1e-13
    assert sparse.checks["orthonormality_error"] < 1e-13
    assert sparse.checks["singular_values_converged"] == 1.0
    assert sparse.flag == dense.flag == ""


def test_factorizations_agree_on_a_pruned_near_isostatic_network(packing):
    positions, diameters, box = packing("3d_bi_N128_Lp-1.0.nc", 2)
    small = shrink_to_delta_z(positions, diameters, box, 3)
    dense = rg.analyze(positions, small, box, method="dense")
    runs = [
        rg.analyze(positions, small, box, method="sparse", factorization=f) for f in FACTORIZATIONS
    ]
    for run in runs:
        assert run.counting_ok and run.delta_z == 3 and run.n_sss == 4
        assert rg.span_distance(run.sss, dense.sss) < 1e-12
        np.testing.assert_allclose(run.singular_values, dense.singular_values, rtol=1e-9)
    # Without positions (a hand-made network) the breadth-first dissection gives the same.
    bare = rg.analyze_network(dense.contacts, dense.normals, dense.stable, method="sparse")
    assert rg.span_distance(bare.sss, dense.sss) < 1e-12


# --------------------------------------------------------------------------- failure modes


@pytest.mark.parametrize("factorization", FACTORIZATIONS)
def test_floppy_network_is_counted_by_both_factorizations(packing, factorization):
    # A 2D isostatic packing minus two contacts: one floppy mode, K singular, so the
    # first factor fails and the shifted one counts the mode; no basis.
    positions, diameters, box = packing("2d_polyuniform_N64_Lp-4.0.nc", 0)
    full = rg.analyze(positions, diameters, box, method="dense")
    degree = np.bincount(full.contacts.ravel(), minlength=len(positions))
    removable = [q for q, (i, j) in enumerate(full.contacts) if degree[i] > 3 and degree[j] > 3]
    keep = np.ones(full.n_contacts, bool)
    keep[removable[:2]] = False
    broken = rg.analyze_network(
        full.contacts[keep],
        full.normals[keep],
        full.stable,
        method="sparse",
        factorization=factorization,
    )
    assert broken.rank == full.rank - 1 and broken.sss is None
    assert "1 floppy mode" in broken.flag and not broken.counting_ok
    assert broken.checks["n_floppy_found"] == 1.0


def test_a_factorisation_that_fails_even_shifted_is_an_error(packing, monkeypatch):
    def failing(*args, **kwargs):
        raise kernel.SingularStiffness("multifrontal Cholesky: matrix is not positive definite")

    monkeypatch.setattr(kernel, "stiffness_solver", failing)
    with pytest.raises(kernel.SingularStiffness, match="could not be factored even shifted"):
        rg.analyze(*packing("3d_bi_N128_Lp-4.0.nc", 0), method="sparse")


def test_singular_stiffness_is_reported_by_both_factor_wrappers(packing):
    # A particle without contacts (d zero columns of R): K has zero rows, both wrappers
    # say so with SingularStiffness, and the shifted K factors.
    _, _, R, d = network_of(*packing("2d_polyuniform_N64_Lp-1.0.nc", 0))
    padded = sp.hstack([R, sp.csr_matrix((R.shape[0], d))]).tocsr()
    for factorization in FACTORIZATIONS:
        with pytest.raises(kernel.SingularStiffness, match="singular|not positive definite"):
            kernel.stiffness_solver(padded, d, factorization)
        shifted = kernel.stiffness_solver(padded, d, factorization, shift=1e-6)
        assert np.all(np.isfinite(shifted.solve(np.ones(padded.shape[1] - d))))


# --------------------------------------------------------------------------- option switch


def test_factorization_option_is_checked_and_recorded(packing):
    p = packing("3d_bi_N128_Lp-4.0.nc", 1)
    with pytest.raises(ValueError, match="factorization must be one of multifrontal, superlu"):
        rg.analyze(*p, factorization="cholmod")
    assert rg.analyze(*p, method="sparse", factorization="superlu").factorization == "superlu"
    assert rg.analyze(*p, method="sparse").factorization == kernel.DEFAULT_FACTORIZATION
    assert rg.analyze(*p, method="dense").factorization == ""


def test_schema_default_is_the_kernel_default():
    from jamming.config import default

    assert default("rigidity.factorization") == kernel.DEFAULT_FACTORIZATION
    assert set(kernel.FACTORIZATIONS) == {"multifrontal", "superlu"}
