"""The start Gaussian of the rare-event estimator: an expectation-propagation fit of the
standard normal truncated to the cone, and the whitened coordinates built on it.

Expectation propagation (Cunningham, Hennig & Lacoste-Julien 2011) fits N(mu, Sigma) to
N(0, I) truncated to {A z >= 0}. The rare-event estimate is exact whatever the quality of
this fit; the fit only sets the cost. ``Whitened`` holds the cone and both Gaussians in
the coordinates x with z = mu + L x (Sigma = L L^T), where the kernels of
``jamming.forcevolume.rare_event_kernels`` move the particles. No sampling happens here.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import erfcx


def ep_fit(A, max_iter=200, damping=0.5, tol=1e-6):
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
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is reported after the loop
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


class Whitened:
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
