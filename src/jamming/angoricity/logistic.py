"""The Numba kernel of the weighted logistic regression behind the "logistic" estimator.

Newton's method with step halving on the weighted two-state log-likelihood; returns the
coefficients and the inverse information (the iid covariance). Used by the pair
estimator and the shape test of :mod:`jamming.angoricity.pairs`.

This module must not know about local pressures, ladders or series: it is plain
numerics on a design matrix.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["logistic_newton"]


@njit(cache=True)
def _log1pexp(t):
    if t > 0:
        return t + math.log1p(math.exp(-t))
    return math.log1p(math.exp(t))


@njit(cache=True)
def _loglik(X, y, w, beta):
    n, p = X.shape
    total = 0.0
    for a in range(n):
        eta = 0.0
        for b in range(p):
            eta += X[a, b] * beta[b]
        total += w[a] * (y[a] * eta - _log1pexp(eta))
    return total


@njit(cache=True)
def logistic_newton(X, y, w, beta0, max_iter=100, tol=1e-10):
    """Weighted logistic regression by Newton's method with step halving.

    Returns (beta, covariance = inverse information, converged, iterations).
    """
    n, p = X.shape
    beta = beta0.copy()
    current = _loglik(X, y, w, beta)
    converged = False
    it = 0
    H = np.zeros((p, p))
    for it in range(1, max_iter + 1):  # noqa: B007 (it is returned: the iterations)
        grad = np.zeros(p)
        H[:, :] = 0.0
        for a in range(n):
            eta = 0.0
            for b in range(p):
                eta += X[a, b] * beta[b]
            if eta >= 0:
                e = math.exp(-eta)
                prob = 1.0 / (1.0 + e)
            else:
                e = math.exp(eta)
                prob = e / (1.0 + e)
            r = w[a] * (y[a] - prob)
            v = w[a] * prob * (1.0 - prob)
            for b in range(p):
                grad[b] += X[a, b] * r
                for c in range(p):
                    H[b, c] += X[a, b] * X[a, c] * v
        step = np.linalg.solve(H, grad)
        t = 1.0
        trial = beta + step
        value = _loglik(X, y, w, trial)
        halvings = 0
        while value < current - 1e-12 * abs(current) and halvings < 40:
            t *= 0.5
            trial = beta + t * step
            value = _loglik(X, y, w, trial)
            halvings += 1
        beta = trial
        change = current - value
        current = value
        if np.max(np.abs(t * step)) < tol or (abs(change) < 1e-14 * abs(current) and halvings == 0):
            converged = True
            break
    # Information at the solution.
    H[:, :] = 0.0
    for a in range(n):
        eta = 0.0
        for b in range(p):
            eta += X[a, b] * beta[b]
        prob = 1.0 / (1.0 + math.exp(-eta)) if eta >= 0 else math.exp(eta) / (1.0 + math.exp(eta))
        v = w[a] * prob * (1.0 - prob)
        for b in range(p):
            for c in range(p):
                H[b, c] += X[a, b] * X[a, c] * v
    return beta, np.linalg.inv(H), converged, it
