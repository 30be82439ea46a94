"""Force volume V_f: the solid angle of a polyhedral cone, by several honest methods.

V_f (SCIENCE.md section 4) is the area on the unit sphere S^(k-1) of the cone
``K = {x in R^k : C x >= 0}``; for the force volume C = F, an orthonormal basis of the
states of self stress (k = Delta Z + 1). Equivalently ``V = |S^(k-1)| Prob(C z >= 0)``
for z ~ N(0, I_k). Everything is computed and returned in log space, because V_f is
exponentially small in Delta Z (e^-80 at Delta Z ~ 12 for pinched cones).

Methods (see the force-volume methods study summarised in README.md (Force volume) for the measurements behind them):

- ``exact``: the paper's protocol made scalable. Drop zero rows, normalise, find an
  interior direction (LP), reduce to the irredundant constraints (bounding-box screen,
  then Clarkson's LP-per-candidate with ray shooting, HiGHS), then:
  k = 2 arc; k = 3 fan of Van Oosterom-Strackee triangles; a simplicial cone at any k
  goes to Botev's minimax-tilted orthant probability (``jamming.forcevolume.orthant``); otherwise
  the extreme rays come from Qhull on the polar of the cross-section, the cross-section
  is triangulated and the gnomonic density (1 + |x|^2)^(-k/2) is integrated on every
  simplex by Grundmann-Moeller cubature (degree 7, degree 5 as the error estimate;
  pieces where they disagree are bisected until they agree: wide cones have large
  pieces; Botev per piece, which fails silently on slivers, is only a validation
  option). Refuses (``ExactRefused``) when the
  hull or triangulation would exceed its dimension / size / time budget, or when Qhull
  fails on precision, instead of hanging or returning garbage.
- ``montecarlo``: plain Gaussian sampling; raises ``InsufficientHits`` when it saw too
  few hits to give a number (never a silent 0).
- ``rare_event``: ``jamming.forcevolume.rare_event.log_cone_probability`` (tempered SMC),
  for exponentially small probabilities where the hull cannot go.
- ``auto``: exact where it is cheap (simplicial cones, k <= 3, or k <= auto_exact_max_dim
  within the budgets), the rare-event method beyond.

A cone that is not pointed (rank C < k) has a lineality space; its solid angle is still
well defined and equals that of the cone in the row space of C (the Gaussian factorises),
which is what is computed; the result says so (``diagnostics['pointed'] = False``) and a
warning is issued. An empty interior gives V = 0, log V = -inf, reported as such.

The series driver at the end (``forcevolume_series``, ``load_forcevolume``) applies this
to every ladder step of a rigidity series and reads/writes the ``forcevolume_series`` CSV
of docs/CONTRACTS.md through ``jamming.io``. Apart from that this module must not touch
files, and it knows nothing about packings beyond requiring an orthonormal SSS basis.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from scipy import linalg, optimize, special
from scipy.spatial import ConvexHull, QhullError

from jamming.forcevolume.orthant import orthant_probability

METHODS = ("auto", "exact", "montecarlo", "rare_event")


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class SolidAngleResult:
    """Solid angle V of a cone on S^(k-1), with its uncertainty.

    ``value`` may underflow to 0 where ``log_value`` is still right: use ``log_value``.
    ``stderr`` is the standard error of ``value``; ``log_stderr`` that of ``log_value``
    (= relative error of ``value``). For exact closed forms both are 0; for the exact
    triangulation they are a quadrature error estimate; for Botev, Monte Carlo and the
    rare-event method they are statistical. ``converged`` is False when the method ran
    but its own checks say the number is not to be trusted.
    """

    value: float
    log_value: float
    stderr: float
    log_stderr: float
    method: str
    seconds: float
    converged: bool = True
    diagnostics: dict = field(default_factory=dict)


class SolidAngleError(RuntimeError):
    """A method could not produce a trustworthy number for this cone."""


class ExactRefused(SolidAngleError):
    """The exact method would exceed its budget, or Qhull failed."""


class InsufficientHits(SolidAngleError):
    """Plain Monte Carlo saw too few samples inside the cone to give a number."""

    def __init__(self, message: str, hits: int, n_samples: int, log_upper_bound: float):
        super().__init__(message)
        self.hits = hits
        self.n_samples = n_samples
        self.log_upper_bound = log_upper_bound


def log_sphere_area(k: int) -> float:
    """log |S^(k-1)| = log 2 + (k/2) log pi - lgamma(k/2), the area of the unit sphere in R^k."""
    return math.log(2.0) + 0.5 * k * math.log(math.pi) - math.lgamma(0.5 * k)


def _result(log_p, log_stderr, k, method, start, converged=True, diagnostics=None):
    """Build a result from log P (Gaussian probability) and the SE of log P."""
    log_v = log_p + log_sphere_area(k) if np.isfinite(log_p) else -np.inf
    value = math.exp(log_v) if log_v > -745.0 else 0.0
    return SolidAngleResult(
        value=value,
        log_value=float(log_v),
        stderr=float(value * log_stderr),
        log_stderr=float(log_stderr),
        method=method,
        seconds=time.perf_counter() - start,
        converged=bool(converged),
        diagnostics=dict(diagnostics or {}),
    )


# ---------------------------------------------------------------- cone preparation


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


def prepare_cone(C, zero_tol: float = 1e-12, rank_tol: float = 1e-10) -> Cone:
    """Validate C, drop zero rows, normalise, remove duplicates, project onto the row space.

    Raises ValueError for input that is not a finite 2-d array with at least one column.
    """
    C = np.asarray(C, dtype=float)
    if C.ndim != 2 or C.shape[1] < 1:
        raise ValueError(f"C must be an (m, k) array with k >= 1, got shape {C.shape}")
    if not np.all(np.isfinite(C)):
        raise ValueError("C contains NaN or infinite entries")
    m, k = C.shape
    norms = np.linalg.norm(C, axis=1)
    scale = norms.max() if m else 0.0
    keep = norms > zero_tol * scale if scale > 0 else np.zeros(m, dtype=bool)
    rows = C[keep] / norms[keep, None]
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
    """Exact axis-aligned bounding box of Pi = {x : G x >= -1} (2 (r-1) LPs)."""
    m, dim = G.shape
    lo = np.empty(dim)
    hi = np.empty(dim)
    big = 1e12
    for i in range(dim):
        for sign, store in ((1.0, lo), (-1.0, hi)):
            c = np.zeros(dim)
            c[i] = sign
            res = optimize.linprog(
                c, A_ub=-G, b_ub=np.ones(m), bounds=[(-big, big)] * dim, method="highs"
            )
            if res.status != 0:
                raise SolidAngleError(f"bounding-box LP failed: {res.message}")
            store[i] = res.x[i]
    if np.any(np.abs(lo) > 0.5 * big) or np.any(np.abs(hi) > 0.5 * big):
        raise SolidAngleError("cross-section is unbounded: the cone is numerically not pointed")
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
        "n_irredundant": int(idx.size),
        "reduction": info,
        "seconds_interior": t1 - t0,
        "seconds_reduce": time.perf_counter() - t1,
    }
    return ReducedCone(cone, cone.rows[idx], u, margin, G[idx], U, diagnostics)


# --------------------------------------------------------------- exact: closed forms


def _arc_log_p(rows: np.ndarray) -> float:
    """k = 2, two irredundant unit normals: the cone's angle is pi - angle(a1, a2)."""
    cos = float(np.clip(rows[0] @ rows[1], -1.0, 1.0))
    angle = math.pi - math.acos(cos)
    return math.log(angle) - math.log(2.0 * math.pi) if angle > 0 else -np.inf


