"""One angoricity difference alpha_j - alpha_i from the local pressures of two steps.

Model (docs/science.md section 5): p_k(Pi) = Omega(Pi) exp(-alpha_k Pi) / Z_k, so
ln(p_j / p_i) = -(alpha_j - alpha_i) Pi + c. Three estimators of the slope
(docs/science.md section 9):

- ``"logistic"`` (main): two-state logistic regression of the state label on Pi, i.e.
  Bennett's acceptance ratio with the slope left free (the semiparametric density-ratio
  maximum-likelihood estimator). Binless, unbiased, reaches the iid Cramer-Rao bound.
- ``"histogram"`` (the paper's): equal-width bins on the common support, weighted linear
  fit of the log-ratio of the normalised counts. Biased low (flattened slope) by a few to
  tens of percent per step, growing with the number of bins and as samples get fewer;
  the bias adds up along the ladder. Kept for comparison.
- ``"variance"``: fluctuation cross-check d<Pi>/d alpha = -Var Pi, discretised as
  Delta alpha = -Delta<Pi> / sqrt(V_i V_j) (exact for a gamma density of states at any
  spacing; needs a smooth density of states, not overlap).

Every result is a :class:`PairDifference` (a :class:`jamming.estimate.Estimate`) whose
``stderr`` is the iid (analytic) one: valid only for independent samples, too small for
the overlapping clusters of one packing (the series bootstrap of
:mod:`jamming.angoricity.bootstrap` gives the honest error). Its diagnostics say how far
apart the two distributions are and whether their shape changed beyond the tilt.

This module must not chain differences, fit, or know about series and files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from jamming.angoricity.logistic import logistic_newton
from jamming.config import default
from jamming.estimate import Estimate

__all__ = [
    "METHODS",
    "MIN_COUNT",
    "MIN_OVERLAP",
    "SEPARATION_LIMIT",
    "SHAPE_Z_LIMIT",
    "OverlapError",
    "PairDiagnostics",
    "PairDifference",
    "pair_difference",
]

METHODS = ("logistic", "histogram", "variance")
SEPARATION_LIMIT = 50.0  # |slope| in units of the pooled standard deviation
SHAPE_Z_LIMIT = 3.0
# Internal tuning constants (not scene settings): a histogram bin counts when it holds at
# least MIN_COUNT samples of both steps; a pair needs MIN_OVERLAP samples of each step
# inside the common support.
MIN_COUNT = 5
MIN_OVERLAP = 10


class OverlapError(ValueError):
    """Two steps' local-pressure samples do not overlap (or separate perfectly)."""


# ------------------------------------------------------------------ result dataclasses


@dataclass(frozen=True)
class PairDiagnostics:
    """What a user needs to judge one difference: sizes, means, overlap, shape change."""

    n_i: float
    n_j: float
    mean_i: float
    mean_j: float
    separation: float  # |<Pi>_j - <Pi>_i| / pooled SD (delta of docs/science.md section 9)
    overlap_i: float  # fraction of state i's samples inside the common support
    overlap_j: float
    k_eff_i: float  # <Pi>^2 / Var Pi: shape parameter of a gamma with the same moments
    k_eff_j: float
    bins_used: int = 0  # histogram only
    shape_dk: float = math.nan  # coefficient of ln Pi in ln(p_j/p_i) (= k_j - k_i for gammas)
    shape_dk_stderr: float = math.nan
    shape_z: float = math.nan
    converged: bool = True
    iterations: int = 0

    @property
    def shape_changed(self) -> bool:
        """A change of the density of states beyond the tilt (|z| of the ln Pi term > 3)."""
        return bool(np.isfinite(self.shape_z) and abs(self.shape_z) > SHAPE_Z_LIMIT)


