"""Rigidity matrix, isostatic counting and the states of self stress of a packing.

For the contacts among stable particles (``jamming.packings.contacts``: the same contacts and
rattlers as the ladder) this module builds the rigidity matrix R (SCIENCE.md section
3), checks the counting N_contact - rank(R) = Delta Z + 1 with rank(R) = d (N_stable - 1),
and computes an orthonormal basis F of the states of self stress, ker(R^T).

Two routes to F, agreeing to round-off (tests/test_rigidity.py):

- ``dense``: full SVD of R; the reference (seconds up to ~1000 columns, minutes at ~5000).
- ``sparse``: pin one particle (removes the d global translations, R' = R without its
  columns), factor K = R'^T R' once with SuperLU, and apply the orthogonal projector
  onto ker(R^T), I - R' K^-1 R'^T, twice to Delta Z + 1 + margin random vectors; an SVD of
  the projected block gives F and shows (margin columns ~ round-off) that the kernel has
  exactly Delta Z + 1 dimensions. The same factor drives a shift-invert Lanczos for the
  smallest nonzero singular values of R, recomputed as |R v| from the Ritz vectors so
  they are accurate to round-off rather than to sqrt(round-off).

Every result carries its checks: |R^T F|, |F^T F - I|, |R^T f*|/|f*| and
|f* - F F^T f*|/|f*| for the physical contact forces f* = (2/s)(1 - r/s), and min f*.
A packing whose counting or checks fail gets a ``flag`` with the reason, never an error.

The per-ladder-step driver writes the ``rigidity_series`` HDF5 file of docs/CONTRACTS.md
(resumable from a partial file) and :func:`load_rigidity` reads it back.

This module must not find contacts or rattlers itself (``jamming.packings.contacts`` does), move
particles, or compute force volumes.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from jamming.packings.contacts import count_contacts, minimum_image, validate_packing
from jamming.io import hdf5_atomic, open_hdf5

KIND = "rigidity_series"

# Auto method: dense SVD while R has at most this many columns (d N_stable); the sparse
# route is faster above (benchmarks/bench_rigidity.py: 17x at 768 columns).
DENSE_MAX_COLUMNS = 256
# A singular value of R counts as zero below RANK_RTOL * sigma_max. Measured packings have
# sigma_min / sigma_max ~ 1e-4..1e-2 (README.md, rigidity section); round-off zeros are
# ~1e-15 (dense) and ~1e-15..1e-13 (sparse, |R v| of a Ritz vector).
RANK_RTOL = 1e-9
# Extra random columns beyond Delta Z + 1 in the sparse route: they must project to
# round-off, which verifies the kernel dimension independently of the counting.
SPARSE_MARGIN = 4


@dataclass(frozen=True)
class Tolerances:
    """Acceptance limits of the checks; a failed check puts its reason in ``flag``."""

    sss_residual: float = 1e-10  # ||R^T F||_2
    orthonormality: float = 1e-12  # max |F^T F - I|
    span: float = 1e-6  # |f* - F F^T f*| / |f*|
    force_balance: float = 1e-6  # |R^T f*| / |f*|


@dataclass(frozen=True)
class RigidityResult:
    """Rigidity analysis of one packing (arrays over the N particles or n_c contacts)."""

    d: int
    n_particles: int
    n_stable: int
    n_contacts: int  # among stable particles
    delta_z: int  # n_contacts - (d (n_stable - 1) + 1)
    stable: np.ndarray  # (N,) bool, False for rattlers
    contacts: np.ndarray  # (n_c, 2) int64 particle indices, i < j
    normals: np.ndarray  # (n_c, d) unit vectors i -> j
    forces: np.ndarray  # (n_c,) physical contact forces f* = (2/s)(1 - r/s), > 0
    rigidity_matrix: sp.csr_matrix  # (n_c, d n_stable), stable particles in index order
    rank: int  # numerical rank of R
    singular_values: np.ndarray  # smallest nonzero singular values of R, ascending
    sigma_max: float  # largest singular value of R (dense) or an upper bound (sparse)
    sigma_zero_max: float  # largest "zero" singular value, ||R^T F||_2 (nan without F)
    sss: np.ndarray | None  # (n_c, Delta Z + 1) orthonormal basis of ker(R^T), or None
    method: str  # "dense" or "sparse"
    checks: dict[str, float] = field(default_factory=dict)
    flag: str = ""  # "" when the counting and every check hold, else the reasons

    @property
    def counting_ok(self) -> bool:
        """N_contact - rank(R) = Delta Z + 1 with rank(R) = d (N_stable - 1), Delta Z >= 0."""
        return (
            self.n_stable > 0
            and self.delta_z >= 0
            and self.rank == self.d * (self.n_stable - 1)
        )

    @property
    def n_min(self) -> int:
        return self.d * (self.n_stable - 1) + 1 if self.n_stable else 0

    @property
    def dz(self) -> float:
        """delta z = 2 Delta Z / N (the paper's definition, N counts rattlers too)."""
        return 2.0 * self.delta_z / self.n_particles

    @property
    def n_sss(self) -> int:
        """dim ker(R^T) = N_contact - rank(R)."""
        return self.n_contacts - self.rank

    @property
    def sigma_min(self) -> float:
        """Smallest nonzero singular value of R (nan if none was found)."""
        return float(self.singular_values[0]) if self.singular_values.size else math.nan

    @property
    def sss_gap(self) -> float:
        """sigma_min / sigma_zero_max: how far the basis is from ambiguous (nan without F)."""
        if not np.isfinite(self.sigma_zero_max):
            return math.nan
        return self.sigma_min / max(self.sigma_zero_max, np.finfo(float).tiny)


# --------------------------------------------------------------------------- building


def contact_forces(distances: np.ndarray, contact_distances: np.ndarray) -> np.ndarray:
    """Physical contact forces f = (2 eps / s)(1 - r/s), eps = 1 (SCIENCE.md section 1)."""
    return 2.0 / contact_distances * (1.0 - distances / contact_distances)


def rigidity_matrix(pairs: np.ndarray, normals: np.ndarray, stable: np.ndarray) -> sp.csr_matrix:
    """R (n_c x d n_stable): row q has -n_ij in i's block and +n_ij in j's block.

    Columns are the stable particles in index order, d columns each; ``pairs`` must join
    stable particles only.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    normals = np.asarray(normals, dtype=np.float64)
    stable = np.asarray(stable, dtype=bool)
    d = normals.shape[1] if normals.ndim == 2 else 0
    if normals.shape != (pairs.shape[0], d):
        raise ValueError(f"normals must have shape ({pairs.shape[0]}, d), got {normals.shape}")
    if pairs.size and not (stable[pairs[:, 0]].all() and stable[pairs[:, 1]].all()):
        raise ValueError("pairs must join stable particles only (rattlers have no columns in R)")
    column = np.cumsum(stable) - 1  # compact index of each stable particle
    n_c, n_s = pairs.shape[0], int(stable.sum())
    rows = np.repeat(np.arange(n_c), 2 * d)
    ci = column[pairs[:, 0]][:, None] * d + np.arange(d)
    cj = column[pairs[:, 1]][:, None] * d + np.arange(d)
    cols = np.concatenate([ci, cj], axis=1).ravel()
    vals = np.concatenate([-normals, normals], axis=1).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(n_c, d * n_s))


def _translation_free(x: np.ndarray, d: int) -> np.ndarray:
    """Remove the d global translations (mean of each component) from dof vectors."""
    shaped = x.reshape(-1, d, *x.shape[1:])
    return (shaped - shaped.mean(axis=0, keepdims=True)).reshape(x.shape)


# --------------------------------------------------------------------------- dense route


def _dense_kernel(R: sp.csr_matrix, want_basis: bool, rtol: float):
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


def _stiffness_factor(Rp: sp.csr_matrix, shift: float = 0.0):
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


def _smallest_singular(R, lu, d: int, k: int, rng) -> np.ndarray:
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
        b = _translation_free(np.asarray(b, dtype=np.float64).ravel(), d)
        x = np.zeros(n)
        x[d:] = lu.solve(np.ascontiguousarray(b[d:]))
        return _translation_free(x, d)

    def matvec(x):
        return R.T @ (R @ x)

    op = spla.LinearOperator((n, n), matvec=matvec, dtype=np.float64)
    inv = spla.LinearOperator((n, n), matvec=inverse, dtype=np.float64)
    v0 = _translation_free(rng.standard_normal(n), d)
    _, vectors = spla.eigsh(op, k=k, sigma=0.0, which="LM", OPinv=inv, v0=v0, tol=1e-12)
    vectors = _translation_free(vectors, d)
    vectors /= np.linalg.norm(vectors, axis=0)
    return np.sort(np.linalg.norm(R @ vectors, axis=0))


def _kernel_projector(Rp, lu):
    """x -> (I - R' K^-1 R'^T) x, the orthogonal projector onto ker(R^T)."""

    def project(X):
        return X - Rp @ lu.solve(np.ascontiguousarray(Rp.T @ X))

    return project


def _sparse_kernel(R: sp.csr_matrix, d: int, want_basis: bool, n_singular: int, rtol: float, rng):
    """Sparse route: (rank, nonzero singular values, sigma bound, F or None, diagnostics)."""
    n_c, n_cols = R.shape
    n_free = n_cols - d
    Rp = R[:, d:].tocsc()
    # Gershgorin bound on sigma_max^2 = lambda_max(R^T R); rank tolerance relative to it.
    gram_abs = abs(R.T) @ abs(R)
    sigma_bound = float(np.sqrt(gram_abs.sum(axis=1).max())) if n_cols else 0.0
    diagnostics: dict[str, float] = {}
    try:
        lu = _stiffness_factor(Rp)
        factored = True
    except RuntimeError:  # K exactly singular: a floppy mode; count it on a shifted K
        lu = _stiffness_factor(Rp, shift=1e-12 * sigma_bound**2)
        factored = False
    n_sv = n_singular + SPARSE_MARGIN
    values = _smallest_singular(R, lu, d, n_sv, rng)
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
        project = _kernel_projector(Rp, lu)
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


# --------------------------------------------------------------------------- analysis


def _choose_method(method: str, n_cols: int) -> str:
    if method not in ("auto", "dense", "sparse"):
        raise ValueError(f"method must be 'auto', 'dense' or 'sparse', got {method!r}")
    if method == "auto":
        return "dense" if n_cols <= DENSE_MAX_COLUMNS else "sparse"
    return method


def _check_basis(R, F, forces, tol: Tolerances) -> tuple[dict[str, float], list[str]]:
    checks: dict[str, float] = {}
    reasons: list[str] = []
    f_norm = float(np.linalg.norm(forces))
    if forces.size:
        checks["force_balance"] = float(np.linalg.norm(R.T @ forces)) / f_norm
        checks["min_force"] = float(forces.min())
        if checks["min_force"] <= 0:
            reasons.append(f"non-positive contact force {checks['min_force']:.3g}")
        if checks["force_balance"] > tol.force_balance:
            reasons.append(
                f"contact forces out of balance: |R^T f*|/|f*| = {checks['force_balance']:.2e}"
                f" > {tol.force_balance:g}"
            )
    if F is None:
        return checks, reasons
    if F.shape[1]:
        checks["sss_residual"] = float(np.linalg.norm((R.T @ F), 2))
        checks["orthonormality_error"] = float(np.abs(F.T @ F - np.eye(F.shape[1])).max())
    else:
        checks["sss_residual"] = 0.0
        checks["orthonormality_error"] = 0.0
    if forces.size:
        inside = F @ (F.T @ forces)
        checks["span_error"] = float(np.linalg.norm(forces - inside)) / f_norm
        if checks["span_error"] > tol.span:
            reasons.append(
                f"f* not in span(F): |f* - F F^T f*|/|f*| = {checks['span_error']:.2e} > {tol.span:g}"
            )
    if checks["sss_residual"] > tol.sss_residual:
        reasons.append(f"|R^T F| = {checks['sss_residual']:.2e} > {tol.sss_residual:g}")
    if checks["orthonormality_error"] > tol.orthonormality:
        reasons.append(
            f"|F^T F - I| = {checks['orthonormality_error']:.2e} > {tol.orthonormality:g}"
        )
    return checks, reasons


def analyze(
    positions,
    diameters,
    box_length,
    basis: bool = True,
    method: str = "auto",
    max_basis_delta_z: int | None = None,
    n_singular: int = 6,
    tolerances: Tolerances | None = None,
    seed: int = 0,
) -> RigidityResult:
    """Rigidity of one packing: contacts among stable particles, R, counting, SSS basis.

    ``positions`` may be longdouble (the ladder's ``packing_extended``): contacts and
    rattlers come from their float64 rounding, f* and the normals from the full precision.

    ``basis=False`` skips F (cheap counting only), and so does a Delta Z above
    ``max_basis_delta_z`` (the scene's ``rigidity.sss_max_delta_z``). ``method`` is "auto"
    (dense SVD up to DENSE_MAX_COLUMNS columns of R, else sparse), "dense" or "sparse".
    ``seed`` fixes the random block of the sparse route, so a rerun gives the same F bitwise.
    """
    extended = np.asarray(positions)
    extended = extended if extended.dtype == np.longdouble else None
    positions, diameters, box_length = validate_packing(positions, diameters, box_length)
    n, d = positions.shape
    contacts, stable, _ = count_contacts(positions, diameters, box_length)
    forces = contact_forces(contacts.distances, contacts.contact_distances)
    normals = contacts.normals if contacts.n_contacts else np.zeros((0, d))
    if extended is not None and contacts.n_contacts:
        # Overlaps near jamming are ~P: float64 positions (round-off ~1e-16 L) would put
        # a relative error ~1e-16 L / P on f*, so f* and n are recomputed from the
        # minimiser's extended-precision positions on the same contact list.
        i, j = contacts.pairs[:, 0], contacts.pairs[:, 1]
        sep = minimum_image(extended[j] - extended[i], np.longdouble(box_length))
        r = np.sqrt(np.einsum("ij,ij->i", sep, sep))
        s = contacts.contact_distances.astype(np.longdouble)
        forces = (2 / s * (1 - r / s)).astype(np.float64)
        normals = (sep / r[:, None]).astype(np.float64)
    return analyze_network(
        contacts.pairs, normals, stable, forces=forces, basis=basis, method=method,
        max_basis_delta_z=max_basis_delta_z, n_singular=n_singular, tolerances=tolerances,
        seed=seed,
    )


def analyze_network(
    pairs,
    normals,
    stable,
    forces=None,
    basis: bool = True,
    method: str = "auto",
    max_basis_delta_z: int | None = None,
    n_singular: int = 6,
    tolerances: Tolerances | None = None,
    seed: int = 0,
) -> RigidityResult:
    """Rigidity of a contact network given by its pairs (among ``stable`` particles) and normals.

    The counting assumes a periodic box: only the d translations are trivial zero modes, so
    a free framework (rotations) is flagged as floppy. ``forces`` (physical f*, optional)
    are checked for balance, positivity and membership of span(F). ``sss`` holds the basis
    of ker(R^T) whenever it was computed, with N_contact - rank(R) columns; it has the
    Delta Z + 1 columns of the contract exactly when ``counting_ok``. The sparse route gives
    no basis for a floppy network.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    normals = np.asarray(normals, dtype=np.float64)
    stable = np.asarray(stable, dtype=bool)
    if normals.ndim != 2 or normals.shape[0] != pairs.shape[0]:
        raise ValueError(f"normals must have shape ({pairs.shape[0]}, d), got {normals.shape}")
    if int(n_singular) < 1:
        raise ValueError(f"n_singular must be a positive integer, got {n_singular!r}")
    if pairs.size and (pairs.min() < 0 or pairs.max() >= stable.size):
        raise ValueError(f"pairs must index particles 0..{stable.size - 1}")
    d = normals.shape[1]
    n_stable = int(stable.sum())
    n_c = pairs.shape[0]
    delta_z = n_c - (d * (n_stable - 1) + 1) if n_stable else 0
    forces = np.zeros(0) if forces is None else np.asarray(forces, dtype=np.float64)
    if forces.size and forces.shape != (n_c,):
        raise ValueError(f"forces must have shape ({n_c},), got {forces.shape}")
    tol = tolerances or Tolerances()
    R = rigidity_matrix(pairs, normals, stable)
    chosen = _choose_method(method, R.shape[1])
    common = dict(
        d=d, n_particles=stable.size, n_stable=n_stable, n_contacts=n_c, delta_z=delta_z,
        stable=stable, contacts=pairs, normals=normals, forces=forces, rigidity_matrix=R,
        method=chosen,
    )
    if n_stable == 0:
        return RigidityResult(
            **common, rank=0, singular_values=np.zeros(0), sigma_max=0.0,
            sigma_zero_max=math.nan, sss=None, flag="no stable particles (not jammed)",
        )
    if max_basis_delta_z is not None and delta_z > int(max_basis_delta_z):
        basis = False
    rng = np.random.default_rng(seed)
    if chosen == "dense":
        rank, nonzero, sigma_max, F = _dense_kernel(R, basis, RANK_RTOL)
        nonzero = nonzero[: int(n_singular)]
        diagnostics: dict[str, float] = {}
    else:
        rank, nonzero, sigma_max, F, diagnostics = _sparse_kernel(
            R, d, basis, int(n_singular), RANK_RTOL, rng
        )
    reasons = []
    expected_rank = d * (n_stable - 1)
    if delta_z < 0:
        reasons.append(f"Delta Z = {delta_z} < 0 (fewer contacts than N_min = {d * (n_stable - 1) + 1})")
    if rank < expected_rank:
        at_least = "at least " if diagnostics.get("floppy_count_is_lower_bound") else ""
        reasons.append(
            f"floppy mode: rank(R) = {rank} < d (N_stable - 1) = {expected_rank}"
            f" ({at_least}{expected_rank - rank} floppy mode(s): a missed contact or an unjammed"
            " cluster)"
        )
    checks, more = _check_basis(R, F, forces, tol)
    checks.update(diagnostics)
    reasons.extend(more)
    sigma_zero_max = checks.get("sss_residual", math.nan) if F is not None else math.nan
    return RigidityResult(
        **common,
        rank=rank,
        singular_values=np.asarray(nonzero, dtype=np.float64),
        sigma_max=float(sigma_max),
        sigma_zero_max=float(sigma_zero_max),
        sss=F,
        checks=checks,
        flag="; ".join(reasons),
    )


def span_distance(F: np.ndarray, G: np.ndarray) -> float:
    """max |F F^T - G G^T| (spectral norm): 0 when two orthonormal bases span one space."""
    if F.shape != G.shape:
        return math.inf
    # ||FF^T - GG^T||_2 = sin of the largest principal angle = ||(I - F F^T) G||_2, computed
    # without the 1 - cos^2 cancellation.
    return float(np.linalg.norm(G - F @ (F.T @ G), 2)) if F.size else 0.0


# --------------------------------------------------------------------------- series files

# Scalar per-step fields: attributes of each step group and columns of the `table` dataset.
TABLE_FIELDS: list[tuple[str, str]] = [
    ("k", "i8"),
    ("P", "f8"),
    ("n_stable", "i8"),
    ("n_contacts", "i8"),
    ("delta_z", "i8"),
    ("dz", "f8"),
    ("rank", "i8"),
    ("n_sss", "i8"),
    ("has_sss", "?"),
    ("sigma_min", "f8"),
    ("sigma_zero_max", "f8"),
    ("sss_gap", "f8"),
    ("force_balance", "f8"),
    ("span_error", "f8"),
    ("sss_residual", "f8"),
    ("orthonormality_error", "f8"),
    ("min_force", "f8"),
    ("seconds", "f8"),
]
STRING_FIELDS = ("method", "flag")


def step_name(k: int) -> str:
    """Group name of ladder step k, the same as in the packing series (k+0003, k-0012)."""
    return f"k{int(k):+05d}"


def step_record(result: RigidityResult, k: int, P: float, seconds: float) -> dict[str, Any]:
    """The scalar fields of one step (attributes and table row)."""
    c = result.checks
    return {
        "k": int(k),
        "P": float(P),
        "n_stable": result.n_stable,
        "n_contacts": result.n_contacts,
        "delta_z": result.delta_z,
        "dz": result.dz,
        "rank": result.rank,
        "n_sss": result.n_sss,
        "has_sss": result.sss is not None and result.counting_ok,
        "sigma_min": result.sigma_min,
        "sigma_zero_max": result.sigma_zero_max,
        "sss_gap": result.sss_gap,
        "force_balance": c.get("force_balance", math.nan),
        "span_error": c.get("span_error", math.nan),
        "sss_residual": c.get("sss_residual", math.nan),
        "orthonormality_error": c.get("orthonormality_error", math.nan),
        "min_force": c.get("min_force", math.nan),
        "seconds": float(seconds),
        "method": result.method,
        "flag": result.flag,
    }


def write_step(group, result: RigidityResult, record: Mapping[str, Any]) -> None:
    """Datasets and attributes of one step into an (empty) HDF5 group."""
    group.create_dataset("stable", data=result.stable)
    group.create_dataset("contacts", data=result.contacts.astype(np.int64).reshape(-1, 2))
    group.create_dataset("forces", data=result.forces)
    group.create_dataset("singular_values", data=result.singular_values)
    if result.sss is not None and result.counting_ok:
        group.create_dataset("sss", data=result.sss)
    for key, value in record.items():
        group.attrs[key] = value


def _table_array(records: list[Mapping[str, Any]]) -> np.ndarray:
    import h5py

    dtype = np.dtype(TABLE_FIELDS + [(name, h5py.string_dtype()) for name in STRING_FIELDS])
    table = np.zeros(len(records), dtype=dtype)
    for row, rec in zip(table, records):
        for name in dtype.names:
            row[name] = rec[name]
    return table


def _read_attrs(group) -> dict[str, Any]:
    out = {}
    for key, value in group.attrs.items():
        if isinstance(value, bytes):
            value = value.decode()
        elif isinstance(value, np.generic):
            value = value.item()
        out[key] = value
    return out


def _series_signature(series) -> str:
    """What a partial file must match to be resumed: the packing file's identity."""
    from jamming.io import canonical_json

    attrs = {k: v for k, v in dict(series.attrs).items()}
    return canonical_json(attrs)


def analyze_series(
    series,
    out_path: str | os.PathLike,
    record: Mapping[str, str],
    sss_max_delta_z: int,
    method: str = "auto",
    resume: bool = True,
    log=None,
) -> Path:
    """Analyse every ladder step of a packing series and write the ``rigidity_series`` file.

    ``series`` is what ``jamming.packings.ladder.load_series`` returns (``.table`` with columns k and
    P, ``.attrs``, ``.packing(k)``). Steps are appended to ``<out_path>.partial`` as they
    finish; a rerun after a crash resumes from it when it belongs to the same packing file
    and settings. The final file appears atomically and the partial file is removed.
    """
    import h5py

    if int(sss_max_delta_z) < 0:
        raise ValueError(f"sss_max_delta_z must be >= 0, got {sss_max_delta_z!r}")
    _choose_method(method, 0)
    table = series.table
    for column in ("k", "P"):
        if column not in table.columns:
            raise ValueError(
                f"packing series table has no column {column!r} (columns: {list(table.columns)})"
            )
    out_path = Path(out_path)
    partial = out_path.with_name(out_path.name + ".partial")
    signature = _series_signature(series)
    settings = f"sss_max_delta_z={int(sss_max_delta_z)};method={method}"
    if partial.exists():
        keep = False
        if resume:
            try:
                with h5py.File(partial, "r") as f:
                    keep = (
                        f.attrs.get("source_signature") == signature
                        and f.attrs.get("settings") == settings
                    )
            except OSError:
                keep = False
        if not keep:
            partial.unlink()
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(partial, "a") as part:
        part.attrs["source_signature"] = signature
        part.attrs["settings"] = settings
        steps = part.require_group("steps")
        for k, P in zip(table["k"].to_numpy(), table["P"].to_numpy()):
            name = step_name(k)
            if name in steps and steps[name].attrs.get("done", False):
                continue
            if name in steps:  # interrupted mid-write
                del steps[name]
            # The ladder's minimised packing is positions + positions_lo in longdouble.
            loader = getattr(series, "packing_extended", series.packing)
            positions, diameters, box_length = loader(int(k))
            start = time.perf_counter()
            result = analyze(
                positions, diameters, box_length, method=method,
                max_basis_delta_z=int(sss_max_delta_z), seed=int(k) & 0x7FFFFFFF,
            )
            seconds = time.perf_counter() - start
            rec = step_record(result, k, P, seconds)
            group = steps.create_group(name)
            write_step(group, result, rec)
            group.attrs["done"] = True
            part.flush()
            if log is not None:
                log(
                    f"step {name}: P={P:.4g} N_stable={result.n_stable}"
                    f" N_contacts={result.n_contacts} Delta Z={result.delta_z} rank={result.rank}"
                    f" sss={'yes' if rec['has_sss'] else 'no'} gap={result.sss_gap:.3g}"
                    f" {seconds:.2f}s" + (f" FLAG: {result.flag}" if result.flag else "")
                )
    with h5py.File(partial, "r") as part, hdf5_atomic(out_path, KIND, record) as out:
        for key, value in dict(series.attrs).items():
            if key in ("d", "N", "seed", "convention", "complete", "P_start", "n_per_decade"):
                out.attrs[key] = value
        out.attrs["sss_max_delta_z"] = int(sss_max_delta_z)
        out.attrs["method"] = method
        out.attrs["rank_rtol"] = RANK_RTOL
        records = []
        dst = out.create_group("steps")
        for k in table["k"].to_numpy():
            name = step_name(k)
            part.copy(part["steps"][name], dst, name=name)
            del dst[name].attrs["done"]
            records.append(_read_attrs(dst[name]))
        out.create_dataset("table", data=_table_array(records))
    partial.unlink()
    return out_path


@dataclass(frozen=True)
class RigiditySeries:
    """A ``rigidity_series`` file: ``.table`` (sorted by P), ``.attrs``, ``.step(k)``, ``.sss(k)``."""

    path: Path
    attrs: dict[str, Any]
    table: Any  # pandas.DataFrame

    def _group(self, f, k: int):
        name = step_name(k)
        if name not in f["steps"]:
            raise KeyError(f"{self.path}: no ladder step k={k} (group steps/{name})")
        return f["steps"][name]

    def step(self, k: int) -> dict[str, Any]:
        """Every dataset and attribute of step k (``sss`` is None where it was not stored)."""
        with open_hdf5(self.path, KIND) as f:
            g = self._group(f, k)
            out = _read_attrs(g)
            for name in ("stable", "contacts", "forces", "singular_values"):
                out[name] = g[name][()]
            out["sss"] = g["sss"][()] if "sss" in g else None
        return out

    def sss(self, k: int) -> np.ndarray | None:
        """The SSS basis F of step k, or None where Delta Z exceeded the scene's limit."""
        with open_hdf5(self.path, KIND) as f:
            g = self._group(f, k)
            return g["sss"][()] if "sss" in g else None


def load_rigidity(path: str | os.PathLike) -> RigiditySeries:
    """Read a ``rigidity_series`` file (raises FileFormatError for a foreign or broken one)."""
    import pandas as pd

    from jamming.io import FileFormatError

    path = Path(path)
    with open_hdf5(path, KIND) as f:
        if "table" not in f or "steps" not in f:
            raise FileFormatError(f"{path}: rigidity_series file without 'table' or 'steps'")
        raw = f["table"][()]
        attrs = _read_attrs(f)
    frame = pd.DataFrame({name: raw[name] for name in raw.dtype.names})
    for name in STRING_FIELDS:
        if name in frame:
            frame[name] = [v.decode() if isinstance(v, bytes) else str(v) for v in frame[name]]
    frame = frame.sort_values("P", kind="stable").reset_index(drop=True)
    return RigiditySeries(path, attrs, frame)
