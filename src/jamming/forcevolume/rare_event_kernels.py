"""The Numba kernels of the rare-event estimator: one elliptical-slice sweep with the two
scale moves, and the radial slice sampler they use.

The kernels move particles in the whitened coordinates of ``jamming.forcevolume.gaussian_fit``
and use only quantities fixed before a run (the EP fit, beta), never the covariance of
the particles being moved: that avoids the self-covariance bias measured for the old
subset-simulation prototype (docs/science.md section 8). They are checked move by move
against a NumPy reference in the tests. Weights, resampling and tempering are the
driver's (``jamming.forcevolume.rare_event``); nothing here allocates per particle.
"""

# Numba has no Generator in these kernels' hot loops: each sweep seeds the legacy
# Mersenne Twister from the driver's Generator, which keeps runs bitwise reproducible
# (and lets the tests replay a sweep with numpy.random.RandomState).
# ruff: noqa: NPY002

from __future__ import annotations

import math

import numpy as np
from numba import njit

_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def ess_sweep(X, BX, HX, NU, BN, HN, b0, gvec, mt, mu2, mt2, beta, cq, seed, max_shrink, moves):
    """One sweep per particle, in whitened coordinates x: an elliptical slice move, then
    the scale moves x -> rho x (moves & 4) and z -> rho z (moves & 2); moves & 1 = ESS.
    moves & 8: the constraints are handled by shrinkage like the smooth factor (plain
    elliptical slice sampling on the whole ellipse, rows checked in order until the first
    violated one) instead of the analytic arc, which costs an atan2 and an acos for every
    row the ellipse crosses: with m >> k rows, most of the sweep.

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
    shrink_rows = (moves & 8) != 0
    for i in range(n):
        lo = -np.inf
        hi = np.inf
        for c in range(0 if shrink_rows else m):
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
            if lt >= logy and shrink_rows:
                # a row that t = 0 violates by rounding may keep that violation, no more
                for c in range(m):
                    v = b0[c] + BX[i, c] * ct + BN[i, c] * st
                    if v < 0.0 and v < b0[c] + BX[i, c]:
                        lt = -np.inf
                        break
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
            rho_x = radial_slice(k, beta * xh2 + cq * xx2, -beta * gxu, rho_lo, rho_hi)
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
            rho_z = radial_slice(k, beta * z2 + cq * zsz, cq * zsm, 0.0, np.inf)
        if rho_x != 1.0 or rho_z != 1.0:
            # x -> rho_x x, then z -> rho_z z, in one pass
            for j in range(k):
                X[i, j] = rho_z * rho_x * X[i, j] + (rho_z - 1.0) * mt[j]
                HX[i, j] = rho_z * rho_x * HX[i, j] + (rho_z - 1.0) * gvec[j]
            for c in range(m):
                BX[i, c] = rho_z * (b0[c] + rho_x * BX[i, c]) - b0[c]
    return sum_t, sum_arc, n_shrink, n_cap, n_round


@njit(cache=True)
def radial_logp(rho, k, qq, gg, lo, hi):
    if rho <= lo or rho >= hi or rho <= 0.0:
        return -np.inf
    return (k - 1) * math.log(rho) - 0.5 * qq * rho * rho + gg * rho


@njit(cache=True)
def radial_slice(k, qq, gg, lo, hi):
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
    logy = radial_logp(1.0, k, qq, gg, lo, hi) + math.log(np.random.random())
    left = 1.0 - w * np.random.random()
    right = left + w
    j = int(20 * np.random.random())
    kk = 19 - j
    while j > 0 and radial_logp(left, k, qq, gg, lo, hi) > logy:
        left -= w
        j -= 1
    while kk > 0 and radial_logp(right, k, qq, gg, lo, hi) > logy:
        right += w
        kk -= 1
    for _ in range(200):
        rho = left + (right - left) * np.random.random()
        if radial_logp(rho, k, qq, gg, lo, hi) >= logy:
            return rho
        if rho < 1.0:
            left = rho
        else:
            right = rho
    return 1.0
