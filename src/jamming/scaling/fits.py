"""The pure fits of the scaling stage: arrays in, a fitted line (or a closed form) out.

- :func:`fit_B`: Delta Z = B N sqrt(P), least squares through the origin over the ladder
  steps with P N^2 >= ``min_pn2`` (the scaling regime P N^2 >> 1; below it Delta Z is
  O(1) and set by finite-size effects) and P <= ``max_P`` (the law is the leading order
  near jamming: far above it the contacts saturate and Delta Z grows more slowly than
  sqrt(P); the fit through the origin weighs those largest Delta Z most);
- :func:`fit_force_volume`: ln V_f = ln C + Delta Z ln gamma, ordinary least squares on
  the median ln V_f at each Delta Z. Fitting in log space keeps every Delta Z at equal
  weight although V_f spans hundreds of decades;
- :func:`h_f_from_pc`, :func:`dz_c_from_pc`: the closed forms of h_f and delta z_c;
- :func:`angoricity_entropy`, :func:`fit_entropy_h_f`: the second estimate of h_f, from
  matching the force-volume entropy S_fv = ln P + ln V_f - Delta Z ln h_f to the integral
  of the measured angoricity.

Definitions: docs/science.md section 6. This module must not read files, resample series
or know about (d, N) systems: see :mod:`jamming.scaling.system` for that.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = [
    "LinearFit",
    "angoricity_entropy",
    "dz_c_from_pc",
    "fit_B",
    "fit_entropy_h_f",
    "fit_force_volume",
    "h_f_from_pc",
    "in_B_fit_range",
    "median_log_vf",
]


@dataclasses.dataclass(frozen=True)
class LinearFit:
    """A least-squares fit y = slope x + intercept, with its diagnostics."""

    slope: float
    intercept: float
    n_points: int
    rms_residual: float
    x_range: tuple[float, float]


def in_B_fit_range(P, N, min_pn2: float, max_P: float = math.inf) -> np.ndarray:
    """The ladder steps :func:`fit_B` uses: P N^2 >= min_pn2 and P <= max_P (a mask)."""
    P = np.asarray(P, dtype=float)
    return (P * np.asarray(N, dtype=float) ** 2 >= min_pn2) & (P <= max_P)


def fit_B(
    delta_z: np.ndarray,
    N: np.ndarray | int,
    P: np.ndarray,
    min_pn2: float,
    max_P: float = math.inf,
) -> LinearFit:
    """B from Delta Z = B N sqrt(P) through the origin, over P N^2 >= min_pn2 and P <= max_P.

    ``N`` may be one number or one per point (pooling several N of one dimension);
    ``max_P = inf`` puts no upper bound on P.
    """
    delta_z = np.asarray(delta_z, dtype=float)
    P = np.asarray(P, dtype=float)
    N = np.broadcast_to(np.asarray(N, dtype=float), P.shape)
    if delta_z.shape != P.shape:
        raise ValueError(
            f"delta_z and P must have the same shape, got {delta_z.shape} and {P.shape}"
        )
    if np.any(P <= 0) or not np.all(np.isfinite(P)):
        raise ValueError("pressures must be finite and positive")
    max_P = float(max_P)
    if not max_P > 0:  # also refuses NaN
        raise ValueError(f"max_P (scaling.B_max_P) must be positive, got {max_P}")
    keep = in_B_fit_range(P, N, min_pn2, max_P)
    if np.count_nonzero(keep) < 2:
        available = (
            f"the ladder has P in [{float(P.min()):.3g}, {float(P.max()):.3g}] and P N^2 up to"
            f" {float(np.max(P * N**2)):.3g}"
            if P.size
            else "the ladder has no steps"
        )
        raise ValueError(
            f"fewer than 2 ladder steps with P N^2 >= {min_pn2:g} (scaling.B_min_PN2) and"
            f" P <= {max_P:g} (scaling.B_max_P) to fit Delta Z = B N sqrt(P): {available}"
        )
    x = N[keep] * np.sqrt(P[keep])
    y = delta_z[keep]
    slope = float(np.dot(x, y) / np.dot(x, x))
    resid = y - slope * x
    return LinearFit(
        slope=slope,
        intercept=0.0,
        n_points=int(keep.sum()),
        rms_residual=float(np.sqrt(np.mean(resid**2))),
        x_range=(float(P[keep].min()), float(P[keep].max())),
    )


def median_log_vf(
    delta_z: np.ndarray, log_vf: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(distinct Delta Z, median ln V_f at each, number of samples at each)."""
    delta_z = np.asarray(delta_z)
    log_vf = np.asarray(log_vf, dtype=float)
    if delta_z.size == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0, dtype=int)
    order = np.argsort(delta_z, kind="stable")
    dz_sorted = delta_z[order]
    values, starts, counts = np.unique(dz_sorted, return_index=True, return_counts=True)
    groups = np.split(log_vf[order], starts[1:])
    medians = np.array([np.median(g) for g in groups])
    return values.astype(float), medians, counts


