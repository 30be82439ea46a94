"""Gaussian orthant (box) probabilities with relative accuracy: Botev's minimax tilting.

``P = Prob(l <= X <= u)`` for ``X ~ N(0, Sigma)`` with Sigma positive definite, by the
minimax exponentially tilted importance sampler of Botev, "The normal law under linear
restrictions: simulation and estimation via minimax tilting", JRSS-B 79 (2017) 125-148
(the algorithm of the R package TruncatedNormal, ``mvNcdf``). It is the tool for
*simplicial* cones: the Gaussian measure of ``{z : A z >= 0}`` with A square and
invertible is the orthant probability of ``Sigma = A A^T``.

Why not ``scipy.stats.multivariate_normal.cdf``: in scipy 1.17 its tolerance is an
absolute error, so it is wrong by orders of magnitude at P ~ 1e-20 (measured:
docs/science.md section 8). Minimax tilting has vanishing relative error and gives a
deterministic upper bound ``exp(psi*)`` on P for free.

Everything is in log space (P = e^-368 for the Weyl chamber A_100 is routine).
This module must not know about packings, cones or solid angles: it only integrates a
Gaussian over a box.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy import optimize, special

from jamming.estimate import Estimate

_LOG_SQRT_2PI = 0.5 * np.log(2.0 * np.pi)


@dataclass(kw_only=True)
class OrthantResult(Estimate):
    """Estimate of P = Prob(l <= X <= u), X ~ N(0, Sigma), kept in log space.

    - ``value``: P (underflows to 0 long before ``log_p`` does: use ``log_p``);
      ``stderr``: its one-sigma standard error (= ``value * log_stderr``).
    - ``log_p``: log P; ``log_stderr``: the relative standard error of P (= the standard
      error of log P to first order).
    - ``log_upper_bound``: Botev's deterministic bound psi* >= log P, valid when
      ``converged``; ``n_samples``, ``seconds``: the sample size and wall time.

    ``converged`` is False when the saddle-point solve failed or an importance weight
    exceeded the bound (then the estimate is not trustworthy).
    """

    log_p: float
    log_stderr: float
    log_upper_bound: float
    n_samples: int
    seconds: float


def _result(log_p, log_stderr, log_upper_bound, converged, n_samples, start, diagnostics):
    value = math.exp(log_p) if log_p > -745.0 else 0.0
    return OrthantResult(
        value=value,
        stderr=value * log_stderr,
        converged=converged,
        diagnostics=diagnostics,
        log_p=log_p,
        log_stderr=log_stderr,
        log_upper_bound=log_upper_bound,
        n_samples=n_samples,
        seconds=time.perf_counter() - start,
    )


def log_normal_mass(a, b) -> np.ndarray:
    """log(Phi(b) - Phi(a)) elementwise for a <= b, accurate in both tails."""
    a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    out = np.empty(a.shape)
    upper = a > 0  # both in the upper tail: use Q(a) - Q(b)
    lower = b < 0  # both in the lower tail: mirror
    mid = ~(upper | lower)
    if upper.any():
        qa = special.log_ndtr(-a[upper])
        qb = special.log_ndtr(-b[upper])
        out[upper] = qa + _log1mexp(qb - qa)
    if lower.any():
        qa = special.log_ndtr(b[lower])
        qb = special.log_ndtr(a[lower])
        out[lower] = qa + _log1mexp(qb - qa)
    if mid.any():
        out[mid] = np.log1p(-special.ndtr(a[mid]) - special.ndtr(-b[mid]))
    return out


def _log1mexp(d: np.ndarray) -> np.ndarray:
    """log(1 - exp(d)) for d <= 0 (d = -inf gives 0)."""
    d = np.asarray(d, dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(d > -np.log(2.0), np.log(-np.expm1(d)), np.log1p(-np.exp(d)))


def truncated_normal(lower, upper, rng: np.random.Generator) -> np.ndarray:
    """Exact draws of N(0, 1) truncated to [lower, upper] (vectors), also in far tails.

    Botev's ``trandn``: Rayleigh-proposal rejection in the tails (|bound| > 0.66),
    plain rejection for wide central intervals, inverse transform for narrow ones.
    """
    lower, upper = np.broadcast_arrays(np.asarray(lower, float), np.asarray(upper, float))
    lower, upper = lower.ravel(), upper.ravel()
    x = np.empty(lower.shape)
    a = 0.66
    right = lower > a
    left = upper < -a
    mid = ~(right | left)
    if right.any():
        x[right] = _tail_draw(lower[right], upper[right], rng)
    if left.any():
        x[left] = -_tail_draw(-upper[left], -lower[left], rng)
    if mid.any():
        x[mid] = _central_draw(lower[mid], upper[mid], rng)
    return x


def _tail_draw(lo: np.ndarray, hi: np.ndarray, rng) -> np.ndarray:
    """Draws on [lo, hi] with lo > 0 by rejection from the Rayleigh tail (Marsaglia)."""
    c = 0.5 * lo**2
    f = np.expm1(c - 0.5 * hi**2)  # -1 when hi = inf
    x = c - np.log1p(rng.random(lo.size) * f)
    todo = np.flatnonzero(rng.random(lo.size) ** 2 * x > c)
    while todo.size:
        y = c[todo] - np.log1p(rng.random(todo.size) * f[todo])
        ok = rng.random(todo.size) ** 2 * y <= c[todo]
        x[todo[ok]] = y[ok]
        todo = todo[~ok]
    return np.sqrt(2.0 * x)


def _central_draw(lo: np.ndarray, hi: np.ndarray, rng) -> np.ndarray:
    x = np.empty(lo.size)
    wide = (hi - lo) > 2.0
    if wide.any():
        idx = np.flatnonzero(wide)
        out = np.empty(idx.size)
        todo = np.arange(idx.size)
        while todo.size:
            z = rng.standard_normal(todo.size)
            ok = (z >= lo[idx[todo]]) & (z <= hi[idx[todo]])
            out[todo[ok]] = z[ok]
            todo = todo[~ok]
        x[idx] = out
    narrow = ~wide
    if narrow.any():
        # Both bounds lie in [-2.66, 2.66] here, so the cdf difference is well resolved.
        pl = special.ndtr(lo[narrow])
        ph = special.ndtr(hi[narrow])
        x[narrow] = special.ndtri(pl + (ph - pl) * rng.random(int(narrow.sum())))
        x[narrow] = np.clip(x[narrow], lo[narrow], hi[narrow])
    return x


def cholesky_permuted(sigma: np.ndarray, lower: np.ndarray, upper: np.ndarray):
    """Cholesky factor with Botev's greedy variable ordering (most constrained first).

    Returns (L, lower, upper, perm) with Sigma[perm][:, perm] = L L^T.
    Raises ValueError when Sigma is not positive definite.
    """
    sig = np.array(sigma, dtype=float)
    lo = np.array(lower, dtype=float)
    hi = np.array(upper, dtype=float)
    d = lo.size
    perm = np.arange(d)
    chol = np.zeros((d, d))
    z = np.zeros(d)
    eps = np.finfo(float).eps
    for j in range(d):
        rest = np.arange(j, d)
        s = np.diag(sig)[rest] - np.sum(chol[rest, :j] ** 2, axis=1)
        s = np.sqrt(np.maximum(s, eps))
        shift = chol[rest, :j] @ z[:j]
        score = log_normal_mass((lo[rest] - shift) / s, (hi[rest] - shift) / s)
        k = j + int(np.argmin(score))
        if k != j:
            sig[[j, k], :] = sig[[k, j], :]
            sig[:, [j, k]] = sig[:, [k, j]]
            chol[[j, k], :] = chol[[k, j], :]
            lo[[j, k]] = lo[[k, j]]
            hi[[j, k]] = hi[[k, j]]
            perm[[j, k]] = perm[[k, j]]
        s = sig[j, j] - np.sum(chol[j, :j] ** 2)
        if s < -1e-10 * max(1.0, sig[j, j]):
            raise ValueError("Sigma is not positive definite (Cholesky pivot < 0)")
        if s <= 1e-14 * max(1.0, sig[j, j]):
            raise ValueError(f"Sigma is (numerically) singular: pivot {s:.3g} at step {j} of {d}")
        chol[j, j] = np.sqrt(s)
        chol[j + 1 :, j] = (sig[j + 1 :, j] - chol[j + 1 :, :j] @ chol[j, :j]) / chol[j, j]
        tl = (lo[j] - chol[j, :j] @ z[:j]) / chol[j, j]
        tu = (hi[j] - chol[j, :j] @ z[:j]) / chol[j, j]
        w = log_normal_mass(tl, tu)
        z[j] = (
            np.exp(-0.5 * tl**2 - w - _LOG_SQRT_2PI) - np.exp(-0.5 * tu**2 - w - _LOG_SQRT_2PI)
        )[()]
    return chol, lo, hi, perm


def _grad_psi(y, L, lo, hi):
    """Gradient and Jacobian of Botev's psi in (x, mu) (the saddle-point equations)."""
    d = lo.size
    x = np.zeros(d)
    mu = np.zeros(d)
    x[: d - 1] = y[: d - 1]
    mu[: d - 1] = y[d - 1 :]
    c = L @ x
    lt = lo - mu - c
    ut = hi - mu - c
    w = log_normal_mass(lt, ut)
    with np.errstate(invalid="ignore", over="ignore"):
        pl = np.exp(-0.5 * lt**2 - w - _LOG_SQRT_2PI)
        pu = np.exp(-0.5 * ut**2 - w - _LOG_SQRT_2PI)
    p = pl - pu
    dfdx = -mu[: d - 1] + L[:, : d - 1].T @ p
    dfdm = mu - x + p
    grad = np.concatenate([dfdx, dfdm[: d - 1]])
    lt = np.where(np.isinf(lt), 0.0, lt)
    ut = np.where(np.isinf(ut), 0.0, ut)
    dp = -(p**2) + lt * pl - ut * pu
    dl = dp[:, None] * L
    mx = (dl - np.eye(d))[: d - 1, : d - 1]
    xx = (L.T @ dl)[: d - 1, : d - 1]
    jac = np.block([[xx, mx.T], [mx, np.diag(1.0 + dp[: d - 1])]])
    return grad, jac