def van_oosterom_strackee(r1, r2, r3) -> np.ndarray:
    """Solid angle of the spherical triangle with unit vertices r1, r2, r3 (rows of arrays).

    tan(Omega/2) = |det[r1 r2 r3]| / (1 + r1.r2 + r2.r3 + r3.r1); atan2 keeps Omega > pi right.
    """
    r1, r2, r3 = (np.atleast_2d(r) for r in (r1, r2, r3))
    num = np.abs(np.einsum("ij,ij->i", r1, np.cross(r2, r3)))
    den = 1.0 + np.einsum("ij,ij->i", r1, r2) + np.einsum("ij,ij->i", r2, r3) + np.einsum("ij,ij->i", r3, r1)
    return 2.0 * np.arctan2(num, den)


def _polygon_log_p(red: ReducedCone) -> float:
    """k = 3: vertices of the cross-section polygon, fan of VOS triangles around u."""
    verts = _cross_section_vertices(red.G)
    angles = np.arctan2(verts[:, 1], verts[:, 0])
    verts = verts[np.argsort(angles)]
    rays = red.u[None, :] + verts @ red.U.T
    rays /= np.linalg.norm(rays, axis=1)[:, None]
    nxt = np.roll(rays, -1, axis=0)
    axis = np.broadcast_to(red.u, rays.shape)
    omega = float(van_oosterom_strackee(axis, rays, nxt).sum())
    return math.log(omega) - math.log(4.0 * math.pi)