@dataclass(kw_only=True)
class PairDifference(Estimate):
    """alpha_j - alpha_i (``value``) with its iid standard error (``stderr``).

    ``converged`` is the logistic fit's (always True for the other methods: a pair that
    cannot be estimated raises instead of returning a number); ``diagnostics`` is a
    :class:`PairDiagnostics`; ``method`` is the estimator, ``P_i``, ``P_j`` the two
    pressures when given.
    """

    diagnostics: PairDiagnostics
    method: str
    P_i: float | None = None
    P_j: float | None = None


# ------------------------------------------------------------------ helpers


def _as_samples(samples, name: str) -> np.ndarray:
    x = np.asarray(samples, dtype=np.float64).ravel()
    if x.size < 2:
        raise ValueError(f"{name}: expected at least 2 local-pressure samples, got {x.size}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name}: local-pressure samples contain NaN or infinite values")
    return x


def _as_weights(weights, n: int, name: str) -> np.ndarray:
    if weights is None:
        return np.ones(n)
    w = np.asarray(weights, dtype=np.float64).ravel()
    if w.shape != (n,) or np.any(w < 0) or not np.all(np.isfinite(w)):
        raise ValueError(f"{name}: expected {n} non-negative finite weights")
    return w


def _wsum(w: np.ndarray, x: np.ndarray) -> float:
    """sum(w * x) without BLAS: a threaded ddot on a busy shared machine was 10x slower."""
    return float(np.sum(w * x))


def _moments(x: np.ndarray, w: np.ndarray):
    """Weighted n, mean, variance, third and fourth central moments."""
    n = w.sum()
    mean = float(_wsum(w, x) / n)
    dev = x - mean
    dev2 = dev * dev
    m2 = float(_wsum(w, dev2) / n)
    m3 = float(_wsum(w, dev2 * dev) / n)
    m4 = float(_wsum(w, dev2 * dev2) / n)
    var = m2 * n / (n - 1) if n > 1 else math.nan
    return n, mean, var, m3, m4


def _label(P, mean) -> str:
    return f"P={P:.6g}" if P is not None else f"the state with mean Pi={mean:.6g}"


def _variance_difference(mi, vi, m3i, m4i, ni, mj, vj, m3j, m4j, nj):
    """Delta alpha = -(m_j - m_i)/sqrt(V_i V_j) and its delta-method iid stderr."""
    s = math.sqrt(vi * vj)
    f = -(mj - mi) / s
    var = 0.0
    for a, vv, m3, m4, n, v_self in (
        (1.0 / s, vi, m3i, m4i, ni, vi),
        (-1.0 / s, vj, m3j, m4j, nj, vj),
    ):
        b = -f / (2.0 * v_self)
        var += (a * a * vv + b * b * max(m4 - vv * vv, 0.0) + 2.0 * a * b * m3) / n
    return f, math.sqrt(var)


# ------------------------------------------------------------------ one pair


