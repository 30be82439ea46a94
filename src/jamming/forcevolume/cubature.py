"""Exact solid angle of a non-simplicial cone: Qhull rays, triangulation, cubature.

The extreme rays come from Qhull on the polar of the cross-section, the cross-section is
triangulated and the gnomonic density (1 + |x|^2)^(-k/2) is integrated on every simplex
by Grundmann-Moeller cubature (degree 7, degree 5 as the error estimate; pieces where
they disagree are bisected until they agree: wide cones have large pieces). Botev per
piece, which fails silently on slivers, is only a validation option (docs/science.md
section 8). Qhull cannot be interrupted from Python, so large hulls run in a forked
child that is killed at the time budget and capped in memory.

Everything over a budget, and every Qhull failure, is refused (``ExactRefused``) instead
of hanging or returning garbage. This module does not choose between methods.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from scipy import special
from scipy.spatial import ConvexHull, QhullError

from jamming.forcevolume.cone import ReducedCone
from jamming.forcevolume.exact import cross_section_vertices, simplicial_log_p
from jamming.forcevolume.result import ExactRefused, log_sphere_area


def grundmann_moeller_rule(dim: int, s: int) -> tuple[np.ndarray, np.ndarray]:
    """Grundmann-Moeller rule of degree 2s+1 on a dim-simplex: barycentric points, weights.

    Weights sum to 1 (multiply by the simplex volume). Some weights are negative.
    """
    d = 2 * s + 1
    points, weights = [], []
    for i in range(s + 1):
        w = (
            (-1) ** i
            * 2.0 ** (-2 * s)
            * (d + dim - 2 * i) ** d
            / (math.factorial(i) * math.factorial(d + dim - i))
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


def triangulated_log_p(red: ReducedCone, rng, opts: dict, start: float):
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
        verts = _guarded(cross_section_vertices, red.G, start, opts, "the extreme rays")
    except QhullError as exc:
        raise ExactRefused(
            f"exact: Qhull failed on the extreme rays: {str(exc).splitlines()[0]}"
        ) from None
    diag["n_rays"] = int(verts.shape[0])
    if verts.shape[0] > opts["max_rays"]:
        raise ExactRefused(
            f"exact: {verts.shape[0]} extreme rays exceed max_rays={opts['max_rays']}"
        )
    _check_time(start, opts, "after the ray enumeration")
    try:
        simplices = _guarded(_hull_simplices, verts, start, opts, "the triangulation")
    except QhullError as exc:
        raise ExactRefused(
            f"exact: Qhull failed on the triangulation: {str(exc).splitlines()[0]}"
        ) from None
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
        if (
            rounds > opts["max_refinements"]
            or n_eval + 2 * int(refine.sum()) > opts["max_cubature_pieces"]
        ):
            raise ExactRefused(
                f"exact: the cubature did not reach piece_rtol={opts['piece_rtol']:g} within "
                f"{opts['max_refinements']} bisections / {opts['max_cubature_pieces']} pieces"
            )
        todo = _bisect(todo[refine])
        _check_time(start, opts, "during the cubature")
    log_v = float(special.logsumexp(np.concatenate(vals)))
    log_err = special.logsumexp(np.concatenate(errs)) if sum(e.size for e in errs) else -np.inf
    info = {
        "n_pieces_flat": n_flat,
        "n_cubature_pieces": n_eval,
        "n_refinements": rounds,
        "n_pieces_botev": 0,
    }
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
            lp, rel_se, _, ok = simplicial_log_p(facets, opts["orthant_samples"], rng)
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
    info = {
        "n_pieces_flat": flat,
        "n_pieces_botev": len(logs),
        "n_pieces_botev_failed": failed,
        "dim": dim,
    }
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
            raise ExactRefused(
                f"exact: {what} exceeded the memory budget of {opts['memory_budget_mb']} MB"
            )
        raise payload
    return payload


def _check_time(start: float, opts: dict, where: str) -> None:
    if time.perf_counter() - start > opts["time_budget"]:
        raise ExactRefused(
            f"exact: time budget of {opts['time_budget']:g} s exceeded {where}; use method='rare_event'"
        )
