"""Cones with a known solid angle, and physics-like force cones, for the force-volume stage.

Every closed-form cone is returned as ``(rows, log_p)``: the constraint rows A of
``K = {z : A z >= 0}`` and ``log_p = log Prob(A z >= 0)`` for z ~ N(0, I_k), so the solid
angle is ``V = |S^(k-1)| exp(log_p)`` (docs/science.md section 8). The Gram matrices that
``jamming.forcevolume.orthant`` integrates are here too. ``force_cone`` builds the
physics-like cones of the method study (pinched or uniform forces), which have no closed
form. Nothing here estimates anything: these are the answers the estimators are
checked against (tests, benchmarks, the work-precision chart).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "direct_sum",
    "equicorrelated",
    "equicorrelated_log_p",
    "force_cone",
    "orthant",
    "polygon_cone",
    "weyl_a",
    "weyl_a_gram",
    "weyl_a_sum_zero",
    "weyl_b_gram",
]


def orthant(k: int) -> tuple[np.ndarray, float]:
    """The positive orthant of R^k: rows I_k, P = 2^-k."""
    return np.eye(k), -k * math.log(2.0)


def polygon_cone(n_sides: int, half_angle: float) -> tuple[np.ndarray, float]:
    """Cone over a regular spherical n-gon around e_3 (rays at ``half_angle`` from e_3).

    Rows: the inward facet normals ``r_j x r_(j+1)`` of consecutive rays, not normalised
    (divide by their norms where unit rows are needed). log P = log(Omega / 4 pi), Omega
    the polygon's area as a fan of Van Oosterom-Strackee triangles around e_3.
    """
    from jamming.forcevolume.exact import van_oosterom_strackee

    ang = 2 * np.pi * np.arange(n_sides) / n_sides
    rays = np.c_[
        np.sin(half_angle) * np.cos(ang),
        np.sin(half_angle) * np.sin(ang),
        np.full(n_sides, np.cos(half_angle)),
    ]
    nxt = np.roll(rays, -1, axis=0)
    normals = np.cross(rays, nxt)
    omega = van_oosterom_strackee(np.broadcast_to([0, 0, 1.0], (n_sides, 3)), rays, nxt).sum()
    return normals, math.log(omega / (4 * math.pi))


def equicorrelated_log_p(k: int, rho: float) -> float:
    """log Prob(X_i >= 0 for all i), X ~ N(0, (1 - rho) I + rho 11^T), 0 < rho < 1.

    1/(k + 1) exactly at rho = 1/2; otherwise the 1-D integral
    int phi(t) Phi(t sqrt(rho / (1 - rho)))^k dt (quadrature, relative error ~1e-12).
    """
    if rho == 0.5:
        return -math.log(k + 1)
    from scipy.integrate import quad
    from scipy.stats import norm

    s = math.sqrt(rho / (1.0 - rho))
    val, _ = quad(
        lambda t: math.exp(norm.logpdf(t) + k * norm.logcdf(t * s)),
        -np.inf,
        np.inf,
        epsabs=0.0,
        epsrel=1e-12,
        limit=200,
    )
    return math.log(val)


def equicorrelated(k: int, rho: float) -> tuple[np.ndarray, float]:
    """k unit rows with pairwise correlation rho (Cholesky factor of their Gram matrix)."""
    gram = np.full((k, k), rho)
    np.fill_diagonal(gram, 1.0)
    return np.linalg.cholesky(gram), equicorrelated_log_p(k, rho)


def weyl_a_gram(m: int) -> np.ndarray:
    """Gram matrix of the facet normals of the Weyl chamber A_m: P = 1/(m+1)!."""
    return np.eye(m) - 0.5 * (np.eye(m, k=1) + np.eye(m, k=-1))


def weyl_a(m: int) -> tuple[np.ndarray, float]:
    """Weyl chamber A_m (x_1 >= ... >= x_(m+1) on the sum-zero plane) as the Cholesky rows
    of its Gram matrix: a thin, anisotropic simplicial cone, P = 1/(m+1)!."""
    return np.linalg.cholesky(weyl_a_gram(m)), -math.lgamma(m + 2)


def weyl_a_sum_zero(m: int) -> tuple[np.ndarray, float]:
    """The same chamber A_m with rows (e_i - e_(i+1)) / sqrt 2 written in an orthonormal
    basis of the sum-zero plane of R^(m+1) (``scipy.linalg.null_space``)."""
    import scipy.linalg

    rows = (np.eye(m + 1)[:-1] - np.eye(m + 1)[1:]) / math.sqrt(2)
    return rows @ scipy.linalg.null_space(np.ones((1, m + 1))), -math.lgamma(m + 2)


def weyl_b_gram(m: int) -> np.ndarray:
    """Gram matrix of the Weyl chamber B_m (x_1 >= ... >= x_m >= 0): P = 1/(2^m m!)."""
    eye = np.eye(m)
    a = np.array([(eye[i] - eye[i + 1]) / math.sqrt(2) for i in range(m - 1)] + [eye[m - 1]])
    return a @ a.T


def direct_sum(*blocks: np.ndarray) -> np.ndarray:
    """Rows of the product cone K_1 x K_2 x ...: block-diagonal; P = P_1 P_2 ..."""
    out = np.zeros((sum(b.shape[0] for b in blocks), sum(b.shape[1] for b in blocks)))
    i = j = 0
    for b in blocks:
        out[i : i + b.shape[0], j : j + b.shape[1]] = b
        i += b.shape[0]
        j += b.shape[1]
    return out


def force_cone(n_contacts: int, k: int, rng: np.random.Generator, model: str = "exp") -> np.ndarray:
    """A physics-like force cone: unit rows of an orthonormal F (n_contacts x k) whose
    column space holds a positive force vector v0 (F = QR of [v0, Gaussian columns]).

    ``model="exp"``: v0 ~ Exp(1); many near-zero forces pinch the cone (log V_f about
    -7.5 nats per extra state). ``model="unif"``: v0 ~ U(0.5, 1.5), forces bounded away
    from 0 (about -1.6 nats per state). No closed form (docs/science.md section 8).
    """
    if model not in ("exp", "unif"):
        raise ValueError(f"model must be 'exp' or 'unif', got {model!r}")
    v0 = (
        rng.exponential(size=n_contacts)
        if model == "exp"
        else rng.uniform(0.5, 1.5, size=n_contacts)
    )
    F, _ = np.linalg.qr(np.column_stack([v0, rng.standard_normal((n_contacts, k - 1))]))
    if F[:, 0].sum() < 0:
        F = -F
    return F / np.linalg.norm(F, axis=1)[:, None]
