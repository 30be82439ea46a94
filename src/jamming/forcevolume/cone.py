"""Cone preparation: from any constraint matrix C to the irredundant rows of {C x >= 0}.

Every method of the stage starts here (docs/science.md section 8): drop zero rows,
normalise, remove duplicates, project onto the row space (a cone that is not pointed
has the solid angle of its row-space part), find an interior direction u by an LP, cut
the cone at distance 1 along u (the cross-section Pi = {x : G x >= -1}) and keep only
the irredundant constraints (bounding-box screen, then Clarkson's LP per candidate with
ray shooting, HiGHS). Every later step costs in proportion to the kept rows, not the
input rows, so the reduction always comes first.

This module only prepares cones: it computes no solid angle and picks no method.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import linalg, optimize

from jamming.forcevolume.result import SolidAngleError


@dataclass(frozen=True)
class Cone:
    """Normalised constraint rows of a cone in its row space (rank r), plus bookkeeping."""

    rows: np.ndarray  # (m, r) unit rows, in the row space of the input
    k: int  # ambient dimension of the input
    rank: int  # r
    n_input: int
    n_zero: int

    @property
    def pointed(self) -> bool:
        return self.rank == self.k


def prepare_cone(C, zero_tol: float | None = None, rank_tol: float = 1e-10) -> Cone:
    """Validate C, normalise, remove duplicates, project onto the row space.

    Scaling a row does not change the cone, so each row is first divided by its largest
    absolute entry (then in [1, 2) times a power of two for any finite row): its norm is
    then computed without overflow (rows of 1e300) or underflow (rows of 1e-300), and a
    row is never judged by its size relative to the others. A zero row has no normal:
    with ``zero_tol`` None (the default) it is refused; with ``zero_tol`` = t >= 0 the
    rows whose largest absolute entry is <= t are dropped as constraints on nothing
    (``force_volume`` passes a rounding-level t, meaningful there because an orthonormal
    basis has a scale; t = 0 drops exactly zero rows, the constraint 0 >= 0).

    Raises ValueError, in one line naming the first offending row, for input that is not
    a finite 2-d array with at least one column, for a zero row when ``zero_tol`` is
    None, and for a ``zero_tol`` that is negative or not finite.
    """
    C = np.asarray(C, dtype=float)
    if C.ndim != 2 or C.shape[1] < 1:
        raise ValueError(f"C must be an (m, k) array with k >= 1, got shape {C.shape}")
    if not np.all(np.isfinite(C)):
        bad = np.flatnonzero(~np.all(np.isfinite(C), axis=1))
        raise ValueError(
            f"C contains NaN or infinite entries ({bad.size} rows, the first is row {bad[0]}):"
            " a constraint must be a finite vector"
        )
    if zero_tol is not None and not (math.isfinite(zero_tol) and zero_tol >= 0.0):
        raise ValueError(f"zero_tol must be None or a finite number >= 0, got {zero_tol!r}")
    m, k = C.shape
    scale = np.max(np.abs(C), axis=1) if m else np.zeros(0)
    if zero_tol is None and np.any(scale == 0.0):
        bad = np.flatnonzero(scale == 0.0)
        raise ValueError(
            f"row {bad[0]} of C is zero ({bad.size} zero rows): a constraint needs a"
            " nonzero normal (drop it, or pass zero_tol=0 to drop zero rows)"
        )
    keep = scale > (zero_tol or 0.0)
    rows = C[keep] / scale[keep, None]  # entries in [-1, 1], one of them +-1
    rows /= np.linalg.norm(rows, axis=1)[:, None]  # norms in [1, sqrt(k)]
    if rows.shape[0] > 1:
        # Duplicated contacts (or rows equal after normalisation) add nothing.
        _, first = np.unique(np.round(rows, 13), axis=0, return_index=True)
        rows = rows[np.sort(first)]
    rank = 0
    if rows.shape[0]:
        _, s, vt = np.linalg.svd(rows, full_matrices=False)
        rank = int(np.sum(s > rank_tol * s[0]))
        if rank < k:
            rows = rows @ vt[:rank].T
            rows /= np.linalg.norm(rows, axis=1)[:, None]
    return Cone(rows=rows, k=k, rank=rank, n_input=m, n_zero=int(m - keep.sum()))


def interior_direction(rows: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit u maximising min_c a_c . z over |z|_inf <= 1; returns (u, margin min_c a_c . u).

    margin <= 0 means the cone has an empty interior (V = 0).
    """
    m, r = rows.shape
    cost = np.zeros(r + 1)
    cost[-1] = -1.0
    a_ub = np.hstack([-rows, np.ones((m, 1))])
    bounds = [(-1.0, 1.0)] * r + [(None, 1.0)]
    res = optimize.linprog(cost, A_ub=a_ub, b_ub=np.zeros(m), bounds=bounds, method="highs")
    if res.status != 0:
        raise SolidAngleError(f"interior-direction LP failed: {res.message}")
    z = res.x[:r]
    nz = np.linalg.norm(z)
    if res.x[-1] <= 0 or nz == 0:
        return np.zeros(r), 0.0
    u = z / nz
    return u, float(np.min(rows @ u))


