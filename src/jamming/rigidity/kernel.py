"""The two routes to rank(R), the smallest singular values of R and a basis of ker(R^T).

- ``dense``: full SVD of R; the reference (seconds up to ~1000 columns, minutes at ~5000).
- ``sparse``: pin one particle (removes the d global translations, R' = R without its
  columns), factor K = R'^T R' once, and apply the orthogonal projector onto ker(R^T),
  I - R' K^-1 R'^T, twice to Delta Z + 1 + margin random vectors; an SVD of the projected
  block gives F and shows (margin columns ~ round-off) that the kernel has exactly
  Delta Z + 1 dimensions. The same factor drives a block inverse iteration (subspace
  iteration with Rayleigh-Ritz) for the smallest nonzero singular values of R, recomputed
  as |R v| from the Ritz vectors so they are accurate to round-off rather than to
  sqrt(round-off).

The factor of K is one of ``FACTORIZATIONS``: ``multifrontal`` (Cholesky over a nested
dissection of the contact network with LAPACK fronts, ``jamming.linalg``; the
default) or ``superlu`` (scipy's SuperLU in symmetric mode, the route before issue 15,
kept for comparison). Both give the same F and values to round-off
(tests/test_rigidity_factor.py); benchmarks/bench_rigidity.py measures them side by side.

Both routes return raw numbers; this module must not judge them (flags and checks are
``jamming.rigidity.analysis``'s) or build R.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from jamming.linalg import NotPositiveDefinite, network_cholesky

METHODS = ("auto", "dense", "sparse")
# Factorizations of K for the sparse route; the default from benchmarks/bench_rigidity.py
# (d = 5, N = 4096: multifrontal 10-13 s, SuperLU 85 s per factor).
FACTORIZATIONS = ("multifrontal", "superlu")
DEFAULT_FACTORIZATION = "multifrontal"
# Auto method: dense SVD while R has at most this many columns (d N_stable); the sparse
# route is faster above (benchmarks/bench_rigidity.py: 17x at 768 columns).
DENSE_MAX_COLUMNS = 256
# A singular value of R counts as zero below RANK_RTOL * sigma_max. Measured packings have
# sigma_min / sigma_max ~ 1e-4..1e-2 (docs/stages/rigidity.md); round-off zeros are
# ~1e-15 (dense) and ~1e-15..1e-13 (sparse, |R v| of a Ritz vector).
RANK_RTOL = 1e-9
# Extra random columns beyond Delta Z + 1 in the sparse route: they must project to
# round-off, which verifies the kernel dimension independently of the counting.
SPARSE_MARGIN = 4
# Block Krylov for the smallest singular values: stop when the Ritz values change by less
# than this (relative) between passes, or after MAX_SUBSPACE_PASSES block solves; the
# returned |R v| are then accurate to its square (tests: 1e-9 against the dense SVD).
SUBSPACE_RTOL = 1e-10
MAX_SUBSPACE_PASSES = 40


def choose_method(method: str, n_cols: int) -> str:
    """The route for an R with ``n_cols`` columns: ``method``, or by size for "auto"."""
    if method not in METHODS:
        raise ValueError(f"method must be 'auto', 'dense' or 'sparse', got {method!r}")
    if method == "auto":
        return "dense" if n_cols <= DENSE_MAX_COLUMNS else "sparse"
    return method


def translation_free(x: np.ndarray, d: int) -> np.ndarray:
    """Remove the d global translations (mean of each component) from dof vectors."""
    shaped = x.reshape(-1, d, *x.shape[1:])
    return (shaped - shaped.mean(axis=0, keepdims=True)).reshape(x.shape)


# --------------------------------------------------------------------------- dense route


def dense_kernel(R: sp.csr_matrix, want_basis: bool, rtol: float):
    """Full SVD of R: (rank, singular values ascending (nonzero ones), sigma_max, F or None)."""
    A = R.toarray()
    n_c, n_cols = A.shape
    if A.size == 0:
        return 0, np.zeros(0), 0.0, (np.eye(n_c) if want_basis else None)
    if want_basis:
        U, s, _ = np.linalg.svd(A, full_matrices=True)
    else:
        U, s = None, np.linalg.svd(A, compute_uv=False)
    sigma_max = float(s[0]) if s.size else 0.0
    rank = int(np.sum(s > rtol * sigma_max)) if s.size else 0
    nonzero = np.sort(s[:rank])
    basis = np.ascontiguousarray(U[:, rank:]) if want_basis else None
    return rank, nonzero, sigma_max, basis


# --------------------------------------------------------------------------- sparse route


class SingularStiffness(ArithmeticError):
    """K = R'^T R' could not be factored as positive definite: a floppy mode (or worse)."""


def particle_pairs(R: sp.csr_matrix, d: int) -> np.ndarray:
    """(n_c, 2) compact particle indices of each row of R (its two d-column blocks)."""
    R = sp.csr_matrix(R)
    if R.shape[0] == 0:
        return np.zeros((0, 2), dtype=np.int64)
    particle = R.indices.astype(np.int64) // d
    first = np.minimum.reduceat(particle, R.indptr[:-1])
    last = np.maximum.reduceat(particle, R.indptr[:-1])
    return np.stack([first, last], axis=1)


class _SuperLU:
    """SuperLU of K in symmetric mode (no pivoting on an SPD matrix), MMD ordering."""

    name = "superlu"

    def __init__(self, K):
        try:
            self._lu = spla.splu(
                K.tocsc(),
                permc_spec="MMD_AT_PLUS_A",
                diag_pivot_thresh=0.0,
                options={"SymmetricMode": True},
            )
        except RuntimeError as exc:  # "Factor is exactly singular"
            raise SingularStiffness(f"SuperLU: {exc}") from exc

    def solve(self, B):
        return self._lu.solve(np.ascontiguousarray(B))


def _multifrontal(K, R, d: int, coords, box_length):
    """Multifrontal Cholesky of K in a nested-dissection order of the stable particles
    (particle 0 pinned: R' = R[:, d:])."""
    try:
        factor = network_cholesky(
            K, particle_pairs(R, d), R.shape[1] // d, d, coords, box_length, pinned=0
        )
    except NotPositiveDefinite as exc:
        raise SingularStiffness(f"multifrontal Cholesky: {exc}") from exc
    factor.name = "multifrontal"
    return factor


def stiffness_solver(
    R, d: int, factorization: str, shift: float = 0.0, coords=None, box_length=None
):
    """A factor of K = R'^T R' (+ shift I) with ``.solve(B)``; SingularStiffness if singular.

    ``coords`` (stable particles' positions) and ``box_length`` make the multifrontal
    route's dissection geometric; without them it is breadth-first.
    """
    if factorization not in FACTORIZATIONS:
        raise ValueError(
            f"factorization must be one of {', '.join(FACTORIZATIONS)}, got {factorization!r}"
        )
    Rp = R[:, d:].tocsc()
    K = (Rp.T @ Rp).tocsc()
    if shift:
        K = K + shift * sp.identity(K.shape[0], format="csc")
    if factorization == "superlu":
        return _SuperLU(K)
    return _multifrontal(K, R, d, coords, box_length)


def _ritz(RQ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Singular values of R on span(Q), ascending, with their vectors (columns of V).

    More basis vectors than rows of R leave a null space of R Q, which the thin SVD
    drops: its directions are Ritz values 0 (a floppy mode once Q spans the free space).
    """
    _, sigma, Vt = np.linalg.svd(RQ, full_matrices=RQ.shape[1] > RQ.shape[0])
    sigma = np.concatenate([sigma, np.zeros(Vt.shape[0] - sigma.size)])
    return sigma[::-1], Vt[::-1].T


def smallest_singular(R, solver, d: int, k: int, rng, rtol: float, sigma_bound: float):
    """Smallest k singular values of R beyond the translations, and a convergence flag.

    Block Krylov on the pseudo-inverse of R^T R in the translation-free subspace (pin
    particle 0, solve with K, remove the translations again): each pass adds one block of
    k + 4 vectors, A^j X, to an orthonormal basis, and Rayleigh-Ritz of R^T R on the whole
    basis gives the values. Each pass costs one block solve (the factor is read once per
    pass, not once per vector as in single-vector Lanczos). It stops when the k values
    change by less than SUBSPACE_RTOL between passes. The values are |R v| of the Ritz
    vectors (accurate to round-off, not sqrt of it).
    """
    n = R.shape[1]
    n_free = n - d
    k = min(k, n_free - 1)
    if k < 1:
        return np.zeros(0), True
    width = min(k + 4, n_free)

    def pseudo_inverse(X):
        X = translation_free(X, d)
        Y = np.zeros_like(X)
        Y[d:] = solver.solve(np.ascontiguousarray(X[d:]))
        return translation_free(Y, d)

    # Ritz values are known to ~eps sigma_max absolutely (the SVD of R Q); below that, and
    # below the rank threshold, they need not converge further.
    floor = max(64 * np.finfo(float).eps, 1e-3 * rtol) * sigma_bound
    basis = np.zeros((n, 0))
    block = translation_free(rng.standard_normal((n, width)), d)
    previous, converged = None, False
    for _ in range(MAX_SUBSPACE_PASSES):
        block = pseudo_inverse(block)[:, : n_free - basis.shape[1]]
        for _ in range(2):  # block Gram-Schmidt against the basis, twice for round-off
            block -= basis @ (basis.T @ block)
            # and against the translations: round-off residues of them (R t = 0) would
            # be fake zero Ritz values once the Krylov space is exhausted
            block = translation_free(block, d)
        block, _ = np.linalg.qr(block)
        basis = np.hstack([basis, block])
        sigma, V = _ritz(R @ basis)
        if basis.shape[1] >= n_free or (
            previous is not None
            and np.all(np.abs(sigma[:k] - previous) <= SUBSPACE_RTOL * sigma[:k] + floor)
        ):
            converged = True
            break
        previous = sigma[:k]
    X = translation_free(basis @ V[:, :k], d)
    values = np.linalg.norm(R @ X, axis=0) / np.linalg.norm(X, axis=0)
    return np.sort(values), converged


def kernel_projector(Rp, solver):
    """x -> (I - R' K^-1 R'^T) x, the orthogonal projector onto ker(R^T)."""

    def project(X):
        return X - Rp @ solver.solve(np.ascontiguousarray(Rp.T @ X))

    return project


def sparse_kernel(
    R: sp.csr_matrix,
    d: int,
    want_basis: bool,
    n_singular: int,
    rtol: float,
    rng,
    factorization: str = DEFAULT_FACTORIZATION,
    coords=None,
    box_length=None,
):
    """Sparse route: (rank, nonzero singular values, sigma bound, F or None, diagnostics)."""
    n_c, n_cols = R.shape
    n_free = n_cols - d
    Rp = R[:, d:].tocsc()
    # Gershgorin bound on sigma_max^2 = lambda_max(R^T R); rank tolerance relative to it.
    gram_abs = abs(R.T) @ abs(R)
    sigma_bound = float(np.sqrt(gram_abs.sum(axis=1).max())) if n_cols else 0.0
    diagnostics: dict[str, float] = {}
    try:
        solver = stiffness_solver(R, d, factorization, coords=coords, box_length=box_length)
        factored = True
    except SingularStiffness:  # a floppy mode; count it on a shifted K
        shift = 1e-12 * sigma_bound**2
        try:
            solver = stiffness_solver(
                R, d, factorization, shift, coords=coords, box_length=box_length
            )
        except SingularStiffness as exc:  # K + shift I is positive definite for any R
            raise SingularStiffness(
                f"K ({n_free} x {n_free}) could not be factored even shifted by {shift:.1e}"
                f" ({exc}): non-finite normals?"
            ) from exc
        factored = False
    n_sv = n_singular + SPARSE_MARGIN
    values, converged = smallest_singular(R, solver, d, n_sv, rng, rtol, sigma_bound)
    diagnostics["singular_values_converged"] = float(converged)
    n_floppy = int(np.sum(values <= rtol * sigma_bound))
    if not factored:
        n_floppy = max(n_floppy, 1)
    if n_floppy and n_floppy >= values.size:
        # Every computed value is zero: there may be more floppy modes than were computed.
        diagnostics["floppy_count_is_lower_bound"] = 1.0
    rank = n_free - n_floppy
    nonzero = values[values > rtol * sigma_bound][:n_singular]
    basis = None
    n_basis = n_c - rank
    if want_basis and n_floppy == 0 and n_basis > 0:
        project = kernel_projector(Rp, solver)
        X = rng.standard_normal((n_c, n_basis + SPARSE_MARGIN))
        Y = project(project(X))
        U, s, _ = np.linalg.svd(Y, full_matrices=False)
        diagnostics["kernel_margin_ratio"] = (
            float(s[n_basis] / s[n_basis - 1]) if s.size > n_basis else 0.0
        )
        # One more projection then QR: removes the last range(R) round-off, restores F^T F = I.
        basis, _ = np.linalg.qr(project(U[:, :n_basis]))
    elif want_basis and n_floppy == 0:
        basis = np.zeros((n_c, 0))
    diagnostics["n_floppy_found"] = float(n_floppy)
    return rank, nonzero, sigma_bound, basis, diagnostics