def _cross_section_vertices(G: np.ndarray) -> np.ndarray:
    """Vertices of Pi = {x : G x >= -1} as the facets of its polar conv(-G) (Qhull)."""
    hull = ConvexHull(-G)
    normals, offsets = hull.equations[:, :-1], hull.equations[:, -1]
    if np.any(offsets >= 0):
        raise ExactRefused("cross-section polar hull does not contain the origin (numerical)")
    verts = normals / (-offsets)[:, None]
    # Facets that Qhull did not merge can repeat a vertex; drop repeats.
    scale = max(1.0, float(np.abs(verts).max()))
    _, first = np.unique(np.round(verts / scale, 10), axis=0, return_index=True)
    return verts[np.sort(first)]


def _simplicial_log_p(rows: np.ndarray, n_samples: int, rng) -> tuple[float, float, dict, bool]:
    """Gaussian measure of {A z >= 0}, A square invertible: orthant probability of A A^T."""
    sigma = rows @ rows.T
    sigma = 0.5 * (sigma + sigma.T)
    res = orthant_probability(sigma, n_samples=n_samples, rng=rng)
    diag = {
        "orthant_log_upper_bound": res.log_upper_bound,
        "orthant_converged": res.converged,
        "orthant_seconds": res.seconds,
        **{f"orthant_{k}": v for k, v in res.diagnostics.items() if k != "perm"},
    }
    return res.log_p, res.rel_stderr, diag, res.converged


# ------------------------------------------------- exact: triangulation + cubature


def grundmann_moeller_rule(dim: int, s: int) -> tuple[np.ndarray, np.ndarray]:
    """Grundmann-Moeller rule of degree 2s+1 on a dim-simplex: barycentric points, weights.

    Weights sum to 1 (multiply by the simplex volume). Some weights are negative.
    """
    d = 2 * s + 1
    points, weights = [], []
    for i in range(s + 1):
        w = (-1) ** i * 2.0 ** (-2 * s) * (d + dim - 2 * i) ** d / (
            math.factorial(i) * math.factorial(d + dim - i)
        )
        w *= math.factorial(dim)  # normalise to volume 1
        for beta in _compositions(s - i, dim + 1):
            points.append((2.0 * np.array(beta) + 1.0) / (d + dim - 2 * i))
            weights.append(w)
    return np.array(points), np.array(weights)


def _compositions(total: int, parts: int):
    """All tuples of `parts` nonnegative ints summing to `total`."""
    if parts == 1:
        yield (total,)
        return
    for first in range(total + 1):
        for rest in _compositions(total - first, parts - 1):
            yield (first,) + rest


