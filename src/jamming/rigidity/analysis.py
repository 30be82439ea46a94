"""Rigidity of one packing or contact network: counting, SSS basis and their checks.

:func:`analyze` (a packing) and :func:`analyze_network` (pairs and normals) build R
(``jamming.rigidity.matrix``), take its rank, smallest singular values and the basis F
of ker(R^T) from one route of ``jamming.rigidity.kernel``, and check the counting
N_contact - rank(R) = Delta Z + 1 with rank(R) = d (N_stable - 1) (docs/science.md
section 3). With ``rank=False`` they stop before the kernel route: the Delta Z counting
and the checks of f* alone (``method`` "counting", ``rank`` -1, no singular values, no
F), a small fraction of the cost of a factorisation of K (docs/stages/rigidity.md).

Every result carries its checks: |R^T F|, |F^T F - I|, |R^T f*|/|f*| and
|f* - F F^T f*|/|f*| for the physical contact forces f*, and min f*. A packing whose
counting or checks fail gets a ``flag`` with the reason, never an error.

This module must not find contacts or rattlers (``jamming.packings.contacts``), move
particles, write files (``jamming.rigidity.series``) or compute force volumes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from jamming.rigidity.kernel import (
    DEFAULT_FACTORIZATION,
    FACTORIZATIONS,
    RANK_RTOL,
    choose_method,
    dense_kernel,
    sparse_kernel,
)
from jamming.rigidity.matrix import contact_network, rigidity_matrix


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
    rank: int  # numerical rank of R; -1 where it was not computed (counting only)
    singular_values: np.ndarray  # smallest nonzero singular values of R, ascending
    sigma_max: (
        float  # largest singular value of R (dense) or an upper bound (sparse); nan: counting only
    )
    sigma_zero_max: float  # largest "zero" singular value, ||R^T F||_2 (nan without F)
    sss: np.ndarray | None  # (n_c, Delta Z + 1) orthonormal basis of ker(R^T), or None
    method: str  # "dense", "sparse", or "counting" (no rank: ``rank=False``)
    factorization: str = ""  # the sparse route's factor of K ("multifrontal", "superlu")
    checks: dict[str, float] = field(default_factory=dict)
    flag: str = ""  # "" when the counting and every check hold, else the reasons

    @property
    def counting_ok(self) -> bool:
        """N_contact - rank(R) = Delta Z + 1 with rank(R) = d (N_stable - 1), Delta Z >= 0."""
        return self.n_stable > 0 and self.delta_z >= 0 and self.rank == self.d * (self.n_stable - 1)

    @property
    def n_min(self) -> int:
        return self.d * (self.n_stable - 1) + 1 if self.n_stable else 0

    @property
    def dz(self) -> float:
        """delta z = 2 Delta Z / N (the paper's definition, N counts rattlers too)."""
        return 2.0 * self.delta_z / self.n_particles

    @property
    def has_rank(self) -> bool:
        """Whether rank(R) was computed (False for a counting-only result)."""
        return self.rank >= 0

    @property
    def n_sss(self) -> int:
        """dim ker(R^T) = N_contact - rank(R); -1 where the rank was not computed."""
        return self.n_contacts - self.rank if self.has_rank else -1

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
                f"f* not in span(F): |f* - F F^T f*|/|f*| = {checks['span_error']:.2e}"
                f" > {tol.span:g}"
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
    factorization: str = DEFAULT_FACTORIZATION,
    rank: bool = True,
) -> RigidityResult:
    """Rigidity of one packing: contacts among stable particles, R, counting, SSS basis.

    ``positions`` may be longdouble (the ladder's ``packing_extended``): contacts and
    rattlers come from their float64 rounding, f* and the normals from the full precision.

    ``basis=False`` skips F (rank and singular values only), and so does a Delta Z above
    ``max_basis_delta_z`` (the scene's ``rigidity.sss_max_delta_z``). ``rank=False`` skips
    the kernel route altogether (no rank, singular values or F, whatever ``basis`` says):
    the counting alone, see :func:`analyze_network`. ``method`` is "auto"
    (dense SVD up to DENSE_MAX_COLUMNS columns of R, else sparse), "dense" or "sparse".
    ``seed`` fixes the random block of the sparse route, so a rerun gives the same F bitwise.
    ``factorization`` picks the sparse route's factor of K (``kernel.FACTORIZATIONS``); the
    positions order the multifrontal one by a geometric nested dissection.
    """
    network = contact_network(positions, diameters, box_length)
    coords = np.mod(np.asarray(positions, dtype=np.float64)[network.stable], float(box_length))
    return analyze_network(
        network.pairs,
        network.normals,
        network.stable,
        forces=network.forces,
        basis=basis,
        method=method,
        max_basis_delta_z=max_basis_delta_z,
        n_singular=n_singular,
        tolerances=tolerances,
        seed=seed,
        factorization=factorization,
        coords=coords,
        box_length=float(box_length),
        rank=rank,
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
    factorization: str = DEFAULT_FACTORIZATION,
    coords=None,
    box_length: float | None = None,
    rank: bool = True,
) -> RigidityResult:
    """Rigidity of a contact network given by its pairs (among ``stable`` particles) and normals.

    The counting assumes a periodic box: only the d translations are trivial zero modes, so
    a free framework (rotations) is flagged as floppy. ``forces`` (physical f*, optional)
    are checked for balance, positivity and membership of span(F). ``sss`` holds the basis
    of ker(R^T) whenever it was computed, with N_contact - rank(R) columns; it has the
    Delta Z + 1 columns of the contract exactly when ``counting_ok``. The sparse route gives
    no basis for a floppy network. ``coords`` (positions of the stable particles, in index
    order) with ``box_length`` only steer the multifrontal factor's ordering.

    ``rank=False`` is the counting alone: n_stable, n_contacts, Delta Z and the checks of
    f* (balance, positivity) exactly as the full analysis gives them, but no kernel route:
    ``method`` "counting", ``rank`` -1 (``n_sss`` -1), no singular values (``sigma_min``
    nan), ``sigma_max`` and ``sigma_zero_max`` nan, ``sss`` None, and so ``counting_ok``
    False. Its ``flag`` holds what it can judge (Delta Z < 0, the f* checks), never the
    missing rank.
    """
    if factorization not in FACTORIZATIONS:
        raise ValueError(
            f"factorization must be one of {', '.join(FACTORIZATIONS)}, got {factorization!r}"
        )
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
    counting_only = not rank  # the name ``rank`` is rank(R) below
    chosen = choose_method(method, R.shape[1])  # refuses a bad method also when counting
    if counting_only:
        chosen = "counting"
    common = dict(
        d=d,
        n_particles=stable.size,
        n_stable=n_stable,
        n_contacts=n_c,
        delta_z=delta_z,
        stable=stable,
        contacts=pairs,
        normals=normals,
        forces=forces,
        rigidity_matrix=R,
        method=chosen,
        factorization=factorization if chosen == "sparse" else "",
    )
    negative = f"Delta Z = {delta_z} < 0 (fewer contacts than N_min = {d * (n_stable - 1) + 1})"
    if n_stable == 0:
        return RigidityResult(
            **common,
            rank=-1 if counting_only else 0,
            singular_values=np.zeros(0),
            sigma_max=math.nan if counting_only else 0.0,
            sigma_zero_max=math.nan,
            sss=None,
            flag="no stable particles (not jammed)",
        )
    if counting_only:
        checks, reasons = _check_basis(R, None, forces, tol)
        return RigidityResult(
            **common,
            rank=-1,
            singular_values=np.zeros(0),
            sigma_max=math.nan,
            sigma_zero_max=math.nan,
            sss=None,
            checks=checks,
            flag="; ".join(([negative] if delta_z < 0 else []) + reasons),
        )
    if max_basis_delta_z is not None and delta_z > int(max_basis_delta_z):
        basis = False
    rng = np.random.default_rng(seed)
    if chosen == "dense":
        rank, nonzero, sigma_max, F = dense_kernel(R, basis, RANK_RTOL)
        nonzero = nonzero[: int(n_singular)]
        diagnostics: dict[str, float] = {}
    else:
        rank, nonzero, sigma_max, F, diagnostics = sparse_kernel(
            R,
            d,
            basis,
            int(n_singular),
            RANK_RTOL,
            rng,
            factorization=factorization,
            coords=coords,
            box_length=box_length,
        )
    reasons = []
    expected_rank = d * (n_stable - 1)
    if delta_z < 0:
        reasons.append(negative)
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
