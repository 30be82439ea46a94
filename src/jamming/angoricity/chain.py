"""Chaining neighbouring differences along a ladder, and the fit of alpha(P).

Only differences of angoricity are identifiable; chaining the neighbouring ones gives
alpha(P) up to an additive constant (:func:`chain`, zero at the lowest pressure).

Fit (:func:`fit_angoricity`, docs/science.md section 5): alpha = A (1/P + 1/sqrt(P_c P))
+ offset is linear in (A, c1 = A/sqrt(P_c), offset). It is fitted by weighted linear
least squares on the neighbouring differences, alpha_(k+1) - alpha_k = A Delta(1/P) +
c1 Delta(1/sqrt P), weights 1/stderr^2 of each difference; the offset is then the mean
residual of alpha. The differences' iid errors are marginally right for independent
samples, so chi2/dof ~ 1 there and chi2/dof > 1 measures how much correlated clusters
inflate them. (Fitting the chained points instead, weights n_k Var_k, gives the same
precision of A and P_c on gamma ladders: measured 1.05 vs 1.05 and 8.8e-5 vs 8.6e-5
over 150 replicates; the chained errors are neither a random walk nor fully
telescoping, lag-1 step correlation -0.3.)

:class:`AngoricityFit` is a point fit and carries no uncertainty: the error bars of A
and P_c come from refitting every series-bootstrap replicate
(:func:`jamming.angoricity.analysis.fit_curve`, files ``A_err``, ``P_c_err``).

This module must not resample, read files or know about series.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from jamming.angoricity.pairs import PairDifference, pair_difference

__all__ = ["AngoricityFit", "Ladder", "chain", "fit_angoricity"]


@dataclass(frozen=True)
class Ladder:
    """alpha at each step (ascending P), referenced to the first (lowest-P) step."""

    P: np.ndarray
    alpha: np.ndarray
    pairs: tuple[PairDifference, ...]
    method: str

    @property
    def step_values(self) -> np.ndarray:
        return np.array([p.value for p in self.pairs])

    @property
    def step_stderr(self) -> np.ndarray:
        return np.array([p.stderr for p in self.pairs])

    @property
    def shape_z_total(self) -> float:
        """Sum of the pairs' shape z-scores over sqrt(count): ~N(0, 1) without shape change."""
        z = np.array([p.diagnostics.shape_z for p in self.pairs])
        z = z[np.isfinite(z)]
        return float(z.sum() / math.sqrt(z.size)) if z.size else math.nan


def chain(
    states: Sequence,
    P: Sequence[float],
    method: str = "logistic",
    weights: Sequence | None = None,
    **options,
) -> Ladder:
    """Chain neighbouring differences along a ladder of states (any order of ``P``)."""
    if len(states) != len(P):
        raise ValueError(f"got {len(states)} sample sets but {len(P)} pressures")
    if len(states) < 2:
        raise ValueError(f"a ladder needs at least 2 steps, got {len(states)}")
    P = np.asarray(P, dtype=np.float64)
    order = np.argsort(P, kind="stable")
    pairs = []
    for a, b in zip(order[:-1], order[1:]):
        pairs.append(
            pair_difference(
                states[a],
                states[b],
                method,
                P_i=float(P[a]),
                P_j=float(P[b]),
                weights_i=None if weights is None else weights[a],
                weights_j=None if weights is None else weights[b],
                **options,
            )
        )
    values = np.array([p.value for p in pairs])
    alpha = np.concatenate([[0.0], np.cumsum(values)])
    return Ladder(P[order], alpha, tuple(pairs), method)


# ------------------------------------------------------------------ fit


@dataclass(frozen=True)
class AngoricityFit:
    """alpha = A (1/P + 1/sqrt(P_c P)) + offset over [P_min, P_max]."""

    A: float
    c1: float  # A / sqrt(P_c)
    offset: float
    P_c: float  # nan when c1 <= 0 (no crossover inside the model)
    P_min: float
    P_max: float
    n_points: int
    chi2_dof: float  # with the given step errors (iid ones understate correlated errors)


def fit_angoricity(
    P, alpha, step_stderr=None, P_min: float | None = None, P_max: float | None = None
) -> AngoricityFit:
    """Weighted linear least squares of the neighbouring differences of alpha(P).

    ``step_stderr[a]`` is the error of alpha[a+1] - alpha[a] (points in ascending P);
    None gives equal weights. Only differences with both ends in [P_min, P_max] enter.
    """
    P = np.asarray(P, dtype=np.float64)
    alpha = np.asarray(alpha, dtype=np.float64)
    if P.shape != alpha.shape or P.ndim != 1:
        raise ValueError(
            f"P and alpha must be 1-d arrays of one length, got {P.shape}, {alpha.shape}"
        )
    if np.any(np.diff(P) <= 0) or np.any(P <= 0):
        raise ValueError("P must be positive and strictly ascending")
    if not np.all(np.isfinite(alpha)):
        raise ValueError("alpha contains NaN or infinite values")
    lo = P.min() if P_min is None else float(P_min)
    hi = P.max() if P_max is None else float(P_max)
    inside = (P >= lo) & (P <= hi)
    n_points = int(inside.sum())
    if n_points < 4:
        raise ValueError(
            f"angoricity fit range [{lo:.3g}, {hi:.3g}] holds {n_points} ladder steps"
            f" (expected at least 4; the steps span [{P.min():.3g}, {P.max():.3g}])"
        )
    step_ok = inside[:-1] & inside[1:]
    if step_stderr is None:
        w = np.ones(P.size - 1)
    else:
        s = np.asarray(step_stderr, dtype=np.float64)
        if s.shape != (P.size - 1,) or not np.all(s[step_ok] > 0):
            raise ValueError(f"step_stderr must hold {P.size - 1} positive errors")
        w = 1.0 / np.where(s > 0, s, np.inf) ** 2
    u, v = 1.0 / P, 1.0 / np.sqrt(P)
    D = np.column_stack([np.diff(u), np.diff(v)])[step_ok]
    y = np.diff(alpha)[step_ok]
    sw = np.sqrt(w[step_ok])
    # Scale columns for conditioning (1/P spans many decades more than 1/sqrt(P)).
    scale = np.abs(D).max(axis=0)
    coef, *_ = np.linalg.lstsq(D * sw[:, None] / scale, y * sw, rcond=None)
    A, c1 = coef / scale
    resid = (y - D @ np.array([A, c1])) * sw
    dof = y.size - 2
    chi2 = float(resid @ resid / dof) if dof > 0 else math.nan
    offset = float(np.mean((alpha - A * u - c1 * v)[inside]))
    P_c = float((A / c1) ** 2) if (A > 0 and c1 > 0) else math.nan
    return AngoricityFit(float(A), float(c1), offset, P_c, float(lo), float(hi), n_points, chi2)
