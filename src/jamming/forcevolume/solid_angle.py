"""The dispatcher: ``solid_angle`` (any constraint matrix) and ``force_volume`` (an SSS basis).

Methods (docs/science.md section 8 has the measurements behind them):

- ``exact``: prepare and reduce the cone (``jamming.forcevolume.cone``), then the arc
  (k = 2), the Van Oosterom-Strackee fan (k = 3), Botev for a simplicial cone at any k
  (``jamming.forcevolume.exact``), else triangulation + Grundmann-Moeller cubature
  (``jamming.forcevolume.cubature``). Refuses (``ExactRefused``) over its budgets.
- ``montecarlo``: plain Gaussian sampling; raises ``InsufficientHits`` when it saw too
  few hits to give a number (never a silent 0).
- ``rare_event``: ``jamming.forcevolume.rare_event.log_cone_probability`` (tempered
  SMC), for exponentially small probabilities where the hull cannot go.
- ``auto``: exact where it is cheap (simplicial cones, k <= 3, or k <= auto_exact_max_dim
  within the budgets), the rare-event method beyond.

A cone that is not pointed (rank C < k) has a lineality space; its solid angle is still
well defined and equals that of the cone in the row space of C (the Gaussian factorises),
which is what is computed; the result says so (``diagnostics['pointed'] = False``) and a
warning is issued. An empty interior gives V = 0, log V = -inf, reported as such.

This module must not touch files, and it knows nothing about packings beyond requiring
an orthonormal SSS basis.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from typing import Any

import numpy as np
from scipy import special

from jamming.forcevolume.cone import ReducedCone, prepare_cone, reduce_cone
from jamming.forcevolume.cubature import triangulated_log_p
from jamming.forcevolume.exact import arc_log_p, polygon_log_p, simplicial_log_p
from jamming.forcevolume.result import (
    ExactRefused,
    InsufficientHits,
    SolidAngleResult,
    make_result,
)

METHODS = ("auto", "exact", "montecarlo", "rare_event")
# Rows of an orthonormal SSS basis at or below this are rounding noise (force_volume).
ZERO_ROW_TOL = 1e-12
# Largest k at which the rare-event route first reduces the rows by LPs (see solid_angle).
REDUCE_MAX_DIM = 12

_EXACT_DEFAULTS = {
    "max_dim": 10,
    "max_ray_bound": 1e9,
    "max_rays": 200_000,
    "max_simplices": 1_000_000,
    "max_refinements": 40,
    "max_cubature_pieces": 3_000_000,
    "piece_rtol": 1e-4,
    "force_botev_pieces": False,
    "orthant_samples": 20_000,
    "time_budget": 300.0,
    "memory_budget_mb": 8000,
    "inprocess_max_points": 400,
}


def _exact(red: ReducedCone, rng, opts: dict, start: float) -> tuple[float, float, dict, bool]:
    r = red.cone.rank
    m = red.rows.shape[0]
    if r == 2:
        return arc_log_p(red.rows), 0.0, {"route": "arc"}, True
    if r == 3:
        return polygon_log_p(red), 0.0, {"route": "van_oosterom_strackee"}, True
    if m == r:
        lp, rel, diag, ok = simplicial_log_p(red.rows, opts["orthant_samples"], rng)
        return lp, rel, {"route": "simplicial_botev", **diag}, ok
    lp, se, diag, ok = triangulated_log_p(red, rng, opts, start)
    return lp, se, {"route": "triangulation_gm", **diag}, ok


def _montecarlo(red_rows: np.ndarray, rng, n_samples: int, min_hits: int, chunk: int = 100_000):
    m, r = red_rows.shape
    hits = 0
    done = 0
    while done < n_samples:
        n = min(chunk, n_samples - done)
        z = rng.standard_normal((n, r))
        hits += int(np.count_nonzero(np.all(z @ red_rows.T >= 0, axis=1)))
        done += n
    if hits < min_hits:
        # One-sided 95% bound on P from the observed hits (3/n for zero hits).
        upper = special.gammaincinv(hits + 1, 0.95) / n_samples
        raise InsufficientHits(
            f"montecarlo: only {hits} of {n_samples} samples fell in the cone (need >= {min_hits}); "
            f"P < {upper:.3g} at 95%; use method='rare_event' or 'exact'",
            hits,
            n_samples,
            math.log(upper),
        )
    p = hits / n_samples
    return math.log(p), math.sqrt((1 - p) / (p * n_samples)), {"hits": hits, "n_samples": n_samples}


def _rare_event(red_rows: np.ndarray, rng, opts: dict):
    # imported on first use: it brings in numba, which the exact routes do not need
    from jamming.forcevolume.rare_event import log_cone_probability

    res = log_cone_probability(red_rows, rng, **opts)
    diag = {
        "n_levels": np.asarray(res.n_levels).tolist(),
        "run_log_p": np.asarray(res.run_log_p, dtype=float).tolist(),
        "rare_event": dict(res.diagnostics or {}),
    }
    return float(res.log_p), float(res.log_stderr), diag, bool(res.converged)


def solid_angle(
    C,
    method: str = "auto",
    rng: np.random.Generator | int | None = None,
    **options: Any,
) -> SolidAngleResult:
    """Area on S^(k-1) of {x in R^k : C x >= 0}, for any (m, k) matrix C.

    options (all optional):
      exact: max_dim (10), max_ray_bound (1e9, McMullen bound on the rays), max_rays
        (2e5), max_simplices (1e6), piece_rtol (1e-4: pieces where cubature degrees 7
        and 5 differ more are bisected), max_refinements (40), max_cubature_pieces
        (3e6), force_botev_pieces (False: Botev on every piece instead, for
        validation), orthant_samples (20000), time_budget (300 s: Qhull runs in a child
        process killed at the budget), memory_budget_mb (8000, for that child),
        inprocess_max_points (400: smaller hulls run in-process);
      montecarlo: n_samples (default 1e6), min_hits (default 20);
      rare_event: n_particles, n_runs, and any keyword of
        ``jamming.forcevolume.rare_event.log_cone_probability``;
      auto: auto_exact_max_dim (default 7: exact triangulation up to k = 7);
      reduce (default True): reduce to irredundant rows before montecarlo/rare_event
        (rare_event and auto only while k <= reduce_max_dim, default 12, or m <= 4 k:
        beyond, the LPs cost more than the estimator saves, and it runs on every
        unique row);
      zero_tol (default None: a zero row is refused with ValueError): rows whose largest
        absolute entry is <= zero_tol are dropped as zero. Rows are never compared with
        each other: scaling a row does not change the cone, so a row of 1e-13 next to
        rows of 1 is a constraint like any other.

    Raises ValueError for bad input, ExactRefused when the exact method is over budget
    or Qhull fails, InsufficientHits when Monte Carlo saw too few hits.
    """
    start = time.perf_counter()
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    rng = np.random.default_rng(rng)
    exact_opts = {key: options.pop(key, val) for key, val in _EXACT_DEFAULTS.items()}
    mc_samples = int(options.pop("n_samples", 1_000_000))
    min_hits = int(options.pop("min_hits", 20))
    auto_exact_max_dim = int(options.pop("auto_exact_max_dim", 7))
    do_reduce = bool(options.pop("reduce", True))
    reduce_max_dim = int(options.pop("reduce_max_dim", REDUCE_MAX_DIM))
    zero_tol = options.pop("zero_tol", None)
    zero_tol = None if zero_tol is None else float(zero_tol)
    rare_opts = options  # whatever is left goes to the rare-event sampler
    if method != "rare_event" and method != "auto" and rare_opts:
        raise ValueError(f"unknown options for method={method!r}: {sorted(rare_opts)}")

    cone = prepare_cone(C, zero_tol=zero_tol)
    k = cone.k
    diag: dict[str, Any] = {
        "k": k,
        "rank": cone.rank,
        "pointed": cone.pointed,
        "n_rows": cone.n_input,
        "n_zero_rows": cone.n_zero,
        "n_unique_rows": int(cone.rows.shape[0]),
    }
    if cone.rows.shape[0] and not cone.pointed:
        diag["lineality_dim"] = k - cone.rank
        warnings.warn(
            f"solid_angle: the cone is not pointed (rank {cone.rank} < k = {k}); its solid "
            f"angle is computed in the {cone.rank}-dimensional row space",
            stacklevel=2,
        )
    # Trivial cones: no constraints (the whole space), or a rank-1 row space.
    if cone.rows.shape[0] == 0:
        return make_result(
            0.0, 0.0, k, "closed_form", start, True, {**diag, "route": "whole_space"}
        )
    if cone.rank == 1:
        signs = np.sign(cone.rows[:, 0])
        if np.all(signs == signs[0]):
            res = make_result(
                math.log(0.5), 0.0, k, "closed_form", start, True, {**diag, "route": "half_space"}
            )
            if k == 1:  # Delta Z = 0: one point of S^0, exactly 1 (not 2 * 0.5 in floating point)
                res = dataclasses.replace(res, value=1.0, log_value=0.0, stderr=0.0, log_stderr=0.0)
            return res
        return make_result(
            -np.inf,
            0.0,
            k,
            "closed_form",
            start,
            True,
            {**diag, "route": "empty", "empty_interior": True},
        )

    # The LP reduction costs ~ m k^2 per candidate row and the rare-event estimator only
    # ~ m k per sweep: above reduce_max_dim the reduction costs more than it saves
    # (5 s to save 1.3 s at Delta Z = 32, N = 256; minutes to save half of a minute at
    # Delta Z = 100, N = 1024), so the estimator runs on every (unique) row there.
    # With few rows per dimension (closed-form test cones, m <= 4 k) the LPs are cheap and
    # the reduced cone is often simplicial (Botev), so those are reduced at any k.
    small = cone.rank <= reduce_max_dim or cone.rows.shape[0] <= 4 * cone.rank
    if method == "exact":
        reduce_rows = True
    elif method == "auto":
        reduce_rows = small or cone.rank <= auto_exact_max_dim
    elif method == "rare_event":
        reduce_rows = do_reduce and small
    else:
        reduce_rows = do_reduce
    red = reduce_cone(cone, reduce=reduce_rows)
    if red is None:
        return make_result(
            -np.inf,
            0.0,
            k,
            "closed_form",
            start,
            True,
            {**diag, "route": "empty", "empty_interior": True},
        )
    diag.update(red.diagnostics)
    diag["simplicial"] = red.rows.shape[0] == cone.rank if reduce_rows else None

    chosen = method
    if method == "auto":
        cheap = cone.rank <= 3 or bool(diag["simplicial"]) or cone.rank <= auto_exact_max_dim
        chosen = "exact" if cheap else "rare_event"
        if chosen == "exact":
            try:
                lp, lse, d2, ok = _exact(red, rng, exact_opts, start)
                return make_result(lp, lse, k, "exact", start, ok, {**diag, **d2})
            except ExactRefused as exc:
                diag["exact_refused"] = str(exc)
                chosen = "rare_event"

    if chosen == "exact":
        lp, lse, d2, ok = _exact(red, rng, exact_opts, start)
    elif chosen == "montecarlo":
        lp, lse, d2 = _montecarlo(red.rows, rng, mc_samples, min_hits)
        ok = True
    else:
        lp, lse, d2, ok = _rare_event(red.rows, rng, {"interior": red.u, **rare_opts})
        if not ok:
            warnings.warn("solid_angle: the rare-event estimate did not converge", stacklevel=2)
    return make_result(lp, lse, k, chosen, start, ok, {**diag, **d2})


def force_volume(
    F,
    method: str = "auto",
    rng: np.random.Generator | int | None = None,
    orthonormal_tol: float = 1e-8,
    **options: Any,
) -> SolidAngleResult:
    """Force volume V_f of an SSS basis F (n_contacts x (Delta Z + 1)) = solid_angle(F).

    V_f changes under a non-orthogonal change of basis, so F must be orthonormal: if
    ``|F^T F - I| > orthonormal_tol`` it is orthonormalised (QR) with a warning.
    An orthonormal basis has a scale (its columns have unit norm), so here a row whose
    largest entry is at rounding level (``zero_tol``, default ``ZERO_ROW_TOL`` = 1e-12)
    is a contact that carries no force in any state of self stress: it constrains
    nothing and is dropped (normalising rounding noise would add a random wall).
    Raises ValueError when F is not a full-column-rank (n, k) array.
    """
    F = np.asarray(F, dtype=float)
    if F.ndim != 2 or F.shape[1] < 1 or F.shape[0] < F.shape[1]:
        raise ValueError(
            f"F must be an (n_contacts, Delta Z + 1) array with n >= k >= 1, got shape {F.shape}"
        )
    if not np.all(np.isfinite(F)):
        raise ValueError("F contains NaN or infinite entries")
    gram_err = float(np.max(np.abs(F.T @ F - np.eye(F.shape[1]))))
    if gram_err > orthonormal_tol:
        q, rr = np.linalg.qr(F)
        dr = np.abs(np.diag(rr))
        if dr.min() <= 1e-10 * dr.max():
            raise ValueError("F does not have full column rank: it is not a basis of the SSS space")
        warnings.warn(
            f"force_volume: F is not orthonormal (max |F^T F - I| = {gram_err:.2e}); "
            "orthonormalising it (V_f depends on the subspace only through an orthonormal basis)",
            stacklevel=2,
        )
        F = q
    options.setdefault("zero_tol", ZERO_ROW_TOL)
    res = solid_angle(F, method=method, rng=rng, **options)
    res.diagnostics["orthonormal_error"] = gram_err
    return res