def fit_force_volume(
    delta_z: np.ndarray, log_vf: np.ndarray, dz_min: int, dz_max: int | None = None
) -> LinearFit:
    """ln V_f = ln C + Delta Z ln gamma on the medians per Delta Z in [dz_min, dz_max].

    slope = ln gamma, intercept = ln C; ``dz_max=None`` puts no upper bound on Delta Z.
    """
    delta_z = np.asarray(delta_z)
    log_vf = np.asarray(log_vf, dtype=float)
    if delta_z.shape != log_vf.shape:
        raise ValueError(
            f"delta_z and log_V_f must have the same shape, got {delta_z.shape} and {log_vf.shape}"
        )
    keep = np.isfinite(log_vf) & (delta_z >= dz_min)
    if dz_max is not None:
        keep &= delta_z <= dz_max
    dz, med, _ = median_log_vf(delta_z[keep], log_vf[keep])
    if dz.size < 2:
        raise ValueError(
            f"V_f is known at {dz.size} distinct Delta Z in [{dz_min}, {dz_max}], expected at"
            " least 2 to fit V_f = C gamma^(Delta Z)"
        )
    slope, intercept = np.polyfit(dz, med, 1)
    resid = med - (slope * dz + intercept)
    return LinearFit(
        slope=float(slope),
        intercept=float(intercept),
        n_points=int(dz.size),
        rms_residual=float(np.sqrt(np.mean(resid**2))),
        x_range=(float(dz.min()), float(dz.max())),
    )


def h_f_from_pc(gamma: float, B: float, N: float, P_c: float) -> float:
    """h_f = gamma exp(-2 / (B N sqrt(P_c))), the inverse of P_c = [(B N / 2) ln(gamma / h_f)]^-2."""
    return float(gamma * np.exp(-2.0 / (B * N * np.sqrt(P_c))))


def dz_c_from_pc(B: float, P_c: float) -> float:
    """delta z_c = 2 B sqrt(P_c)."""
    return float(2.0 * B * np.sqrt(P_c))


def angoricity_entropy(P: np.ndarray, alpha: np.ndarray, A: float, offset: float) -> np.ndarray:
    """S_ang(P) = integral from P_min to P of alpha_scaled dP', alpha_scaled = (alpha - offset) / A.

    The trapezoid rule is applied in ln P to P alpha_scaled, which is exact for the 1/P
    part (the ladder is logarithmic). Zero at the lowest pressure; P must be increasing.
    """
    P = np.asarray(P, dtype=float)
    alpha = np.asarray(alpha, dtype=float)
    if P.ndim != 1 or P.size < 2 or np.any(np.diff(P) <= 0) or np.any(P <= 0):
        raise ValueError(
            "angoricity pressures must be positive and strictly increasing (at least 2)"
        )
    if not A > 0:
        raise ValueError(f"angoricity prefactor A must be positive, got {A!r}")
    g = P * (alpha - offset) / A
    x = np.log(P)
    steps = 0.5 * (g[1:] + g[:-1]) * np.diff(x)
    return np.concatenate([[0.0], np.cumsum(steps)])


def fit_entropy_h_f(
    P: np.ndarray,
    delta_z: np.ndarray,
    log_vf: np.ndarray,
    P_ang: np.ndarray,
    S_ang: np.ndarray,
) -> LinearFit:
    """ln h_f from S_fv(P) = S_ang(P) + c.

    With S_fv = ln P + ln V_f - Delta Z ln h_f, the points y = ln P + ln V_f - S_ang(P)
    lie on y = Delta Z ln h_f + c: slope = ln h_f, intercept = c. Only force-volume points
    inside the angoricity curve's pressure range are used (S_ang interpolated linearly in
    ln P).
    """
    P = np.asarray(P, dtype=float)
    delta_z = np.asarray(delta_z, dtype=float)
    log_vf = np.asarray(log_vf, dtype=float)
    P_ang = np.asarray(P_ang, dtype=float)
    keep = np.isfinite(log_vf) & (P >= P_ang.min() * (1 - 1e-9)) & (P <= P_ang.max() * (1 + 1e-9))
    if np.unique(delta_z[keep]).size < 2:
        raise ValueError(
            "the force volume is known at fewer than 2 distinct Delta Z inside the angoricity"
            f" pressure range [{P_ang.min():.3g}, {P_ang.max():.3g}]; cannot fit h_f from the"
            " entropy"
        )
    s_at = np.interp(np.log(P[keep]), np.log(P_ang), S_ang)
    y = np.log(P[keep]) + log_vf[keep] - s_at
    x = delta_z[keep]
    slope, intercept = np.polyfit(x, y, 1)
    resid = y - (slope * x + intercept)
    return LinearFit(
        slope=float(slope),
        intercept=float(intercept),
        n_points=int(keep.sum()),
        rms_residual=float(np.sqrt(np.mean(resid**2))),
        x_range=(float(P[keep].min()), float(P[keep].max())),
    )
