"""One run of the rare-event estimator: tempered sequential Monte Carlo from the start
Gaussian q0 = N(mu, c Sigma) (in the whitened coordinates of
``jamming.forcevolume.gaussian_fit``) to the standard normal truncated to the cone.

``smc_run`` returns the run's log P = log q0(K) + the sum of the log mean incremental
weights. Either it adapts its schedule (the scale c of q0, the tempering steps by the
conditional ESS, the sweeps per step until the log-weight statistic decorrelates), or it
follows a schedule fixed before the run (a pilot run's): only then is the run's P an
unbiased estimate, because with an adaptive schedule the same particles choose the steps
and weight them (an O(1/N) bias in log P, measured in benchmarks/bench_rare_event.py
--part offset). The driver (``jamming.forcevolume.rare_event``) runs the pilot, the runs
and the error bar; the moves are the Numba kernels of
``jamming.forcevolume.rare_event_kernels``. This module does not choose settings and
does not combine runs.
"""

from __future__ import annotations

import math

import numpy as np

from jamming.forcevolume.rare_event_kernels import ess_sweep


def log_mean_exp(v):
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


def smc_run(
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
    schedule=None,
):
    if schedule is None:
        c, X0, inside, n_in = _initial_sample(w, n, rng, c_start, min_fraction)
    else:
        c = schedule["c"]
        X0 = rng.standard_normal((n, w.k)) * math.sqrt(c)
        inside = np.all(X0 @ w.Bt + w.b0 >= 0.0, axis=1)
        n_in = int(inside.sum())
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

    def move(X, beta, fixed=None):
        nonlocal acc_t, acc_arc, shrinks, caps, rounds, n_moved
        s = 1.0 / ((1.0 - beta) / c + beta)
        BX = np.ascontiguousarray(X @ w.Bt)
        HX = np.ascontiguousarray(X @ w.H)
        u0 = w.log_ratio(X, HX, c)
        sweep = -1
        for sweep in range(max_moves if fixed is None else fixed):
            if fixed is None and sweep >= n_moves:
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
        sweeps.append(sweep + 1)
        # recompute exactly: the in-place trigonometric updates accumulate rounding
        return np.ascontiguousarray(X @ w.H)

    HX = move(X, beta, None if schedule is None else schedule["sweeps"][0])
    converged = True
    while beta < 1.0:
        if steps >= max_levels:
            converged = False
            diag["stop"] = f"level cap {max_levels} reached at beta={beta:.3g}"
            break
        u = w.log_ratio(X, HX, c)
        if schedule is None:
            delta = _next_delta(u, 1.0 - beta, ess_target)
        else:
            delta = schedule["betas"][steps + 1] - beta
        if delta <= 0.0:
            converged = False
            diag["stop"] = f"tempering step underflowed at beta={beta:.3g}"
            break
        logw = delta * u
        log_p += log_mean_exp(logw)
        wn = np.exp(logw - np.max(logw))
        chi2 += float(np.mean(wn * wn) / np.mean(wn) ** 2 - 1.0)
        beta = 1.0 if delta >= 1.0 - beta else beta + delta
        idx = _systematic_resample(logw, rng)
        unique.append(np.unique(idx).size / n)
        X = np.ascontiguousarray(X[idx])
        steps += 1
        HX = move(X, beta, None if schedule is None else schedule["sweeps"][steps])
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