def pair_difference(
    samples_i,
    samples_j,
    method: str = "logistic",
    *,
    P_i: float | None = None,
    P_j: float | None = None,
    bins: int | None = None,
    min_count: int = MIN_COUNT,
    min_overlap: int = MIN_OVERLAP,
    weights_i=None,
    weights_j=None,
    shape_test: bool = True,
    require_overlap: bool = True,
) -> PairDifference:
    """alpha_j - alpha_i from local-pressure samples of two steps, p ~ Omega e^{-alpha Pi}.

    ``method``: "logistic" (main), "histogram" (the paper's, biased low), "variance"
    (fluctuation cross-check). ``weights_*`` are sample multiplicities (the series
    bootstrap). Raises OverlapError, naming both pressures, when the samples do not
    overlap (fewer than ``min_overlap`` of either inside the common support) or separate
    perfectly; ``require_overlap=False`` lets only the variance method go on (it does not
    need overlap; the diagnostics still say how little there is). ``bins`` (histogram
    only) defaults to the scene's ``angoricity.histogram_bins``.
    The stderr is the iid (analytic) one: too small for correlated clusters.
    """
    if method not in METHODS:
        raise ValueError(f"method={method!r}: expected one of {METHODS}")
    if not require_overlap and method != "variance":
        raise ValueError("require_overlap=False is only allowed for method='variance'")
    xi = _as_samples(samples_i, "samples_i")
    xj = _as_samples(samples_j, "samples_j")
    wi = _as_weights(weights_i, xi.size, "weights_i")
    wj = _as_weights(weights_j, xj.size, "weights_j")
    if weights_i is not None or weights_j is not None:
        keep_i, keep_j = wi > 0, wj > 0
        xi, wi, xj, wj = xi[keep_i], wi[keep_i], xj[keep_j], wj[keep_j]
    if method == "histogram":
        if bins is None:
            bins = default("angoricity.histogram_bins")
        if bins < 3:
            raise ValueError(f"bins={bins}: expected at least 3 histogram bins")

    ni, mi, vi, m3i, m4i = _moments(xi, wi)
    nj, mj, vj, m3j, m4j = _moments(xj, wj)
    if not (vi > 0 and vj > 0):
        raise ValueError(
            f"local pressures at {_label(P_i, mi)} and {_label(P_j, mj)} have zero variance"
            " (expected fluctuating cluster pressures)"
        )
    lo, hi = max(xi.min(), xj.min()), min(xi.max(), xj.max())
    in_i = float(wi[(xi >= lo) & (xi <= hi)].sum()) if lo < hi else 0.0
    in_j = float(wj[(xj >= lo) & (xj <= hi)].sum()) if lo < hi else 0.0
    pooled_sd = math.sqrt(0.5 * (vi + vj))
    diag = dict(
        n_i=float(ni),
        n_j=float(nj),
        mean_i=mi,
        mean_j=mj,
        separation=abs(mj - mi) / pooled_sd,
        overlap_i=in_i / ni,
        overlap_j=in_j / nj,
        k_eff_i=mi * mi / vi,
        k_eff_j=mj * mj / vj,
    )
    where = f"between {_label(P_i, mi)} and {_label(P_j, mj)}"
    if require_overlap and min(in_i, in_j) < min_overlap:
        raise OverlapError(
            f"no usable overlap of the local-pressure distributions {where}: ranges"
            f" [{xi.min():.6g}, {xi.max():.6g}] and [{xj.min():.6g}, {xj.max():.6g}],"
            f" {in_i:g} and {in_j:g} samples in the common support (expected >= {min_overlap});"
            f" separation {diag['separation']:.3g} SD. Use a finer ladder or more samples."
        )

    if method == "variance":
        value, stderr = _variance_difference(mi, vi, m3i, m4i, ni, mj, vj, m3j, m4j, nj)
    elif method == "histogram":
        value, stderr, used = _histogram_difference(xi, wi, xj, wj, lo, hi, bins, min_count, where)
        diag["bins_used"] = used
    else:
        value, stderr, converged, its = _logistic_difference(xi, wi, xj, wj, mi, vi, mj, vj, where)
        diag["converged"], diag["iterations"] = converged, its
    if shape_test:
        diag.update(_shape_test(xi, wi, xj, wj))
    return PairDifference(
        value=float(value),
        stderr=float(stderr),
        converged=bool(diag.get("converged", True)),
        diagnostics=PairDiagnostics(**diag),
        method=method,
        P_i=P_i,
        P_j=P_j,
    )


def _standardise(xi, wi, xj, wj):
    x = np.concatenate([xi, xj])
    w = np.concatenate([wi, wj])
    mu = float(_wsum(w, x) / w.sum())
    sd = math.sqrt(float(_wsum(w, (x - mu) ** 2) / w.sum()))
    y = np.concatenate([np.zeros(xi.size), np.ones(xj.size)])
    return (x - mu) / sd, y, w, mu, sd