def _ub_theorem_vertices(m: int, dim: int) -> float:
    """McMullen's upper bound on the number of vertices of a dim-polytope with m facets."""
    if m <= dim:
        return float(m)
    h = dim // 2
    return float(math.comb(m - (dim + 1) // 2, h) + math.comb(m - h - 1, (dim + 1) // 2 - 1))


def _triangulated_log_p(red: ReducedCone, rng, opts: dict, start: float):
    """Non-simplicial cone, k >= 4: Qhull rays, coned triangulation, GM cubature per piece."""
    r = red.cone.rank
    dim = r - 1
    m = red.rows.shape[0]
    diag: dict[str, Any] = {}
    if r > opts["max_dim"]:
        raise ExactRefused(
            f"exact: dimension k={r} exceeds max_dim={opts['max_dim']} (Qhull is impractical "
            "beyond ~10 dimensions); use method='rare_event'"
        )
    bound = _ub_theorem_vertices(m, dim)
    diag["ray_upper_bound"] = bound
    if bound > opts["max_ray_bound"]:
        raise ExactRefused(
            f"exact: {m} facets in dimension {dim} allow up to {bound:.3g} extreme rays "
            f"(> max_ray_bound={opts['max_ray_bound']:.3g}); use method='rare_event'"
        )
    try:
        verts = _guarded(_cross_section_vertices, red.G, start, opts, "the extreme rays")
    except QhullError as exc:
        raise ExactRefused(f"exact: Qhull failed on the extreme rays: {str(exc).splitlines()[0]}") from None
    diag["n_rays"] = int(verts.shape[0])
    if verts.shape[0] > opts["max_rays"]:
        raise ExactRefused(f"exact: {verts.shape[0]} extreme rays exceed max_rays={opts['max_rays']}")
    _check_time(start, opts, "after the ray enumeration")
    try:
        simplices = _guarded(_hull_simplices, verts, start, opts, "the triangulation")
    except QhullError as exc:
        raise ExactRefused(f"exact: Qhull failed on the triangulation: {str(exc).splitlines()[0]}") from None
    diag["n_simplices"] = int(simplices.shape[0])
    if simplices.shape[0] > opts["max_simplices"]:
        raise ExactRefused(
            f"exact: {simplices.shape[0]} simplices exceed max_simplices={opts['max_simplices']}"
        )
    _check_time(start, opts, "after the triangulation")

    pieces = np.concatenate([verts[simplices], np.zeros((simplices.shape[0], 1, dim))], axis=1)
    if opts["force_botev_pieces"]:
        log_v, log_se, ok, info = _botev_pieces(pieces, red, rng, opts, start)
    else:
        log_v, log_se, info = _adaptive_cubature(pieces, r, opts, start)
        ok = True
    diag.update(info)
    return log_v - log_sphere_area(r), log_se, diag, ok


def _gm_pieces(P: np.ndarray, rules, k: int):
    """log integral (degree 7), log |Q7 - Q5| and log(volume * max density) of simplices P.

    P is (n, dim + 1, dim): the vertices of each simplex in the cross-section.
    """
    (b7, w7), (b5, w5) = rules
    n, _, dim = P.shape
    log_fact = math.lgamma(dim + 1)
    out = np.empty((3, n))
    chunk = max(1, int(2e6 // (b7.shape[0] * dim)))
    for a in range(0, n, chunk):
        Q = P[a : a + chunk]
        _, logdet = np.linalg.slogdet(Q[:, 1:] - Q[:, :1])
        logvol = logdet - log_fact
        q7, top = _gm_log_mean(Q, b7, w7, k)
        q5, _ = _gm_log_mean(Q, b5, w5, k)
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.abs(np.expm1(q5 - q7))
            out[0, a : a + chunk] = logvol + q7
            out[1, a : a + chunk] = logvol + q7 + np.log(np.maximum(rel, 1e-300))
            out[2, a : a + chunk] = logvol + top
    return out


def _gm_log_mean(Q, bary, w, k):
    """log of the GM mean of (1 + |x|^2)^(-k/2) over each simplex, and log max on the nodes."""
    pts = np.einsum("pj,cjd->cpd", bary, Q)
    logf = -0.5 * k * np.log1p(np.einsum("cpd,cpd->cp", pts, pts))
    top = logf.max(axis=1, keepdims=True)
    s = (np.exp(logf - top) * w).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return top[:, 0] + np.log(np.where(s > 0, s, np.nan)), top[:, 0]


def _bisect(P: np.ndarray) -> np.ndarray:
    """Split every simplex in two at the midpoint of its longest edge."""
    n, nv, _ = P.shape
    i, j = np.triu_indices(nv, 1)
    edge = np.linalg.norm(P[:, i] - P[:, j], axis=2)
    e = np.argmax(edge, axis=1)
    a, b = i[e], j[e]
    rows = np.arange(n)
    mid = 0.5 * (P[rows, a] + P[rows, b])
    left = P.copy()
    right = P.copy()
    left[rows, b] = mid
    right[rows, a] = mid
    return np.concatenate([left, right])


def _adaptive_cubature(pieces: np.ndarray, k: int, opts: dict, start: float):
    """Sum of the gnomonic density over the simplices, bisecting those where degree 7 and
    degree 5 disagree by more than piece_rtol (wide cones have large pieces)."""
    dim = pieces.shape[2]
    rules = (grundmann_moeller_rule(dim, 3), grundmann_moeller_rule(dim, 2))
    vals, errs = [], []
    todo = pieces
    n_eval, rounds, log_ref, flat_cut = 0, 0, None, None
    n_flat = 0
    log_rtol = math.log(opts["piece_rtol"])
    while todo.shape[0]:
        lv, le, lcap = _gm_pieces(todo, rules, k)
        n_eval += todo.shape[0]
        if flat_cut is None:
            flat_cut = np.nanmax(lcap) - 140.0  # Qhull's 'Qt' makes some zero-volume simplices
        flat = ~np.isfinite(lcap) | (lcap < flat_cut)
        n_flat += int(flat.sum())
        if log_ref is None:
            good = ~flat & np.isfinite(lv)
            log_ref = special.logsumexp(lv[good]) if good.any() else special.logsumexp(lcap[~flat])
        # Accept a piece when it is accurate on its own, or when its error is a negligible
        # share of the total error budget (piece_rtol * V spread over all pieces so far).
        n_total = n_eval + sum(v.size for v in vals)
        share = log_ref + log_rtol - math.log(max(1, n_total))
        with np.errstate(invalid="ignore"):
            ok = ~flat & np.isfinite(lv) & np.isfinite(le) & ((le - lv <= log_rtol) | (le <= share))
        # A piece bounded e^-50 below the total cannot matter: count its bound as error.
        negligible = ~ok & ~flat & (lcap < log_ref - 50.0)
        vals.append(lv[ok])
        errs.append(le[ok])
        errs.append(lcap[negligible])
        refine = ~ok & ~flat & ~negligible
        if not refine.any():
            break
        rounds += 1
        if rounds > opts["max_refinements"] or n_eval + 2 * int(refine.sum()) > opts["max_cubature_pieces"]:
            raise ExactRefused(
                f"exact: the cubature did not reach piece_rtol={opts['piece_rtol']:g} within "
                f"{opts['max_refinements']} bisections / {opts['max_cubature_pieces']} pieces"
            )
        todo = _bisect(todo[refine])
        _check_time(start, opts, "during the cubature")
    log_v = float(special.logsumexp(np.concatenate(vals)))
    log_err = special.logsumexp(np.concatenate(errs)) if sum(e.size for e in errs) else -np.inf
    info = {"n_pieces_flat": n_flat, "n_cubature_pieces": n_eval, "n_refinements": rounds,
            "n_pieces_botev": 0}
    return log_v, float(np.exp(log_err - log_v)), info


def _botev_pieces(pieces: np.ndarray, red: ReducedCone, rng, opts: dict, start: float):
    """Validation route: Botev's orthant probability on every simplicial piece."""
    r = red.cone.rank
    logs, log_var, failed = [], [], 0
    dim = pieces.shape[2]
    flat = 0
    for P in pieces:
        _, logdet = np.linalg.slogdet(P[:-1])
        if not np.isfinite(logdet):
            flat += 1
            continue
        rays = red.u[None, :] + P @ red.U.T  # the origin of the section is the ray u
        rays /= np.linalg.norm(rays, axis=1)[:, None]
        try:
            facets = np.linalg.inv(rays).T  # rows: normals of the piece's facets
            facets /= np.linalg.norm(facets, axis=1)[:, None]
            lp, rel_se, _, ok = _simplicial_log_p(facets, opts["orthant_samples"], rng)
        except (ValueError, np.linalg.LinAlgError):
            ok = False
        if not ok:
            failed += 1
            continue
        logs.append(lp + log_sphere_area(r))
        log_var.append(2 * (logs[-1] + math.log(max(rel_se, 1e-300))))
        _check_time(start, opts, "during the Botev pieces")
    log_v = float(special.logsumexp(logs))
    log_se = float(np.exp(0.5 * special.logsumexp(log_var) - log_v))
    info = {"n_pieces_flat": flat, "n_pieces_botev": len(logs), "n_pieces_botev_failed": failed, "dim": dim}
    return log_v, log_se, failed == 0, info


def _hull_simplices(verts: np.ndarray) -> np.ndarray:
    """Boundary simplices of conv(verts) ('Qt': merged facets triangulated)."""
    return ConvexHull(verts, qhull_options="Qt").simplices


def _child(conn, func, arg, mem_bytes):  # pragma: no cover - runs in a forked process
    try:
        if mem_bytes:
            import resource

            resource.setrlimit(resource.RLIMIT_AS, (mem_bytes, mem_bytes))
        conn.send(("ok", func(arg)))
    except BaseException as exc:  # noqa: BLE001 - everything goes back to the parent
        conn.send(("error", exc))
    finally:
        conn.close()


def _guarded(func, arg: np.ndarray, start: float, opts: dict, what: str):
    """Run a Qhull step within the remaining time and the memory budget.

    Qhull cannot be interrupted from Python, so a large step runs in a forked child that
    is killed when the time budget runs out (and is capped at ``memory_budget_mb``).
    Small inputs run in-process: forking costs more than they do.
    """
    if arg.shape[0] <= opts["inprocess_max_points"]:
        return func(arg)
    import multiprocessing as mp

    try:
        ctx = mp.get_context("fork")
    except ValueError:  # pragma: no cover - no fork on this platform
        return func(arg)
    remaining = opts["time_budget"] - (time.perf_counter() - start)
    if remaining <= 0:
        _check_time(start, opts, f"before {what}")
    parent, child = ctx.Pipe(duplex=False)
    mem = int(opts["memory_budget_mb"] * 2**20) if opts["memory_budget_mb"] else 0
    proc = ctx.Process(target=_child, args=(child, func, arg, mem), daemon=True)
    proc.start()
    child.close()
    try:
        if not parent.poll(remaining):
            raise ExactRefused(
                f"exact: Qhull did not finish {what} within the time budget of "
                f"{opts['time_budget']:g} s ({arg.shape[0]} points in dimension {arg.shape[1]}); "
                "use method='rare_event'"
            )
        try:
            status, payload = parent.recv()
        except EOFError:
            raise ExactRefused(
                f"exact: Qhull died during {what} (memory budget {opts['memory_budget_mb']} MB?)"
            ) from None
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join()
        parent.close()
    if status == "error":
        if isinstance(payload, MemoryError):
            raise ExactRefused(f"exact: {what} exceeded the memory budget of {opts['memory_budget_mb']} MB")
        raise payload
    return payload


def _check_time(start: float, opts: dict, where: str) -> None:
    if time.perf_counter() - start > opts["time_budget"]:
        raise ExactRefused(
            f"exact: time budget of {opts['time_budget']:g} s exceeded {where}; use method='rare_event'"
        )


# ------------------------------------------------------------------------ methods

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
        return _arc_log_p(red.rows), 0.0, {"route": "arc"}, True
    if r == 3:
        return _polygon_log_p(red), 0.0, {"route": "van_oosterom_strackee"}, True
    if m == r:
        lp, rel, diag, ok = _simplicial_log_p(red.rows, opts["orthant_samples"], rng)
        return lp, rel, {"route": "simplicial_botev", **diag}, ok
    lp, se, diag, ok = _triangulated_log_p(red, rng, opts, start)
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
    try:
        from jamming.forcevolume import rare_event
    except ImportError as exc:  # pragma: no cover - the module is part of the package
        raise SolidAngleError(f"rare_event: jamming.forcevolume.rare_event is not available ({exc})") from None
    kw = dict(opts)
    res = rare_event.log_cone_probability(red_rows, rng, **kw)
    diag = {
        "n_levels": np.asarray(res.n_levels).tolist(),
        "run_log_p": np.asarray(res.run_log_p, dtype=float).tolist(),
        "rare_event": dict(res.diagnostics or {}),
    }
    return float(res.log_p), float(res.log_p_stderr), diag, bool(res.converged)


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
        (3e6), force_botev_pieces (False: Botev on every piece instead, for validation), orthant_samples (20000), time_budget (300 s: Qhull runs in a child
        process killed at the budget), memory_budget_mb (8000, for that child),
        inprocess_max_points (400: smaller hulls run in-process);
      montecarlo: n_samples (default 1e6), min_hits (default 20);
      rare_event: n_particles, n_runs, and any keyword of
        ``jamming.forcevolume.rare_event.log_cone_probability``;
      auto: auto_exact_max_dim (default 7: exact triangulation up to k = 7);
      reduce (default True): reduce to irredundant rows before montecarlo/rare_event.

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
    rare_opts = options  # whatever is left goes to the rare-event sampler
    if method != "rare_event" and method != "auto" and rare_opts:
        raise ValueError(f"unknown options for method={method!r}: {sorted(rare_opts)}")

    cone = prepare_cone(C)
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
        return _result(0.0, 0.0, k, "closed_form", start, True, {**diag, "route": "whole_space"})
    if cone.rank == 1:
        signs = np.sign(cone.rows[:, 0])
        if np.all(signs == signs[0]):
            res = _result(math.log(0.5), 0.0, k, "closed_form", start, True, {**diag, "route": "half_space"})
            if k == 1:  # Delta Z = 0: one point of S^0, exactly 1 (not 2 * 0.5 in floating point)
                res = SolidAngleResult(1.0, 0.0, 0.0, 0.0, res.method, res.seconds, True, res.diagnostics)
            return res
        return _result(-np.inf, 0.0, k, "closed_form", start, True, {**diag, "route": "empty", "empty_interior": True})

    red = reduce_cone(cone, reduce=do_reduce or method in ("exact", "auto"))
    if red is None:
        return _result(
            -np.inf, 0.0, k, "closed_form", start, True, {**diag, "route": "empty", "empty_interior": True}
        )
    diag.update(red.diagnostics)
    diag["simplicial"] = red.rows.shape[0] == cone.rank

    chosen = method
    if method == "auto":
        cheap = cone.rank <= 3 or red.rows.shape[0] == cone.rank or cone.rank <= auto_exact_max_dim
        chosen = "exact" if cheap else "rare_event"
        if chosen == "exact":
            try:
                lp, lse, d2, ok = _exact(red, rng, exact_opts, start)
                return _result(lp, lse, k, "exact", start, ok, {**diag, **d2})
            except ExactRefused as exc:
                diag["exact_refused"] = str(exc)
                chosen = "rare_event"

    if chosen == "exact":
        lp, lse, d2, ok = _exact(red, rng, exact_opts, start)
    elif chosen == "montecarlo":
        lp, lse, d2 = _montecarlo(red.rows, rng, mc_samples, min_hits)
        ok = True
    else:
        lp, lse, d2, ok = _rare_event(red.rows, rng, rare_opts)
        if not ok:
            warnings.warn("solid_angle: the rare-event estimate did not converge", stacklevel=2)
    return _result(lp, lse, k, chosen, start, ok, {**diag, **d2})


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
    Raises ValueError when F is not a full-column-rank (n, k) array.
    """
    F = np.asarray(F, dtype=float)
    if F.ndim != 2 or F.shape[1] < 1 or F.shape[0] < F.shape[1]:
        raise ValueError(f"F must be an (n_contacts, Delta Z + 1) array with n >= k >= 1, got shape {F.shape}")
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
    res = solid_angle(F, method=method, rng=rng, **options)
    res.diagnostics["orthonormal_error"] = gram_err
    return res


# ------------------------------------------------------------ per-ladder-step series

KIND = "forcevolume_series"
COLUMNS = ["k", "P", "delta_z", "V_f", "log_V_f", "stderr", "log_stderr", "method", "seconds", "converged", "note"]


@dataclass(frozen=True)
class SeriesSettings:
    """What the force volume of a series depends on (also the resume signature)."""

    max_delta_z: int = 40
    method: str = "auto"
    exact_max_delta_z: int = 6
    n_runs: int = 4
    n_particles: int = 1000
    exact_time_budget: float = 120.0
    seed: int = 0

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        for name in ("max_delta_z", "exact_max_delta_z"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.n_runs < 2:
            raise ValueError(f"n_runs must be >= 2 (the error bar needs repeats), got {self.n_runs}")
        if self.n_particles < 100:
            raise ValueError(f"n_particles must be >= 100, got {self.n_particles}")
        if not self.exact_time_budget > 0:
            raise ValueError(f"exact_time_budget must be positive, got {self.exact_time_budget}")

    def options(self) -> dict[str, Any]:
        # The Qhull child is capped below the rule's 4 GB so a blow-up is refused, not killed.
        opts: dict[str, Any] = {"time_budget": float(self.exact_time_budget), "memory_budget_mb": 3000}
        if self.method in ("auto", "rare_event"):
            opts.update(n_particles=int(self.n_particles), n_runs=int(self.n_runs))
        if self.method == "auto":
            opts["auto_exact_max_dim"] = int(self.exact_max_delta_z) + 1
        return opts


def step_rng(seed: int, k: int) -> np.random.Generator:
    """Independent, order-free random stream of ladder step k of series `seed`."""
    return np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, int(k) + 2**31]))


def force_volume_row(k: int, P: float, delta_z: int, F, settings: SeriesSettings, flag: str = "") -> dict:
    """One CSV row: V_f of one ladder step, or NaN with the reason in ``note``."""
    row = {"k": int(k), "P": float(P), "delta_z": int(delta_z), "V_f": np.nan, "log_V_f": np.nan,
           "stderr": np.nan, "log_stderr": np.nan, "method": "none", "seconds": 0.0,
           "converged": False, "note": ""}
    if F is None:
        row["note"] = "no SSS basis stored for this step" + (f" (rigidity flag: {flag})" if flag else "")
        return row
    F = np.asarray(F, dtype=float)
    if F.shape[1] != delta_z + 1:
        row["note"] = f"SSS basis has {F.shape[1]} columns, expected Delta Z + 1 = {delta_z + 1}"
        return row
    start = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = force_volume(F, method=settings.method, rng=step_rng(settings.seed, k), **settings.options())
    except (SolidAngleError, ValueError) as exc:
        row.update(seconds=time.perf_counter() - start, note=f"failed: {exc}")
        return row
    notes = [str(w.message) for w in caught]
    if "exact_refused" in res.diagnostics:
        notes.insert(0, f"exact refused, used rare_event: {res.diagnostics['exact_refused']}")
    if flag:
        notes.insert(0, f"rigidity flag: {flag}")
    row.update(V_f=res.value, log_V_f=res.log_value, stderr=res.stderr, log_stderr=res.log_stderr,
               method=res.method, seconds=res.seconds, converged=res.converged,
               note="; ".join(notes).replace("\n", " "))
    return row


def forcevolume_series(steps, out_path, record: Mapping[str, str], settings: SeriesSettings,
                       resume: bool = True, log=None):
    """V_f of every step with Delta Z <= settings.max_delta_z; writes the CSV of CONTRACTS.md.

    ``steps`` yields (k, P, delta_z, flag, get_F) with ``get_F()`` returning the SSS basis
    or None. Finished rows go to ``<out>.partial.jsonl`` as they come, so a killed job
    resumes where it stopped (only with identical settings).
    """
    import json

    import pandas as pd

    from jamming.io import canonical_json, write_csv

    out_path = Path(out_path)
    partial = out_path.with_name(out_path.name + ".partial.jsonl")
    signature = canonical_json(asdict(settings))
    done: dict[int, dict] = {}
    if resume and partial.exists():
        lines = partial.read_text().splitlines()
        if lines and json.loads(lines[0]).get("signature") == signature:
            for line in lines[1:]:
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    break  # a torn last line from a killed job
                done[int(row["k"])] = row
    out_path.parent.mkdir(parents=True, exist_ok=True)
    if not done:
        partial.write_text(json.dumps({"signature": signature}) + "\n")
    rows = []
    with partial.open("a") as fh:
        for k, P, delta_z, flag, get_F in steps:
            if int(delta_z) > settings.max_delta_z or int(delta_z) < 0:
                continue
            if int(k) in done:
                rows.append(done[int(k)])
                continue
            row = force_volume_row(k, P, int(delta_z), get_F(), settings, flag)
            fh.write(json.dumps(row, default=_json_default) + "\n")
            fh.flush()
            rows.append(row)
            if log is not None:
                log(f"step k={int(k):+d} P={float(P):.4g} Delta Z={int(delta_z)}: log V_f = "
                    f"{row['log_V_f']:.4f} +- {row['log_stderr']:.2g} ({row['method']}, "
                    f"{row['seconds']:.2f} s){' NOTE: ' + row['note'] if row['note'] else ''}")
    frame = pd.DataFrame(rows, columns=COLUMNS)
    if len(frame):
        frame = frame.sort_values("P", kind="stable").reset_index(drop=True)
    write_csv(out_path, frame, KIND, record)
    partial.unlink()
    return frame


def rigidity_steps(series):
    """Adapt a ``jamming.rigidity.RigiditySeries`` to the steps of forcevolume_series."""
    table = series.table
    for _, row in table.iterrows():
        k = int(row["k"])
        flag = str(row["flag"]) if "flag" in table and isinstance(row["flag"], str) else ""
        yield k, float(row["P"]), int(row["delta_z"]), flag, (lambda k=k: series.sss(k))


def load_forcevolume(path):
    """Read a ``forcevolume_series`` CSV: (DataFrame sorted by P, provenance dict)."""
    from jamming.io import FileFormatError, read_csv

    frame, record = read_csv(path, KIND)
    missing = [c for c in COLUMNS if c not in frame.columns]
    if missing:
        raise FileFormatError(f"{path}: forcevolume_series without columns {missing}")
    frame["note"] = frame["note"].fillna("").astype(str)
    return frame.sort_values("P", kind="stable").reset_index(drop=True), record


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(type(o).__name__)
