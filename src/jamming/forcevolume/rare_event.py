"""Rare-event estimator of Gaussian cone probabilities P = Prob(A z >= 0), z ~ N(0, I_k).

What it is for: the force volume V_f = |S^(k-1)| * P is exponentially small in Delta Z
(docs/science.md section 4), far below what plain Monte Carlo can see.  This module returns
log P with an error bar from independent runs, for any (m, k) matrix A of unit-norm rows
(redundant rows and m >> k are fine; the cone need not be simplicial).

Method (sequential Monte Carlo on a Gaussian path, not plain subset simulation):

1. An LP (HiGHS) checks that the cone has an interior; if not, P = 0 exactly.
2. Expectation propagation (Cunningham, Hennig & Lacoste-Julien 2011) fits a Gaussian
   N(mu, Sigma) to the standard normal truncated to the cone.  Everything below is
   exact whatever the quality of this fit; the fit only sets the cost.
3. In whitened coordinates z = mu + L x (Sigma = L L^T) the start q0 = N(mu, c Sigma)
   is mostly inside the cone; q0(K) is estimated by direct sampling.
4. Tempering along pi_beta ~ q0^(1-beta) phi^beta 1_K from beta = 0 to 1 with adaptive
   steps (conditional ESS), resampling, and sweeps of three exact moves: elliptical
   slice sampling with a prior fitted to the cone (analytic ellipse/constraint
   intersection as in LIN-ESS, Gessner, Kanjilal & Hennig 2020, then shrinkage on the
   remaining smooth factor), and two slice-sampled scale moves (about the EP mean, and
   about the apex: the radial chi move).  Sweeps per step adapt: they go on until the
   log-weight statistic has decorrelated from its value after resampling.
   log P = log q0(K) + sum of log mean incremental weights (unbiased in P up to the
   O(1/N) effect of the adaptive schedule).

The kernels (``jamming.forcevolume.rare_event_kernels``) use only quantities fixed
before a run (the EP fit of ``jamming.forcevolume.gaussian_fit``, beta), never the
covariance of the particles being moved: that avoids the self-covariance bias of the
subset-simulation prototype (docs/science.md section 8).  Subset simulation needs about
-log P / log 2 levels, each adding ~1/N to var(log P); the Gaussian path needs a number
of steps set by how far the EP fit is from the truncated normal, which grows far more
slowly.

This module is the driver: input checks, the start sample, tempering, weights,
resampling and the error bar. What it must not do: reduce redundant rows, compute solid
angles or pick methods (that is ``jamming.forcevolume.cone`` and
``jamming.forcevolume.solid_angle``), or return a number without saying whether it
converged.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from jamming.estimate import Estimate
from jamming.forcevolume.gaussian_fit import Whitened, ep_fit
from jamming.forcevolume.rare_event_kernels import ess_sweep


@dataclass(kw_only=True)
class RareEventResult(Estimate):
    """P = Prob(A z >= 0) from n_runs independent SMC runs, kept in log space.

    - ``value``: P itself, the mean of the runs' probabilities (unbiased in P). It
      underflows to 0 long before ``log_p`` does: use ``log_p``.
    - ``stderr``: the one-sigma standard error of ``value`` (= ``value * log_stderr``;
      nan where ``log_stderr`` is infinite).
    - ``log_p``: log of ``value``; ``log_stderr``: its standard error (= the relative
      error of P), the larger of the delta-method error from the spread of the runs and
      the one the weights alone imply (perfect mixing).
    - ``run_log_p``, ``n_levels``: log P and the number of tempering steps of each run;
      ``seconds``: wall time.

    ``converged`` is False when any run stopped at the level cap: ``log_p`` is then a
    partial (not trustworthy) estimate, also flagged in ``diagnostics["warning"]``.
    """

    log_p: float
    log_stderr: float
    run_log_p: np.ndarray
    n_levels: np.ndarray
    seconds: float


def _result(log_p, log_stderr, run_log_p, n_levels, converged, t0, diagnostics) -> RareEventResult:
    value = math.exp(log_p) if log_p > -745.0 else 0.0
    return RareEventResult(
        value=value,
        stderr=value * log_stderr if math.isfinite(log_stderr) else math.nan,
        converged=converged,
        diagnostics=diagnostics,
        log_p=log_p,
        log_stderr=log_stderr,
        run_log_p=run_log_p,
        n_levels=n_levels,
        seconds=time.perf_counter() - t0,
    )


# ----------------------------------------------------------------------------- input


def _validate(A, n_particles, n_runs, max_levels):
    A = np.asarray(A, dtype=float)
    if A.ndim != 2:
        raise ValueError(f"A must be a 2-D (m, k) array, got shape {A.shape}")
    m, k = A.shape
    if m < 1 or k < 1:
        raise ValueError(f"A must have m >= 1 rows and k >= 1 columns, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ValueError("A contains non-finite entries (nan or inf)")
    norms = np.linalg.norm(A, axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > 1e-8)
    if bad.size:
        raise ValueError(
            f"rows of A must have unit norm; row {bad[0]} has norm {norms[bad[0]]:.6g} "
            f"({bad.size} rows off by more than 1e-8): normalise them (drop zero rows) first"
        )
    if int(n_particles) != n_particles or n_particles < 16:
        raise ValueError(f"n_particles must be an integer >= 16, got {n_particles}")
    if int(n_runs) != n_runs or n_runs < 2:
        raise ValueError(f"n_runs must be an integer >= 2 (the error bar needs runs), got {n_runs}")
    if max_levels is not None and (int(max_levels) != max_levels or max_levels < 1):
        raise ValueError(f"max_levels must be a positive integer or None, got {max_levels}")
    return np.ascontiguousarray(A)


def _interior_margin(A):
    """max t s.t. A z >= t, |z|_inf <= 1.  t <= tol means the cone has no interior."""
    m, k = A.shape
    c = np.zeros(k + 1)
    c[-1] = -1.0
    a_ub = np.hstack([-A, np.ones((m, 1))])
    bounds = [(-1.0, 1.0)] * k + [(None, 1.0)]
    res = linprog(c, A_ub=a_ub, b_ub=np.zeros(m), bounds=bounds, method="highs")
    if res.status != 0:
        raise RuntimeError(f"interior-point LP failed: {res.message}")
    return float(res.x[-1]), res.x[:k]


# ------------------------------------------------------------------------ one run


def _log_mean_exp(v):
    mx = np.max(v)
    if not np.isfinite(mx):
        return mx
    return mx + math.log(np.mean(np.exp(v - mx)))


def _ess_fraction(logw):
    w = np.exp(logw - np.max(logw))
    return (w.sum() ** 2) / (w.size * np.dot(w, w))


def _next_delta(u, room, target):
    """Largest beta increment <= room with ESS(exp(delta u)) / N >= target (bisection)."""
    if _ess_fraction(room * u) >= target:
        return room
    lo, hi = 0.0, room
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _ess_fraction(mid * u) >= target:
            lo = mid
        else:
            hi = mid
    return lo


def _systematic_resample(logw, rng):
    w = np.exp(logw - np.max(logw))
    cw = np.cumsum(w)
    cw /= cw[-1]
    n = w.size
    pos = (rng.random() + np.arange(n)) / n
    return np.minimum(np.searchsorted(cw, pos), n - 1)


def _initial_sample(w, n, rng, c_start, min_fraction):
    """Draw from q0 = N(0, c I) (whitened), shrinking c until enough land in the cone."""
    c = c_start
    for _ in range(60):
        X = rng.standard_normal((n, w.k)) * math.sqrt(c)
        inside = np.all(X @ w.Bt + w.b0 >= 0.0, axis=1)
        n_in = int(inside.sum())
        if n_in >= min_fraction * n:
            return c, X, inside, n_in
        c *= 0.5
    return c, X, inside, n_in


def _smc_run(
    w,
    rng,
    n,
    n_moves,
    ess_target,
    max_levels,
    c_start,
    min_fraction,
    max_shrink,
    moves,
    max_moves,
    decorrelation,
):
    c, X0, inside, n_in = _initial_sample(w, n, rng, c_start, min_fraction)
    log_p = math.log(n_in / n) if n_in > 0 else -math.inf
    diag = {"c": c, "q0_fraction": n_in / n, "betas": [0.0]}
    if n_in == 0:
        diag["stop"] = "no initial sample inside the cone"
        return log_p, 0, False, diag, X0
    idx = rng.choice(np.flatnonzero(inside), size=n, replace=True)
    X = np.ascontiguousarray(X0[idx])
    beta = 0.0
    steps = 0
    # sum of the weights' squared coefficients of variation (plus the binomial one of
    # the start); chi2 / n is var(log P) of a run if the moves decorrelated fully
    chi2 = (1.0 - n_in / n) / (n_in / n)
    acc_t = acc_arc = 0.0
    shrinks = caps = rounds = n_moved = 0
    unique = []
    sweeps = []

    def move(X, beta):
        nonlocal acc_t, acc_arc, shrinks, caps, rounds, n_moved
        s = 1.0 / ((1.0 - beta) / c + beta)
        BX = np.ascontiguousarray(X @ w.Bt)
        HX = np.ascontiguousarray(X @ w.H)
        u0 = w.log_ratio(X, HX, c)
        for sweep in range(max_moves):
            if sweep >= n_moves:
                # stop once the log-weight statistic U has decorrelated from its value
                # after resampling: U is what the next step weights by, and a lagging U
                # is what biases an under-mixed run low
                u = w.log_ratio(X, HX, c)
                if np.std(u) == 0.0 or np.std(u0) == 0.0:
                    break
                if np.corrcoef(u0, u)[0, 1] <= decorrelation:
                    break
            NU = rng.standard_normal(X.shape) * math.sqrt(s)
            BN = np.ascontiguousarray(NU @ w.Bt)
            HN = np.ascontiguousarray(NU @ w.H)
            seed = int(rng.integers(1, 2**31 - 1))
            st, sa, ns, nc, nr = ess_sweep(
                X,
                BX,
                HX,
                NU,
                BN,
                HN,
                w.b0,
                w.gvec,
                w.mt,
                w.mu2,
                w.mt2,
                beta,
                (1.0 - beta) / c,
                seed,
                max_shrink,
                moves,
            )
            acc_t += st
            acc_arc += sa
            shrinks += ns
            caps += nc
            rounds += nr
            n_moved += X.shape[0]
        sweeps.append(sweep + 1 if max_moves > 0 else 0)
        # recompute exactly: the in-place trigonometric updates accumulate rounding
        return np.ascontiguousarray(X @ w.H)

    HX = move(X, beta)
    converged = True
    while beta < 1.0:
        if steps >= max_levels:
            converged = False
            diag["stop"] = f"level cap {max_levels} reached at beta={beta:.3g}"
            break
        u = w.log_ratio(X, HX, c)
        delta = _next_delta(u, 1.0 - beta, ess_target)
        if delta <= 0.0:
            converged = False
            diag["stop"] = f"tempering step underflowed at beta={beta:.3g}"
            break
        logw = delta * u
        log_p += _log_mean_exp(logw)
        wn = np.exp(logw - np.max(logw))
        chi2 += float(np.mean(wn * wn) / np.mean(wn) ** 2 - 1.0)
        beta = 1.0 if delta >= 1.0 - beta else beta + delta
        idx = _systematic_resample(logw, rng)
        unique.append(np.unique(idx).size / n)
        X = np.ascontiguousarray(X[idx])
        HX = move(X, beta)
        steps += 1
        diag["betas"].append(beta)
    outside = int(np.sum(np.any(X @ w.Bt + w.b0 < -1e-9, axis=1)))
    diag.update(
        predicted_sd=math.sqrt(chi2 / n) if n_in > 0 else math.inf,
        mean_abs_angle=acc_t / max(n_moved, 1),
        mean_arc=acc_arc / max(n_moved, 1),
        mean_shrinks=shrinks / max(n_moved, 1),
        capped_moves=caps,
        rounding_skips=rounds,
        min_unique_fraction=min(unique) if unique else 1.0,
        sweeps_per_step=sweeps,
        final_outside=outside,
    )
    return log_p, steps, converged, diag, X


# ------------------------------------------------------------------------- public


def log_cone_probability(
    A,
    rng,
    n_particles=1000,
    n_runs=4,
    max_levels=None,
    *,
    n_moves=5,
    ess_target=0.8,
    c_start=1.0,
    min_fraction=0.3,
    max_shrink=200,
    ep_max_iter=200,
    ep_damping=0.5,
    radial=True,
    max_moves=50,
    decorrelation=0.1,
) -> RareEventResult:
    """log Prob(A z >= 0) for z ~ N(0, I_k), A (m, k) with unit-norm rows.

    rng: numpy Generator or int seed (same seed, same answer).
    n_particles, n_runs: particles per run and independent runs (error bar).
    max_levels: cap on tempering steps per run (default 20 * k + 200); a run that hits
    it is reported with converged=False.
    Options: n_moves and max_moves (least and most sweeps per tempering step; sweeps go
    on until the correlation of the log-weight statistic with its value after
    resampling is <= decorrelation), ess_target (conditional ESS fraction that sets the
    step size), c_start and min_fraction (start Gaussian N(mu, c Sigma) with at least
    that fraction inside), radial (scale moves on/off, for tests), max_shrink,
    ep_max_iter, ep_damping.
    """
    t0 = time.perf_counter()
    c0 = time.process_time()
    A = _validate(A, n_particles, n_runs, max_levels)
    if not (0.0 < ess_target < 1.0):
        raise ValueError(f"ess_target must be in (0, 1), got {ess_target}")
    if int(n_moves) != n_moves or n_moves < 1:
        raise ValueError(f"n_moves must be a positive integer, got {n_moves}")
    if int(max_moves) != max_moves or max_moves < 1:
        raise ValueError(f"max_moves must be a positive integer, got {max_moves}")
    if not (-1.0 <= decorrelation < 1.0):
        raise ValueError(f"decorrelation must be in [-1, 1), got {decorrelation}")
    rng = np.random.default_rng(rng)
    m, k = A.shape
    if max_levels is None:
        max_levels = 20 * k + 200
    n_runs = int(n_runs)
    n = int(n_particles)

    if k == 1:
        # S^0: the cone is a half-line (P = 1/2) if all rows agree in sign, else {0}
        same = bool(np.all(A[:, 0] > 0) or np.all(A[:, 0] < 0))
        lp = -math.log(2.0) if same else -math.inf
        diagnostics = {"m": m, "k": 1, "method": "exact-k1", "empty_interior": not same}
        return _result(
            lp, 0.0, np.full(n_runs, lp), np.zeros(n_runs, dtype=int), True, t0, diagnostics
        )
    margin, interior = _interior_margin(A)
    diagnostics = {"m": m, "k": k, "interior_margin": margin, "method": "ep-smc"}
    if margin <= 1e-10:
        diagnostics["empty_interior"] = True
        diagnostics["warning"] = "the cone has no interior (LP margin <= 1e-10): P = 0 exactly"
        runs = np.full(n_runs, -math.inf)
        return _result(-math.inf, 0.0, runs, np.zeros(n_runs, dtype=int), True, t0, diagnostics)
    diagnostics["empty_interior"] = False

    mu, sigma, ep_info = ep_fit(A, max_iter=ep_max_iter, damping=ep_damping)
    diagnostics.update(ep_info)
    slack = A @ mu
    diagnostics["ep_mean_inside"] = bool(np.all(slack > 0.0)) and bool(np.all(np.isfinite(mu)))
    if not np.all(np.isfinite(mu)) or not np.all(np.isfinite(sigma)):
        mu, sigma = np.zeros(k), np.eye(k)
        diagnostics["ep_failed"] = True
    if not np.all(A @ mu > 0.0):
        # the start Gaussian must be centred inside the cone: shift along the LP direction
        # (q0 is arbitrary for correctness; only the cost depends on it)
        u = interior / np.linalg.norm(interior)
        tu = float(np.min(A @ u))
        lam = (2.0 * max(0.0, -float(np.min(A @ mu))) + 0.1 * tu) / tu
        mu = mu + lam * u
        diagnostics["ep_mean_shifted_by"] = lam
    w = Whitened(A, mu, sigma)

    run_log_p = np.empty(n_runs)
    n_levels = np.zeros(n_runs, dtype=int)
    conv = np.zeros(n_runs, dtype=bool)
    runs = []
    for r, child in enumerate(rng.spawn(n_runs)):
        tr = time.perf_counter()
        lp, steps, ok, d, _ = _smc_run(
            w,
            child,
            n,
            int(n_moves),
            ess_target,
            int(max_levels),
            c_start,
            min_fraction,
            max_shrink,
            1 | (6 if radial else 0),
            max(int(max_moves), int(n_moves)),
            decorrelation,
        )
        d["seconds"] = time.perf_counter() - tr
        run_log_p[r], n_levels[r], conv[r] = lp, steps, ok
        runs.append(d)
    diagnostics["runs"] = runs

    log_p = _log_mean_exp(run_log_p)
    # the spread of a few runs can be small by chance: the error bar is never below what
    # the weights alone imply (perfect mixing), sqrt(sum chi^2 / N) per run
    pred = math.sqrt(np.mean([d["predicted_sd"] ** 2 for d in runs]) / n_runs)
    if np.isfinite(log_p):
        rel = np.exp(run_log_p - log_p)
        spread = float(np.std(rel, ddof=1) / math.sqrt(n_runs))
        stderr = max(spread, pred)
    else:
        spread = stderr = math.inf
    diagnostics["stderr_spread"] = spread
    diagnostics["stderr_weights"] = pred
    diagnostics["std_run_log_p"] = float(np.std(run_log_p, ddof=1))
    diagnostics["cpu_seconds"] = time.process_time() - c0
    converged = bool(conv.all())
    if not converged:
        diagnostics["warning"] = (
            f"{int((~conv).sum())} of {n_runs} runs did not reach beta = 1: "
            "log_p is a partial estimate, do not use it"
        )
    return _result(float(log_p), stderr, run_log_p, n_levels, converged, t0, diagnostics)
