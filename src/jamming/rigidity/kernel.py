"""The two routes to rank(R), the smallest singular values of R and a basis of ker(R^T).

- ``dense``: full SVD of R; the reference (seconds up to ~1000 columns, minutes at ~5000).
- ``sparse``: pin one particle (removes the d global translations, R' = R without its
  columns), factor K = R'^T R' once with SuperLU, and apply the orthogonal projector
  onto ker(R^T), I - R' K^-1 R'^T, twice to Delta Z + 1 + margin random vectors; an SVD of
  the projected block gives F and shows (margin columns ~ round-off) that the kernel has
  exactly Delta Z + 1 dimensions. The same factor drives a shift-invert Lanczos for the
  smallest nonzero singular values of R, recomputed as |R v| from the Ritz vectors so
  they are accurate to round-off rather than to sqrt(round-off).

The two agree to round-off (tests/test_rigidity.py). Both return raw numbers; this
module must not judge them (flags and checks are ``jamming.rigidity.analysis``'s) or
build R.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

METHODS = ("auto", "dense", "sparse")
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


def stiffness_factor(Rp: sp.csr_matrix, shift: float = 0.0):
    """SuperLU factor of K = R'^T R' (+ shift I), symmetric mode (no pivoting on an SPD matrix)."""
    K = (Rp.T @ Rp).tocsc()
    if shift:
        K = K + shift * sp.identity(K.shape[0], format="csc")
    return spla.splu(
        K,
        permc_spec="MMD_AT_PLUS_A",
        diag_pivot_thresh=0.0,
        options={"SymmetricMode": True},
    )


def smallest_singular(R, lu, d: int, k: int, rng) -> np.ndarray:
    """Smallest k nonzero singular values of R by shift-invert Lanczos on R^T R.

    The inverse acts on the translation-free subspace: pin particle 0, solve with K, and
    remove the translations again, which is the pseudo-inverse of R^T R. The values are
    returned as |R v| of the Ritz vectors v (accurate to round-off, not sqrt of it).
    """
    n = R.shape[1]
    n_free = n - d
    k = min(k, n_free - 1)
    if k < 1:
        return np.zeros(0)

    def inverse(b):
        b = translation_free(np.asarray(b, dtype=np.float64).ravel(), d)
        x = np.zeros(n)
        x[d:] = lu.solve(np.ascontiguousarray(b[d:]))
        return translation_free(x, d)

    def matvec(x):
        return R.T @ (R @ x)

    op = spla.LinearOperator((n, n), matvec=matvec, dtype=np.float64)
    inv = spla.LinearOperator((n, n), matvec=inverse, dtype=np.float64)
    v0 = translation_free(rng.standard_normal(n), d)
    _, vectors = spla.eigsh(op, k=k, sigma=0.0, which="LM", OPinv=inv, v0=v0, tol=1e-12)
    vectors = translation_free(vectors, d)
    vectors /= np.linalg.norm(vectors, axis=0)
    return np.sort(np.linalg.norm(R @ vectors, axis=0))


def kernel_projector(Rp, lu):
    """x -> (I - R' K^-1 R'^T) x, the orthogonal projector onto ker(R^T)."""

    def project(X):
        return X - Rp @ lu.solve(np.ascontiguousarray(Rp.T @ X))

    return project


def sparse_kernel(R: sp.csr_matrix, d: int, want_basis: bool, n_singular: int, rtol: float, rng):
    """Sparse route: (rank, nonzero singular values, sigma bound, F or None, diagnostics)."""
    n_c, n_cols = R.shape
    n_free = n_cols - d
    Rp = R[:, d:].tocsc()
    # Gershgorin bound on sigma_max^2 = lambda_max(R^T R); rank tolerance relative to it.
    gram_abs = abs(R.T) @ abs(R)
    sigma_bound = float(np.sqrt(gram_abs.sum(axis=1).max())) if n_cols else 0.0
    diagnostics: dict[str, float] = {}
    try:
        lu = stiffness_factor(Rp)
        factored = True
    except RuntimeError:  # K exactly singular: a floppy mode; count it on a shifted K
        lu = stiffness_factor(Rp, shift=1e-12 * sigma_bound**2)
        factored = False
    n_sv = n_singular + SPARSE_MARGIN
    values = smallest_singular(R, lu, d, n_sv, rng)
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
        project = kernel_projector(Rp, lu)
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
