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


def whitened_sweep(w, X, BX, HX, NU, beta, cq, seed, max_shrink, moves):
    """One :func:`~jamming.forcevolume.rare_event_kernels.ess_sweep` of the rows of X along
    the draws NU, with the constants of the whitened cone ``w``; X, BX = X B^T and
    HX = X H are updated in place. Returns the kernel's counters."""
    BN = np.ascontiguousarray(NU @ w.Bt)
    HN = np.ascontiguousarray(NU @ w.H)
    return ess_sweep(
        X, BX, HX, NU, BN, HN, w.b0, w.gvec, w.mt, w.mu2, w.mt2, beta, cq, seed, max_shrink, moves
    )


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


def _draw_start(w, n0, n, rng, c):
    """n0 draws of q0 = N(0, c I) (whitened) in blocks of n rows (the test against the m
    rows is an (n, m) product); returns the draws inside the cone and how many there were."""
    kept = []
    n_in = 0
    for start in range(0, n0, n):
        X = rng.standard_normal((min(n, n0 - start), w.k)) * math.sqrt(c)
        inside = np.all(X @ w.Bt + w.b0 >= 0.0, axis=1)
        n_in += int(inside.sum())
        kept.append(X[inside])
    return np.concatenate(kept), n_in


def _initial_sample(w, n0, n, rng, c_start, min_fraction):
    """Draw n0 points from q0 = N(0, c I) (whitened), halving c until at least
    min_fraction of them land in the cone."""
    c = c_start
    for _ in range(60):
        X_in, n_in = _draw_start(w, n0, n, rng, c)
        if n_in >= min_fraction * n0:
            break
        c *= 0.5
    return c, X_in, n_in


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
    start_factor=1,
    full=None,
):
    """One run; start_factor * n direct draws of q0 estimate q0(K) (their cost is one
    product with the rows each, no sweeps), and n of those inside start the particles
    (distinct when there are enough).

    ``full``: when ``w`` holds only a subset S of the rows (the ones that cut, chosen
    before the run), the ``Whitened`` of every row. The run then estimates P(K_S) and
    ends with one more step whose incremental weight is the indicator of the full cone
    K: log P(K) = log P(K_S) + log (fraction of the final particles inside K), unbiased
    in P like every other step, whatever S is (S sets only the cost and the variance).
    ``diag["violated_rows"]`` lists the rows of ``full`` that some final particle
    violates (the pilot adds them to S)."""
    n0 = int(start_factor) * n
    if schedule is None:
        c, X_in, n_in = _initial_sample(w, n0, n, rng, c_start, min_fraction)
    else:
        c = schedule["c"]
        X_in, n_in = _draw_start(w, n0, n, rng, c)
    log_p = math.log(n_in / n0) if n_in > 0 else -math.inf
    diag = {"c": c, "q0_fraction": n_in / n0, "n_start": n0, "betas": [0.0]}
    if n_in == 0:
        diag["stop"] = "no initial sample inside the cone"
        return log_p, 0, False, diag, X_in
    # draws inside are iid from q0 restricted to K: take n of them, distinct if possible
    idx = rng.choice(n_in, size=n, replace=n_in < n)
    X = np.ascontiguousarray(X_in[idx])
    beta = 0.0
    steps = 0
    # sum of the weights' squared coefficients of variation (plus the binomial one of
    # the start); chi2 / n is var(log P) of a run if the moves decorrelated fully
    chi2 = (1.0 - n_in / n0) / (n_in / n0) * (n / n0)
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
            seed = int(rng.integers(1, 2**31 - 1))
            st, sa, ns, nc, nr = whitened_sweep(
                w, X, BX, HX, NU, beta, (1.0 - beta) / c, seed, max_shrink, moves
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
    if full is not None and converged:
        # rounding: a particle on a wall of S is inside (the same -1e-9 as final_outside)
        cut = X @ full.Bt + full.b0 < -1e-9
        inside = ~np.any(cut, axis=1)
        frac = float(np.mean(inside))
        log_p += math.log(frac) if frac > 0.0 else -math.inf
        if frac > 0.0:
            chi2 += (1.0 - frac) / frac
        diag["full_fraction"] = frac
        diag["violated_rows"] = np.flatnonzero(np.any(cut, axis=0)).tolist()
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