def slice_coordinates(rows: np.ndarray, u: np.ndarray):
    """Cross-section at distance 1 along u: Pi = {x in R^(r-1) : G x >= -1}; returns (G, U)."""
    U = linalg.null_space(u[None, :])
    G = (rows @ U) / (rows @ u)[:, None]
    return G, U


def _bounding_box(G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact axis-aligned bounding box of Pi = {x : G x >= -1} (2 (r-1) LPs).

    The variables are free: artificial bounds as large as 1e12 made HiGHS fail on
    pinched cones (status "unknown" on about one packing step in four at Delta Z ~ 10).
    A pointed cone has a bounded cross-section; an unbounded LP means it is not pointed.
    """
    m, dim = G.shape
    lo = np.empty(dim)
    hi = np.empty(dim)
    for i in range(dim):
        for sign, store in ((1.0, lo), (-1.0, hi)):
            c = np.zeros(dim)
            c[i] = sign
            res = optimize.linprog(c, A_ub=-G, b_ub=np.ones(m), bounds=(None, None), method="highs")
            if res.status == 3:
                raise SolidAngleError(
                    "cross-section is unbounded: the cone is numerically not pointed"
                )
            if res.status != 0:
                raise SolidAngleError(f"bounding-box LP failed: {res.message}")
            store[i] = res.x[i]
    return lo, hi


def reduce_constraints(G: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, dict]:
    """Indices of the irredundant constraints of Pi = {x : G x >= -1} (0 is interior).

    Box screen (a row that holds with margin on the exact bounding box is implied), then
    Clarkson's algorithm: an LP per surviving candidate against the kept set, and when
    the candidate is violated at the LP optimum x*, the row first hit by the ray 0 -> x*
    is a facet and is kept. Total LPs ~ candidates + facets, each over the kept rows only.
    """
    m, dim = G.shape
    info: dict[str, Any] = {"n_rows": m}
    if m <= dim + 1:
        # At most dim + 1 rows bound a (dim)-polytope: all are facets when it is bounded.
        info.update(n_candidates=m, n_lps=0)
        return np.arange(m), info
    lo, hi = _bounding_box(G)
    box_min = np.minimum(G * lo, G * hi).sum(axis=1)
    candidates = np.flatnonzero(box_min <= -1.0 + tol)
    info["n_candidates"] = int(candidates.size)
    center = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo) * 1.25 + 1e-9 * (1.0 + np.abs(center))
    bounds = list(zip(center - half, center + half))
    Gc = G[candidates]
    order = np.argsort(box_min[candidates], kind="stable")
    kept: list[int] = []
    kept_set: set[int] = set()
    n_lps = 0
    for c in order:
        if c in kept_set:
            continue
        for _ in range(candidates.size + 1):
            if kept:
                res = optimize.linprog(
                    Gc[c], A_ub=-Gc[kept], b_ub=np.ones(len(kept)), bounds=bounds, method="highs"
                )
                n_lps += 1
                if res.status != 0:
                    raise SolidAngleError(f"redundancy LP failed: {res.message}")
                x, val = res.x, float(res.fun)
            else:
                x = np.where(Gc[c] > 0, center - half, center + half)
                val = float(Gc[c] @ x)
            if val >= -1.0 - tol:
                # Implied by the kept rows (or only touching Pi in a lower-dimensional
                # face, i.e. weakly redundant): drop it. The enlarged box keeps a true
                # facet's optimum strictly below -1.
                break
            s = Gc @ x
            hit = s < 0
            t = np.full(s.shape, np.inf)
            t[hit] = -1.0 / s[hit]
            j = int(np.argmin(t))
            if j == c or j in kept_set or t[c] <= t[j] * (1 + 1e-12):
                kept.append(int(c))
                kept_set.add(int(c))
                break
            kept.append(j)
            kept_set.add(j)
    info["n_lps"] = n_lps
    return np.sort(candidates[np.array(kept, dtype=int)]), info


@dataclass(frozen=True)
class ReducedCone:
    cone: Cone
    rows: np.ndarray  # irredundant unit rows (m_irr, r)
    u: np.ndarray  # interior direction
    margin: float
    G: np.ndarray  # cross-section rows of the irredundant constraints
    U: np.ndarray
    diagnostics: dict


def reduce_cone(cone: Cone, interior_tol: float = 1e-10, reduce: bool = True) -> ReducedCone | None:
    """Interior direction and irredundant rows; None when the interior is empty."""
    t0 = time.perf_counter()
    u, margin = interior_direction(cone.rows)
    if margin <= interior_tol:
        return None
    G, U = slice_coordinates(cone.rows, u)
    t1 = time.perf_counter()
    if reduce:
        idx, info = reduce_constraints(G)
    else:
        idx, info = np.arange(G.shape[0]), {"n_rows": G.shape[0], "skipped": True}
    diagnostics = {
        "interior_margin": margin,
        "n_irredundant": int(idx.size) if reduce else None,
        "reduction": info,
        "seconds_interior": t1 - t0,
        "seconds_reduce": time.perf_counter() - t1,
    }
    return ReducedCone(cone, cone.rows[idx], u, margin, G[idx], U, diagnostics)