def _psi(x, L, lo, hi, mu) -> float:
    x = np.append(x, 0.0)
    mu = np.append(mu, 0.0)
    c = L @ x
    return float(np.sum(log_normal_mass(lo - mu - c, hi - mu - c) + 0.5 * mu**2 - x * mu))


def _log_weights(n, L, lo, hi, mu, rng) -> np.ndarray:
    """log importance weights of n draws from the minimax-tilted proposal."""
    d = lo.size
    mu = np.append(mu, 0.0)
    z = np.zeros((d, n))
    logw = np.zeros(n)
    for k in range(d - 1):
        col = L[k, :k] @ z[:k]
        tl = lo[k] - mu[k] - col
        tu = hi[k] - mu[k] - col
        z[k] = mu[k] + truncated_normal(tl, tu, rng)
        logw += log_normal_mass(tl, tu) + 0.5 * mu[k] ** 2 - mu[k] * z[k]
    col = L[d - 1] @ z
    logw += log_normal_mass(lo[d - 1] - col, hi[d - 1] - col)
    return logw


def orthant_probability(
    sigma,
    lower=None,
    upper=None,
    n_samples: int = 4000,
    rng: np.random.Generator | int | None = None,
) -> OrthantResult:
    """log Prob(lower <= X <= upper) for X ~ N(0, sigma); default lower = 0, upper = inf.

    Raises ValueError for a matrix that is not square, symmetric and positive definite.
    """
    start = time.perf_counter()
    sigma = np.asarray(sigma, dtype=float)
    if sigma.ndim != 2 or sigma.shape[0] != sigma.shape[1] or sigma.shape[0] == 0:
        raise ValueError(f"sigma must be a non-empty square matrix, got shape {sigma.shape}")
    if not np.all(np.isfinite(sigma)):
        raise ValueError("sigma contains NaN or infinite entries")
    if not np.allclose(sigma, sigma.T, rtol=1e-10, atol=1e-12):
        raise ValueError("sigma must be symmetric")
    d = sigma.shape[0]
    lower = np.zeros(d) if lower is None else np.broadcast_to(np.asarray(lower, float), (d,)).copy()
    upper = (
        np.full(d, np.inf)
        if upper is None
        else np.broadcast_to(np.asarray(upper, float), (d,)).copy()
    )
    if np.any(lower > upper):
        raise ValueError("lower bounds must not exceed upper bounds")
    if n_samples < 2:
        raise ValueError(f"n_samples must be >= 2, got {n_samples}")
    rng = np.random.default_rng(rng)

    if d == 1:
        s = np.sqrt(sigma[0, 0])
        if not s > 0:
            raise ValueError("sigma is not positive definite")
        lp = float(log_normal_mass(lower / s, upper / s)[0])
        return _result(lp, 0.0, lp, True, 0, start, {"exact": True})

    chol, lo, hi, perm = cholesky_permuted(sigma, lower, upper)
    diag = np.diag(chol).copy()
    L = chol / diag[:, None] - np.eye(d)
    lo = lo / diag
    hi = hi / diag

    sol = optimize.root(_grad_psi, np.zeros(2 * d - 2), args=(L, lo, hi), jac=True, method="hybr")
    grad, _ = _grad_psi(sol.x, L, lo, hi)
    grad_norm = float(np.max(np.abs(grad))) if grad.size else 0.0
    x, mu = sol.x[: d - 1], sol.x[d - 1 :]
    log_bound = _psi(x, L, lo, hi, mu)
    logw = _log_weights(n_samples, L, lo, hi, mu, rng)
    wmax = float(np.max(logw))
    w = np.exp(logw - wmax)
    mean = float(np.mean(w))
    log_p = wmax + np.log(mean)
    rel = float(np.std(w, ddof=1) / np.sqrt(n_samples) / mean)
    # At the saddle point every weight is <= exp(psi*): a weight above it means the
    # root solve did not find the minimax point (the "sliver" failure).
    bound_ok = wmax <= log_bound + 1e-8 * max(1.0, abs(log_bound))
    converged = bool(sol.success and grad_norm < 1e-6 and bound_ok and np.isfinite(log_p))
    diagnostics = {
        "root_success": bool(sol.success),
        "root_message": str(sol.message),
        "grad_norm": grad_norm,
        "max_log_weight": wmax,
        "bound_ok": bool(bound_ok),
        "perm": perm.tolist(),
    }
    return _result(
        float(log_p), rel, float(log_bound), converged, int(n_samples), start, diagnostics
    )
