"""Rare-event estimator of Gaussian cone probabilities P = Prob(A z >= 0), z ~ N(0, I_k).

What it is for: the force volume V_f = |S^(k-1)| * P is exponentially small in Delta Z
(SCIENCE.md section 4), far below what plain Monte Carlo can see.  This module returns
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

The kernels use only quantities fixed before a run (the EP fit, beta), never the
covariance of the particles being moved: that avoids the self-covariance bias described
in the force-volume notes (section 2c).  Subset simulation needs about -log P / log 2
levels, each adding ~1/N to var(log P); the Gaussian path needs a number of steps set by
how far the EP fit is from the truncated normal, which grows far more slowly.

What it must not do: reduce redundant rows, compute solid angles or pick methods (that
is jamming.forcevolume), or return a number without saying whether it converged.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.optimize import linprog
from scipy.special import erfcx

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class RareEventResult:
    """log P = log Prob(A z >= 0) from n_runs independent SMC runs.

    log_p is the log of the mean of the runs' probabilities (unbiased in P);
    log_p_stderr its delta-method standard error from the spread of the runs.
    converged is False when any run stopped at the level cap: log_p is then a
    partial (not trustworthy) estimate, also flagged in diagnostics["warning"].
    """

    log_p: float
    log_p_stderr: float
    run_log_p: np.ndarray
    n_levels: np.ndarray
    converged: bool
    seconds: float
    diagnostics: dict = field(default_factory=dict)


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


# ------------------------------------------------------------------ Gaussian fit (EP)


def _ep_fit(A, max_iter=200, damping=0.5, tol=1e-6):
    """Parallel EP for N(0, I) truncated to {A z >= 0}: returns mu, Sigma, info.

    Sites are 1-D Gaussians on s_c = a_c . z; truncation to a half-line always shrinks
    the variance, so site precisions are >= 0 and the fit stays positive definite.
    """
    m, k = A.shape
    tau = np.zeros(m)
    nu = np.zeros(m)
    eye = np.eye(k)
    mu = np.zeros(k)
    sigma = eye.copy()
    it = 0
    delta = np.inf
    for it in range(1, max_iter + 1):
        a_sig = A @ sigma
        v = np.einsum("ij,ij->i", a_sig, A)
        mvec = A @ mu
        tau_cav = 1.0 / v - tau
        nu_cav = mvec / v - nu
        ok = tau_cav > 1e-12
        sd = 1.0 / np.sqrt(np.where(ok, tau_cav, 1.0))
        mc = np.where(ok, nu_cav, 0.0) * sd * sd
        zz = mc / sd
        lam = math.sqrt(2.0 / math.pi) / erfcx(-zz / math.sqrt(2.0))
        ratio = np.clip(1.0 - lam * (zz + lam), 1e-12, 1.0)
        var_t = sd * sd * ratio
        mean_t = mc + sd * lam
        tau_new = np.maximum(1.0 / var_t - tau_cav, 0.0)
        nu_new = mean_t / var_t - nu_cav
        tau_new = np.where(ok, tau_new, tau)
        nu_new = np.where(ok, nu_new, nu)
        tau = (1.0 - damping) * tau + damping * tau_new
        nu = (1.0 - damping) * nu + damping * nu_new
        prec = eye + (A * tau[:, None]).T @ A
        chol = np.linalg.cholesky(prec)
        inv_chol = np.linalg.solve(chol, eye)
        sigma_new = inv_chol.T @ inv_chol
        mu_new = sigma_new @ (A.T @ nu)
        delta = max(np.max(np.abs(mu_new - mu)), np.max(np.abs(sigma_new - sigma)))
        mu, sigma = mu_new, sigma_new
        if delta < tol:
            break
    return mu, 0.5 * (sigma + sigma.T), {"ep_iterations": it, "ep_delta": float(delta)}


# ------------------------------------------------------------------- numba kernels


@njit(cache=True)
def _ess_sweep(X, BX, HX, NU, BN, HN, b0, gvec, mt, mu2, mt2, beta, cq, seed, max_shrink, moves):
    """One sweep per particle, in whitened coordinates x: an elliptical slice move, then
    the scale moves x -> rho x (moves & 4) and z -> rho z (moves & 2); moves & 1 = ESS.

    Target pi(x) ~ N(x; 0, s I) * exp(l(x)) * 1{b0 + B x >= 0}, with
    l(x) = -beta/2 x.(H - I)x - beta gvec.x; NU rows are the N(0, s I) draws.
    The constraints cut the ellipse x cos t + nu sin t analytically (the arc containing
    t = 0); the smooth factor exp(l) is handled by shrinkage, which is cheap because
    l(t) is a trigonometric quadratic with five precomputed coefficients.
    Returns (sum |t|, sum arc length, total shrinks, capped moves, rounding skips).
    """
    np.random.seed(seed)
    n, m = BX.shape
    k = X.shape[1]
    sum_t = 0.0
    sum_arc = 0.0
    n_shrink = 0
    n_cap = 0
    n_round = 0
    for i in range(n):
        lo = -np.inf
        hi = np.inf
        for c in range(m):
            d = b0[c]
            a = BX[i, c]
            b = BN[i, c]
            r2 = a * a + b * b
            if d >= 0.0 and r2 <= d * d:
                continue
            r = math.sqrt(r2)
            if r <= 0.0:
                continue
            q = -d / r
            if q <= -1.0:
                continue
            if q >= 1.0:
                n_round += 1
                continue
            ph = math.atan2(b, a)
            al = math.acos(q)
            s0 = (ph + al) % _TWO_PI
            e0 = s0 + _TWO_PI - 2.0 * al
            if e0 > _TWO_PI:
                n_round += 1  # t = 0 itself violates this row by rounding
                continue
            if s0 < hi:
                hi = s0
            if e0 - _TWO_PI > lo:
                lo = e0 - _TWO_PI
        if hi == np.inf:
            lo = -_TWO_PI * np.random.random()
            hi = lo + _TWO_PI
        sum_arc += hi - lo
        xx = 0.0
        xh = 0.0
        xn = 0.0
        xhn = 0.0
        nn = 0.0
        nhn = 0.0
        gx = 0.0
        gn = 0.0
        for j in range(k):
            xj = X[i, j]
            nj = NU[i, j]
            xx += xj * xj
            xh += xj * HX[i, j]
            xn += xj * nj
            xhn += xj * HN[i, j]
            nn += nj * nj
            nhn += nj * HN[i, j]
            gx += gvec[j] * xj
            gn += gvec[j] * nj
        pxx = beta * (xh - xx)
        pxn = beta * (xhn - xn)
        pnn = beta * (nhn - nn)
        gx *= beta
        gn *= beta
        l0 = -0.5 * pxx - gx
        logy = l0 + math.log(np.random.random())
        t = 0.0
        accepted = False
        for it in range(max_shrink):
            t = lo + (hi - lo) * np.random.random()
            ct = math.cos(t)
            st = math.sin(t)
            lt = -0.5 * (ct * ct * pxx + 2.0 * ct * st * pxn + st * st * pnn) - (ct * gx + st * gn)
            if lt >= logy:
                accepted = True
                n_shrink += it
                break
            if t < 0.0:
                lo = t
            else:
                hi = t
        if not accepted:
            n_cap += 1
            n_shrink += max_shrink
            t = 0.0
        if not (moves & 1):
            t = 0.0
        sum_t += abs(t)
        ct = math.cos(t)
        st = math.sin(t)
        for j in range(k):
            X[i, j] = X[i, j] * ct + NU[i, j] * st
            HX[i, j] = HX[i, j] * ct + HN[i, j] * st
        # the bounds of the scale move (a) are found in the same pass over the rows
        rho_lo = 0.0
        rho_hi = np.inf
        for c in range(m):
            a = BX[i, c] * ct + BN[i, c] * st
            BX[i, c] = a
            # b0 / (-a) < rho_hi without a division per row
            if a < 0.0 and b0[c] < -a * rho_hi:
                rho_hi = b0[c] / (-a)
            elif a > 0.0 and b0[c] < 0.0 and -b0[c] > a * rho_lo:
                rho_lo = -b0[c] / a
        # ESS barely changes scales (its mixing in |x| is very slow), so two scale
        # moves follow, each sampling rho^(k-1) exp(-qq rho^2/2 + gg rho) exactly
        # along a ray: (a) x -> rho x about the EP mean, cut by the polytope;
        # (b) z -> rho z about the apex, where the cone imposes nothing.
        # Target in x: log pi = -x.(beta H + cq I)x / 2 - beta g.x.
        xx2 = 0.0
        xh2 = 0.0
        gxu = 0.0
        xm = 0.0
        for j in range(k):
            xj = X[i, j]
            xx2 += xj * xj
            xh2 += xj * HX[i, j]
            gxu += gvec[j] * xj
            xm += xj * mt[j]
        rho_x = 1.0
        if moves & 4:
            rho_x = _radial_slice(k, beta * xh2 + cq * xx2, -beta * gxu, rho_lo, rho_hi)
            xx2 *= rho_x * rho_x
            xh2 *= rho_x * rho_x
            gxu *= rho_x
            xm *= rho_x
        rho_z = 1.0
        if moves & 2:
            # z = mu + L x: |z|^2 = mu2 + 2 g.x + x.Hx and z.Sigma^-1 z = |mt + x|^2
            z2 = mu2 + 2.0 * gxu + xh2
            zsz = mt2 + 2.0 * xm + xx2
            zsm = mt2 + xm
            rho_z = _radial_slice(k, beta * z2 + cq * zsz, cq * zsm, 0.0, np.inf)
        if rho_x != 1.0 or rho_z != 1.0:
            # x -> rho_x x, then z -> rho_z z, in one pass
            for j in range(k):
                X[i, j] = rho_z * rho_x * X[i, j] + (rho_z - 1.0) * mt[j]
                HX[i, j] = rho_z * rho_x * HX[i, j] + (rho_z - 1.0) * gvec[j]
            for c in range(m):
                BX[i, c] = rho_z * (b0[c] + rho_x * BX[i, c]) - b0[c]
    return sum_t, sum_arc, n_shrink, n_cap, n_round


@njit(cache=True)
def _radial_logp(rho, k, qq, gg, lo, hi):
    if rho <= lo or rho >= hi or rho <= 0.0:
        return -np.inf
    return (k - 1) * math.log(rho) - 0.5 * qq * rho * rho + gg * rho


@njit(cache=True)
def _radial_slice(k, qq, gg, lo, hi):
    """One slice-sampling update (stepping out, Neal 2003) of the scale rho, from rho = 1,
    for p(rho) ~ rho^(k-1) exp(-qq rho^2 / 2 + gg rho) on (lo, hi): log-concave.

    qq and gg are quadratic and linear in the current length, so the width 1/sqrt(qq)
    is a fixed length along the ray."""
    if not (lo < 1.0 < hi):
        return 1.0
    # The width must depend on the ray only, not on the point on it (or detailed
    # balance breaks): 1/sqrt(qq) is the Gaussian scale of |z| along this ray.
    if qq <= 0.0:
        return 1.0
    w = 1.0 / math.sqrt(qq)
    logy = _radial_logp(1.0, k, qq, gg, lo, hi) + math.log(np.random.random())
    left = 1.0 - w * np.random.random()
    right = left + w
    j = int(20 * np.random.random())
    kk = 19 - j
    while j > 0 and _radial_logp(left, k, qq, gg, lo, hi) > logy:
        left -= w
        j -= 1
    while kk > 0 and _radial_logp(right, k, qq, gg, lo, hi) > logy:
        right += w
        kk -= 1
    for _ in range(200):
        rho = left + (right - left) * np.random.random()
        if _radial_logp(rho, k, qq, gg, lo, hi) >= logy:
            return rho
        if rho < 1.0:
            left = rho
        else:
            right = rho
    return 1.0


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


class _Whitened:
    """The cone and both Gaussians in the coordinates x with z = mu + L x."""

    def __init__(self, A, mu, sigma):
        try:
            self.L = np.linalg.cholesky(sigma)
        except np.linalg.LinAlgError:
            # any square root works (only L L^T = Sigma is used); clip rounding noise
            vals, vecs = np.linalg.eigh(sigma)
            self.L = vecs * np.sqrt(np.maximum(vals, 1e-300 + 1e-14 * vals.max()))
        self.mu = mu
        self.B = np.ascontiguousarray(A @ self.L)
        self.Bt = np.ascontiguousarray(self.B.T)
        self.b0 = A @ mu
        self.H = np.ascontiguousarray(self.L.T @ self.L)
        self.gvec = self.L.T @ mu
        self.mu2 = float(mu @ mu)
        self.mt = np.linalg.solve(self.L, mu)  # L^-1 mu; note H mt = L^T mu = gvec
        self.mt2 = float(self.mt @ self.mt)
        self.logdet_l = float(np.linalg.slogdet(self.L)[1])
        self.k = A.shape[1]

    def log_ratio(self, X, HX, c):
        """U(x) = log phi(z) - log q0(z), both normalised, q0 = N(mu, c Sigma)."""
        z2 = self.mu2 + 2.0 * (X @ self.gvec) + np.einsum("ij,ij->i", X, HX)
        x2 = np.einsum("ij,ij->i", X, X)
        return -0.5 * z2 + x2 / (2.0 * c) + 0.5 * self.k * math.log(c) + self.logdet_l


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
            st, sa, ns, nc, nr = _ess_sweep(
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
        return RareEventResult(
            log_p=lp,
            log_p_stderr=0.0,
            run_log_p=np.full(n_runs, lp),
            n_levels=np.zeros(n_runs, dtype=int),
            converged=True,
            seconds=time.perf_counter() - t0,
            diagnostics={"m": m, "k": 1, "method": "exact-k1", "empty_interior": not same},
        )
    margin, interior = _interior_margin(A)
    diagnostics = {"m": m, "k": k, "interior_margin": margin, "method": "ep-smc"}
    if margin <= 1e-10:
        diagnostics["empty_interior"] = True
        diagnostics["warning"] = "the cone has no interior (LP margin <= 1e-10): P = 0 exactly"
        return RareEventResult(
            log_p=-math.inf,
            log_p_stderr=0.0,
            run_log_p=np.full(n_runs, -math.inf),
            n_levels=np.zeros(n_runs, dtype=int),
            converged=True,
            seconds=time.perf_counter() - t0,
            diagnostics=diagnostics,
        )
    diagnostics["empty_interior"] = False

    mu, sigma, ep_info = _ep_fit(A, max_iter=ep_max_iter, damping=ep_damping)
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
    w = _Whitened(A, mu, sigma)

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
    return RareEventResult(
        log_p=float(log_p),
        log_p_stderr=stderr,
        run_log_p=run_log_p,
        n_levels=n_levels,
        converged=converged,
        seconds=time.perf_counter() - t0,
        diagnostics=diagnostics,
    )