def _logistic_fit(xi, wi, xj, wj, mi, vi, mj, vj):
    """Standardised two-state logistic fit: (beta, cov, converged, iterations, mu, sd)."""
    z, y, w, mu, sd = _standardise(xi, wi, xj, wj)
    X = np.column_stack([np.ones_like(z), z])
    # Start from the fluctuation estimate: a few Newton steps from there.
    slope0 = (mj - mi) / math.sqrt(vi * vj) * sd
    beta0 = np.array([math.log(wj.sum() / wi.sum()), slope0])
    try:
        beta, cov, converged, its = logistic_newton(X, y, w, beta0)
    except np.linalg.LinAlgError:  # the information matrix collapsed: separation
        beta, cov, converged, its = np.full(2, np.inf), np.full((2, 2), np.inf), False, 0
    return beta, cov, converged, its, mu, sd


def _logistic_difference(xi, wi, xj, wj, mi, vi, mj, vj, where):
    beta, cov, converged, its, mu, sd = _logistic_fit(xi, wi, xj, wj, mi, vi, mj, vj)
    if not converged or not np.all(np.isfinite(beta)) or abs(beta[1]) > SEPARATION_LIMIT:
        raise OverlapError(
            f"the local-pressure samples {where} separate (almost) perfectly: logistic slope"
            f" {beta[1]:.3g} pooled SD^-1, converged={converged}; no angoricity difference"
            " can be estimated. Use a finer ladder or more samples."
        )
    return -beta[1] / sd, math.sqrt(cov[1, 1]) / sd, bool(converged), int(its)


def _histogram_difference(xi, wi, xj, wj, lo, hi, bins, min_count, where):
    edges = np.linspace(lo, hi, bins + 1)
    ci, _ = np.histogram(xi, edges, weights=wi)
    cj, _ = np.histogram(xj, edges, weights=wj)
    use = (ci >= min_count) & (cj >= min_count)
    used = int(use.sum())
    if used < 3:
        raise OverlapError(
            f"only {used} histogram bins {where} hold >= {min_count} samples of both steps"
            " (expected at least 3): not enough overlap for the histogram method"
        )
    centres = 0.5 * (edges[:-1] + edges[1:])[use]
    ci, cj = ci[use], cj[use]
    ratio = np.log(cj / wj.sum()) - np.log(ci / wi.sum())
    weight = 1.0 / (1.0 / ci + 1.0 / cj)  # inverse Poisson variance of the log-ratio
    xm = _wsum(weight, centres) / weight.sum()
    ym = _wsum(weight, ratio) / weight.sum()
    sxx = float(_wsum(weight, (centres - xm) ** 2))
    slope = float(_wsum(weight, (centres - xm) * (ratio - ym)) / sxx)
    return -slope, 1.0 / math.sqrt(sxx), used


def _shape_test(xi, wi, xj, wj) -> dict:
    """Logistic fit on [1, Pi, ln Pi]: the ln Pi coefficient measures a change of shape.

    For gamma distributions it is k_j - k_i; a pure exponential tilt gives 0.
    """
    if min(xi.min(), xj.min()) <= 0:
        return {}
    z, y, w, mu, sd = _standardise(xi, wi, xj, wj)
    lz = np.log(np.concatenate([xi, xj]))
    # Orthogonalise ln Pi against [1, Pi]: only the other coefficients change, and the
    # Hessian stays well conditioned although ln Pi and Pi are nearly collinear.
    # z has weighted mean 0 and variance 1, so the weighted regression is two means.
    wn = w / w.sum()
    resid = lz - _wsum(wn, lz) - _wsum(wn, lz * z) * z
    scale = math.sqrt(float(_wsum(w, resid**2) / w.sum()))
    if not scale > 0:
        return {}
    X = np.column_stack([np.ones_like(z), z, resid / scale])
    beta0 = np.array([math.log(wj.sum() / wi.sum()), 0.0, 0.0])
    try:
        beta, cov, converged, _ = logistic_newton(X, y, w, beta0)
    except np.linalg.LinAlgError:  # (near) separation: no shape information
        return {}
    if not converged or not np.all(np.isfinite(beta)) or not cov[2, 2] > 0:
        return {}
    dk, err = beta[2] / scale, math.sqrt(cov[2, 2]) / scale
    return {"shape_dk": float(dk), "shape_dk_stderr": float(err), "shape_z": float(dk / err)}
