"""Rare-event estimator of Gaussian cone probabilities P = Prob(A z >= 0), z ~ N(0, I_k).

What it is for: the force volume V_f = |S^(k-1)| * P is exponentially small in Delta Z
(docs/science.md section 4), far below what plain Monte Carlo can see.  This module returns
log P with an error bar from independent runs, for any (m, k) matrix A of unit-norm rows
(redundant rows and m >> k are fine; the cone need not be simplicial).

Method (sequential Monte Carlo on a Gaussian path, not plain subset simulation):

1. An LP (HiGHS) checks that the cone has an interior; if not, P = 0 exactly (a caller
   that has solved that LP hands over its interior direction instead).
2. Expectation propagation (Cunningham, Hennig & Lacoste-Julien 2011) fits a Gaussian
   N(mu, Sigma) to the standard normal truncated to the cone.  Everything below is
   exact whatever the quality of this fit; the fit only sets the cost.
3. With m > 4 k rows the runs move on the rows whose margin at the EP mean is below
   row_margin EP standard deviations (most rows of a large packing never cut where
   the probability is), and end with one more step weighted by the indicator of the
   full cone, which keeps every run unbiased for any subset.
4. In whitened coordinates z = mu + L x (Sigma = L L^T) the start q0 = N(mu, c Sigma)
   is mostly inside the cone; q0(K) is estimated by direct sampling.
5. Tempering along pi_beta ~ q0^(1-beta) phi^beta 1_K from beta = 0 to 1, resampling,
   and sweeps of three exact moves: elliptical slice sampling with a prior fitted to
   the cone (walls and the smooth factor by shrinkage; or the analytic ellipse/wall
   intersection of LIN-ESS, Gessner, Kanjilal & Hennig 2020), and two slice-sampled
   scale moves (about the EP mean, and about the apex: the radial chi move).  A pilot
   run adapts the schedule (the scale c of q0, the steps in beta by the conditional
   ESS, the sweeps per step until the log-weight statistic has decorrelated, and the
   rows its final particles violate); the n_runs runs then follow it unchanged, so
   that each run's P = q0(K) * prod of mean incremental weights is unbiased.  An
   adaptive run picks its steps with the particles it weights, which biases log P by
   O(1/N) (the offset against the exact method, benchmarks/bench_rare_event.py --part
   offset; tests/test_rare_event_offset.py).
6. log P = log of the mean of the runs' P, plus s^2 / 2 (s the relative standard error
   of that mean from the runs' spread): the log of a mean of R unbiased estimates is low
   by var / 2R, which the correction removes to second order.

The kernels (``jamming.forcevolume.rare_event_kernels``) use only quantities fixed
before a run (the EP fit of ``jamming.forcevolume.gaussian_fit``, beta), never the
covariance of the particles being moved: that avoids the self-covariance bias of the
subset-simulation prototype (docs/science.md section 8).  Subset simulation needs about
-log P / log 2 levels, each adding ~1/N to var(log P); the Gaussian path needs a number
of steps set by how far the EP fit is from the truncated normal, which grows far more
slowly.

This module is the driver: input checks, the EP fit, the row subset, the pilot, the runs
(``jamming.forcevolume.rare_event_run``) and the error bar. What it must not do: reduce
redundant rows by LPs, compute solid angles or pick methods (that is ``jamming.forcevolume.cone`` and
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
from jamming.forcevolume.rare_event_run import log_mean_exp, smc_run


@dataclass(kw_only=True)
class RareEventResult(Estimate):
    """P = Prob(A z >= 0) from n_runs independent SMC runs, kept in log space.

    - ``log_p``: the estimate of log P, unbiased in log P to second order: the log of the
      mean of the runs' P (``diagnostics["log_mean_p"]``, the mean being unbiased in P)
      plus half the squared relative standard error of that mean
      (``diagnostics["log_correction"]``); ``log_stderr``: its standard error (= the
      relative error of P), the larger of the delta-method error from the spread of the
      runs and the one the weights alone imply (perfect mixing).
    - ``value``: exp(log_p). It underflows to 0 long before ``log_p`` does: use ``log_p``.
    - ``stderr``: the one-sigma standard error of ``value`` (= ``value * log_stderr``;
      nan where ``log_stderr`` is infinite).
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
    max_moves=100,
    decorrelation=0.1,
    pilot=True,
    pilot_fraction=0.3,
    analytic_arc=False,
    start_factor=1,
    row_margin=3.5,
    interior=None,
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
    ep_max_iter, ep_damping; pilot (default True: a pilot run of pilot_fraction *
    n_particles particles, at least 100, fixes the schedule of the runs, which makes
    each run unbiased in P; False: every run adapts its own schedule, biased by O(1/N)
    in log P, for comparison only); analytic_arc (default False: the constraints are
    handled by shrinkage like the smooth factor, rows checked closest-first, which is
    cheaper per sweep and lets a move land on another arc of the ellipse; True: they
    cut the slice ellipse analytically, LIN-ESS, as before issue 15); start_factor (q0(K) from
    start_factor * n_particles direct draws, default 1; with more draws min_fraction can
    be lower, q0 wider and the tempering path shorter, at the price of one product with
    the rows per draw); row_margin (default 3.5; None: off): when m > 4 k, the runs move
    on the rows whose margin at the EP mean is below row_margin EP standard deviations,
    plus those the pilot's final particles violate, and end with the indicator of the
    full cone (exact for any subset; the subset sets the cost); interior (a direction u
    with A u > 0 that the caller has found, e.g. ``reduce_cone``'s: it replaces the
    interior LP, which is still run when A u > 0 fails).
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
    if not (0.0 < pilot_fraction <= 1.0):
        raise ValueError(f"pilot_fraction must be in (0, 1], got {pilot_fraction}")
    if isinstance(start_factor, bool) or int(start_factor) != start_factor or start_factor < 1:
        raise ValueError(f"start_factor must be an integer >= 1, got {start_factor!r}")
    if not isinstance(analytic_arc, bool | np.bool_):
        raise ValueError(f"analytic_arc must be True or False, got {analytic_arc!r}")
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
    margin = -math.inf
    if interior is not None:
        # a direction known to be interior (the caller's LP): A u > 0 proves an interior
        interior = np.asarray(interior, dtype=float).reshape(-1)
        if interior.shape == (k,) and np.all(np.isfinite(interior)):
            margin = float(np.min(A @ interior)) / max(float(np.max(np.abs(interior))), 1e-300)
    if not margin > 1e-10:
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
    # each row's margin at the EP mean, in EP standard deviations along the row
    margin_sd = w.b0 / np.linalg.norm(w.B, axis=1)
    full = None
    if row_margin is not None and m > 4 * k:
        # With m >> k most rows never cut where the probability is: the runs move on the
        # rows within row_margin EP standard deviations of the EP mean (at least k), and
        # the last step of every run weights by the indicator of the full cone, which
        # keeps each run's P unbiased for any subset (smc_run). The pilot adds the rows
        # its final particles violate, so that this step costs almost no variance.
        full = w
        subset = np.flatnonzero(margin_sd < row_margin)
        if subset.size < k:
            subset = np.argsort(margin_sd, kind="stable")[:k]
        diagnostics["rows_subset_initial"] = int(subset.size)
    else:
        subset = np.arange(m)

    def whitened(rows):
        # shrinkage (analytic_arc False) checks the rows in order until the first violated
        # one: the rows closest to the EP mean, the likeliest to cut, go first
        rows = rows[np.argsort(margin_sd[rows], kind="stable")]
        return rows, Whitened(np.ascontiguousarray(A[rows]), mu, sigma)

    subset, w = whitened(subset)

    run_log_p = np.empty(n_runs)
    n_levels = np.zeros(n_runs, dtype=int)
    conv = np.zeros(n_runs, dtype=bool)
    runs = []

    def one_run(child, schedule):
        return smc_run(
            w,
            child,
            n if schedule is not None or not pilot else pilot_n,
            int(n_moves),
            ess_target,
            int(max_levels),
            c_start,
            min_fraction,
            max_shrink,
            1 | (6 if radial else 0) | (0 if analytic_arc else 8),
            max(int(max_moves), int(n_moves)),
            decorrelation,
            schedule,
            start_factor,
            full if full is not None and subset.size < m else None,
        )

    pilot_n = min(n, max(100, int(round(pilot_fraction * n))))
    children = rng.spawn(n_runs + (1 if pilot else 0))
    schedule = None
    if pilot:
        tr = time.perf_counter()
        _, _, ok, d, _ = one_run(children.pop(0), None)
        schedule = {"c": d["c"], "betas": d["betas"], "sweeps": d["sweeps_per_step"]}
        diagnostics["pilot"] = {
            "n_particles": pilot_n,
            "converged": ok,
            "levels": len(d["betas"]) - 1,
            "sweeps": int(sum(d["sweeps_per_step"])),
            "seconds": time.perf_counter() - tr,
        }
        if full is not None and d.get("violated_rows"):
            subset, w = whitened(np.union1d(subset, d["violated_rows"]))
        diagnostics["pilot"]["full_fraction"] = d.get("full_fraction", 1.0)
        if not ok:
            schedule = None  # the runs adapt on their own and report their own cap
    for r, child in enumerate(children):
        tr = time.perf_counter()
        lp, steps, ok, d, _ = one_run(child, schedule)
        d["seconds"] = time.perf_counter() - tr
        run_log_p[r], n_levels[r], conv[r] = lp, steps, ok
        runs.append(d)
    diagnostics["runs"] = runs
    diagnostics["rows_used"] = int(subset.size)

    log_mean = log_mean_exp(run_log_p)
    # the spread of a few runs can be small by chance: the error bar is never below what
    # the weights alone imply (perfect mixing), sqrt(sum chi^2 / N) per run
    pred = math.sqrt(np.mean([d["predicted_sd"] ** 2 for d in runs]) / n_runs)
    log_p = log_mean
    if np.isfinite(log_mean):
        rel = np.exp(run_log_p - log_mean)
        spread = float(np.std(rel, ddof=1) / math.sqrt(n_runs))
        stderr = max(spread, pred)
        # E[log mean of R unbiased runs] = log P - var / 2R + O(R^-2); spread^2 estimates
        # var / R: adding half of it makes log_p unbiased in log P to that order
        log_p = log_mean + 0.5 * spread**2
    else:
        spread = stderr = math.inf
    diagnostics["log_mean_p"] = float(log_mean)
    diagnostics["log_correction"] = float(log_p - log_mean) if np.isfinite(log_mean) else 0.0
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
