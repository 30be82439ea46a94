"""Angoricity alpha(P) from local-pressure samples of neighbouring ladder steps.

Model (SCIENCE.md section 5): at ladder step k the local pressures follow
p_k(Pi) = Omega(Pi) exp(-alpha_k Pi) / Z_k, so ln(p_j / p_i) = -(alpha_j - alpha_i) Pi + c.
Only differences are identifiable; chaining neighbouring differences gives alpha(P) up to
an additive constant (zero here at the lowest pressure that every series reached, so that
the error bars of the series bootstrap are defined everywhere).

Estimators of one difference (:func:`pair_difference`), measured in
the estimator study summarised in README.md (Angoricity) and ``benchmarks/bench_angoricity.py``:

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

Uncertainties: every pair result carries an iid (analytic) stderr, valid only for
independent samples. Clusters of one packing overlap and are strongly correlated (the
effective sample size of a packing is about N/(m+1)), so the error bars of alpha(P), A
and P_c come from :func:`bootstrap_series`: resampling whole independent series (seeds),
never clusters. With one series no error bar is given (null + a note).

Fit (:func:`fit_angoricity`): alpha = A (1/P + 1/sqrt(P_c P)) + offset is linear in
(A, c1 = A/sqrt(P_c), offset). It is fitted by weighted linear least squares on the
neighbouring differences, alpha_(k+1) - alpha_k = A Delta(1/P) + c1 Delta(1/sqrt P),
weights 1/stderr^2 of each difference; the offset is then the mean residual of alpha.
The differences' iid errors are marginally right for independent samples, so chi2/dof
~ 1 there and chi2/dof > 1 measures how much correlated clusters inflate them. (Fitting
the chained points instead, weights n_k Var_k, gives the same precision of A and P_c on
gamma ladders: measured 1.05 vs 1.05 and 8.8e-5 vs 8.6e-5 over 150 replicates; the
chained errors are neither a random walk nor fully telescoping, lag-1 step correlation
-0.3.)

This module must not read packings or compute local pressures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pandas as pd
from numba import njit

METHODS = ("logistic", "histogram", "variance")
SEPARATION_LIMIT = 50.0  # |slope| in units of the pooled standard deviation
SHAPE_Z_LIMIT = 3.0


class OverlapError(ValueError):
    """Two steps' local-pressure samples do not overlap (or separate perfectly)."""


# ------------------------------------------------------------------ result dataclasses


@dataclass(frozen=True)
class PairDiagnostics:
    n_i: float
    n_j: float
    mean_i: float
    mean_j: float
    separation: float  # |<Pi>_j - <Pi>_i| / pooled SD (delta of the notes)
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


@dataclass(frozen=True)
class PairDifference:
    """alpha_j - alpha_i with its iid standard error and diagnostics."""

    value: float
    stderr: float
    method: str
    P_i: float | None
    P_j: float | None
    diagnostics: PairDiagnostics


# ------------------------------------------------------------------ logistic kernel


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
    for it in range(1, max_iter + 1):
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
    for a, vv, m3, m4, n, v_self in ((1.0 / s, vi, m3i, m4i, ni, vi), (-1.0 / s, vj, m3j, m4j, nj, vj)):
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
    bins: int = 10,
    min_count: int = 5,
    min_overlap: int = 10,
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
    need overlap; the diagnostics still say how little there is).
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
    if bins < 3 and method == "histogram":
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
        n_i=float(ni), n_j=float(nj), mean_i=mi, mean_j=mj,
        separation=abs(mj - mi) / pooled_sd, overlap_i=in_i / ni, overlap_j=in_j / nj,
        k_eff_i=mi * mi / vi, k_eff_j=mj * mj / vj,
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
    return PairDifference(float(value), float(stderr), method, P_i, P_j, PairDiagnostics(**diag))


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


# ------------------------------------------------------------------ ladder of states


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


def chain(states: Sequence, P: Sequence[float], method: str = "logistic",
          weights: Sequence | None = None, **options) -> Ladder:
    """Chain neighbouring differences along a ladder of states (any order of ``P``)."""
    if len(states) != len(P):
        raise ValueError(f"got {len(states)} sample sets but {len(P)} pressures")
    if len(states) < 2:
        raise ValueError(f"a ladder needs at least 2 steps, got {len(states)}")
    P = np.asarray(P, dtype=np.float64)
    order = np.argsort(P, kind="stable")
    pairs = []
    for a, b in zip(order[:-1], order[1:]):
        pairs.append(pair_difference(
            states[a], states[b], method, P_i=float(P[a]), P_j=float(P[b]),
            weights_i=None if weights is None else weights[a],
            weights_j=None if weights is None else weights[b], **options))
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


def fit_angoricity(P, alpha, step_stderr=None, P_min: float | None = None,
                   P_max: float | None = None) -> AngoricityFit:
    """Weighted linear least squares of the neighbouring differences of alpha(P).

    ``step_stderr[a]`` is the error of alpha[a+1] - alpha[a] (points in ascending P);
    None gives equal weights. Only differences with both ends in [P_min, P_max] enter.
    """
    P = np.asarray(P, dtype=np.float64)
    alpha = np.asarray(alpha, dtype=np.float64)
    if P.shape != alpha.shape or P.ndim != 1:
        raise ValueError(f"P and alpha must be 1-d arrays of one length, got {P.shape}, {alpha.shape}")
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


# ------------------------------------------------------------------ many series


@dataclass
class Ensemble:
    """Samples of several independent series, aligned by ladder index k (ascending P)."""

    ks: np.ndarray
    P: np.ndarray  # mean measured P of each step over the series that have it
    samples: list  # [series][step] -> ndarray or None

    dropped: int = 0  # steps left out because too few series reached them

    @property
    def n_series(self) -> int:
        return len(self.samples)

    @property
    def reference(self) -> int:
        """Index of the reference step: the lowest pressure that every series reached."""
        full = [a for a in range(self.P.size)
                if all(series[a] is not None for series in self.samples)]
        return full[0] if full else 0

    @classmethod
    def from_series(cls, series_list: Sequence, min_series: int | None = None) -> "Ensemble":
        """From LocalPressureSeries-like objects (``.table`` with k, P; ``.samples(k)``).

        Steps reached by fewer than ``min_series`` series (default: 2 when there are
        several) are left out: a bootstrap over one series has no spread.
        """
        if not series_list:
            raise ValueError("no local-pressure series given")
        if min_series is None:
            min_series = min(2, len(series_list))
        P_of: dict[int, list[float]] = {}
        for s in series_list:
            for k, p in zip(s.table["k"], s.table["P"]):
                P_of.setdefault(int(k), []).append(float(p))
        kept = [k for k in P_of if len(P_of[k]) >= min_series]
        ks = np.array(sorted(kept, key=lambda k: np.mean(P_of[k])), dtype=np.int64)
        P = np.array([np.mean(P_of[int(k)]) for k in ks])
        samples = []
        for s in series_list:
            have = {int(k) for k in s.table["k"]}
            samples.append([s.samples(int(k)) if int(k) in have else None for k in ks])
        return cls(ks, P, samples, len(P_of) - len(kept))


def _compress(samples: np.ndarray):
    """Distinct values and their counts: clusters drawn with replacement repeat exactly."""
    values, counts = np.unique(np.asarray(samples, dtype=np.float64), return_counts=True)
    return values, counts.astype(np.float64)


def _pair_arrays(ens: Ensemble, a: int):
    """Pooled samples of steps a, a+1 over the series having both, as (values, counts,
    series index) per step, and the list of those series."""
    both = [s for s in range(ens.n_series)
            if ens.samples[s][a] is not None and ens.samples[s][a + 1] is not None]
    if not both:
        raise OverlapError(
            f"no series holds both ladder steps P={ens.P[a]:.6g} and P={ens.P[a + 1]:.6g}:"
            " the chain of differences is broken there"
        )
    out = []
    for step in (a, a + 1):
        parts = [_compress(ens.samples[s][step]) for s in both]
        x = np.concatenate([v for v, _ in parts])
        w = np.concatenate([c for _, c in parts])
        idx = np.concatenate([np.full(v.size, s) for s, (v, _) in zip(both, parts)])
        out.append((x, w, idx))
    return out[0], out[1], both


# ------------------------------------------------------------------ series bootstrap of one pair


def _per_series(values, idx, n_s):
    """Sums over the samples of each series: (n_s,) or (n_s, k) for 2-d values."""
    if values.ndim == 1:
        return np.bincount(idx, weights=values, minlength=n_s)
    return np.stack([np.bincount(idx, weights=v, minlength=n_s) for v in values.T], axis=1)


def _boot_variance(side_i, side_j, C, n_s):
    """Exact replicate values of the variance estimator from per-series power sums."""
    stats = []
    for x, w, idx in (side_i, side_j):
        centre = _wsum(w, x) / w.sum()
        d = x - centre
        sums = C @ _per_series(np.column_stack([w, w * d, w * d * d]), idx, n_s)
        n = sums[:, 0]
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = sums[:, 1] / n
            var = (sums[:, 2] - n * mean**2) / (n - 1)
        stats.append((centre + mean, var, n))
    (mi, vi, ni), (mj, vj, nj) = stats
    with np.errstate(invalid="ignore", divide="ignore"):
        out = -(mj - mi) / np.sqrt(vi * vj)
    out[(ni < 2) | (nj < 2) | ~(vi > 0) | ~(vj > 0)] = np.nan
    return out


def _boot_logistic(side_i, side_j, C, n_s):
    """One Newton step from the pooled fit per replicate, from per-series score and
    information: second-order close to refitting (checked in the tests), O(n_series)."""
    (xi, wi, si), (xj, wj, sj) = side_i, side_j
    ni, mi, vi, _, _ = _moments(xi, wi)
    nj, mj, vj, _, _ = _moments(xj, wj)
    beta, _, converged, _, mu, sd = _logistic_fit(xi, wi, xj, wj, mi, vi, mj, vj)
    if not converged or not np.all(np.isfinite(beta)):
        return np.full(C.shape[0], np.nan)
    z = (np.concatenate([xi, xj]) - mu) / sd
    y = np.concatenate([np.zeros(xi.size), np.ones(xj.size)])
    w = np.concatenate([wi, wj])
    idx = np.concatenate([si, sj])
    eta = beta[0] + beta[1] * z
    prob = 0.5 * (1.0 + np.tanh(0.5 * eta))
    r, v = w * (y - prob), w * prob * (1.0 - prob)
    per = _per_series(np.column_stack([r, r * z, v, v * z, v * z * z]), idx, n_s)
    g0, g1, h00, h01, h11 = (C @ per).T
    det = h00 * h11 - h01 * h01
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = beta[1] + (h00 * g1 - h01 * g0) / det
    out = -slope / sd
    out[~(det > 0) | (np.abs(slope) > SEPARATION_LIMIT)] = np.nan
    return out


def _boot_histogram(side_i, side_j, C, n_s, bins, min_count):
    """Replicate values of the histogram estimator on the pooled sample's bins."""
    (xi, wi, si), (xj, wj, sj) = side_i, side_j
    lo, hi = max(xi.min(), xj.min()), min(xi.max(), xj.max())
    edges = np.linspace(lo, hi, bins + 1)
    counts, totals = [], []
    for x, w, idx in (side_i, side_j):
        b = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, bins - 1)
        inside = (x >= lo) & (x <= hi)
        per = np.zeros((n_s, bins))
        np.add.at(per, (idx[inside], b[inside]), w[inside])
        counts.append(C @ per)
        totals.append(C @ np.bincount(idx, weights=w, minlength=n_s))
    ci, cj = counts
    use = (ci >= min_count) & (cj >= min_count)
    centres = 0.5 * (edges[:-1] + edges[1:])
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.log(cj / totals[1][:, None]) - np.log(ci / totals[0][:, None])
        weight = np.where(use, 1.0 / (1.0 / ci + 1.0 / cj), 0.0)
    ratio = np.where(use, ratio, 0.0)
    sw = weight.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        xm = (weight * centres).sum(axis=1) / sw
        ym = (weight * ratio).sum(axis=1) / sw
        dx = centres[None, :] - xm[:, None]
        slope = (weight * dx * (ratio - ym[:, None])).sum(axis=1) / (weight * dx * dx).sum(axis=1)
    out = -slope
    out[use.sum(axis=1) < 3] = np.nan
    return out


def _boot_refit(side_i, side_j, C, method, options):
    """Replicate values by refitting the weighted pooled samples (slow; the reference)."""
    (xi, wi, si), (xj, wj, sj) = side_i, side_j
    out = np.full(C.shape[0], np.nan)
    for b, c in enumerate(C):
        try:
            out[b] = pair_difference(xi, xj, method, weights_i=wi * c[si], weights_j=wj * c[sj],
                                     **dict(options, shape_test=False)).value
        except ValueError:  # OverlapError included: this replicate has no value here
            pass
    return out


def bootstrap_pair(side_i, side_j, C, method, n_s, options=None, refit=False):
    """Values of one difference for each row of series multiplicities ``C`` (B, n_s)."""
    options = dict(options or {})
    if refit:
        return _boot_refit(side_i, side_j, C, method, options)
    if method == "variance":
        return _boot_variance(side_i, side_j, C, n_s)
    if method == "logistic":
        return _boot_logistic(side_i, side_j, C, n_s)
    return _boot_histogram(side_i, side_j, C, n_s, options.get("bins", 10),
                           options.get("min_count", 5))


@dataclass
class CurveResult:
    """alpha(P) of one estimator on an ensemble, with the series bootstrap."""

    method: str
    P: np.ndarray
    ks: np.ndarray
    alpha: np.ndarray  # zero at the reference step (lowest P reached by every series)
    pairs: list  # PairDifference of the pooled samples
    n_series_pair: np.ndarray  # series used for each difference
    boot_alpha: np.ndarray | None  # (n_boot, n_steps), NaN rows where a replicate failed
    n_series: int
    bridged: tuple = ()  # pairs (index a: steps a, a+1) bridged by the variance estimator

    @property
    def step_stderr(self) -> np.ndarray:
        return np.array([p.stderr for p in self.pairs])

    @property
    def alpha_err(self) -> np.ndarray:
        if self.boot_alpha is None:
            return np.full(self.P.size, np.nan)
        ok = np.all(np.isfinite(self.boot_alpha), axis=1)
        return np.std(self.boot_alpha[ok], axis=0, ddof=1)


def angoricity_curve(ens: Ensemble, method: str = "logistic", n_bootstrap: int = 200,
                     rng: np.random.Generator | None = None, bridge_gaps: bool = False,
                     refit: bool = False, **options) -> CurveResult:
    """alpha(P) from pooled samples, with a bootstrap over whole series (seeds).

    Each replicate draws n_series series with replacement, pools their samples (as
    multiplicity weights) and recomputes every difference; replicates where some
    difference cannot be estimated are kept as NaN rows (counted in the fit output).
    With one series there is no bootstrap (``boot_alpha`` is None).

    A pair without overlap raises OverlapError (naming both pressures). Only with
    ``bridge_gaps=True`` is such a pair bridged by the variance estimator, which needs no
    overlap; bridged pairs are listed in ``bridged`` and in the outputs.

    Replicates are cheap: variance and histogram (on the pooled sample's bins) are
    recomputed exactly from per-series sums; logistic takes one Newton step from the
    pooled fit with per-series score and information. ``refit=True`` refits every
    replicate instead (slow; the reference the fast paths are tested against).
    """
    if method not in METHODS:
        raise ValueError(f"method={method!r}: expected one of {METHODS}")
    if ens.P.size < 2:
        raise ValueError(f"a ladder needs at least 2 steps, got {ens.P.size}")
    rng = np.random.default_rng(0) if rng is None else rng
    n_s = ens.n_series
    boot = n_s > 1 and n_bootstrap > 0
    counts = rng.multinomial(n_s, np.full(n_s, 1.0 / n_s), size=n_bootstrap) if boot else None
    steps = ens.P.size - 1
    pairs, used = [], np.zeros(steps, dtype=np.int64)
    boot_steps = np.full((n_bootstrap, steps), np.nan) if boot else None
    bridged: list[int] = []
    for a in range(steps):
        side_i, side_j, both = _pair_arrays(ens, a)
        (xi, wi, _), (xj, wj, _) = side_i, side_j
        used[a] = len(both)
        pair_method, pair_opts = method, options
        try:
            pair = pair_difference(xi, xj, method, P_i=float(ens.P[a]), P_j=float(ens.P[a + 1]),
                                   weights_i=wi, weights_j=wj, **options)
        except OverlapError as exc:
            if not bridge_gaps:
                raise OverlapError(f"{exc} (estimator {method!r}; angoricity.bridge_gaps"
                                   " would bridge it with the variance estimator)") from None
            pair_method, pair_opts = "variance", {"require_overlap": False}
            pair = pair_difference(xi, xj, "variance", P_i=float(ens.P[a]),
                                   P_j=float(ens.P[a + 1]), weights_i=wi, weights_j=wj,
                                   require_overlap=False)
            bridged.append(a)
        pairs.append(pair)
        if not boot:
            continue
        C = counts.copy()
        for b in np.flatnonzero(C[:, both].sum(axis=1) == 0):
            # None of the series reaching these steps was drawn: draw among them (a
            # conditional bootstrap for the ends of the ladder, where only some reach).
            C[b] = 0
            C[b, both] = rng.multinomial(len(both), np.full(len(both), 1.0 / len(both)))
        boot_steps[:, a] = bootstrap_pair(side_i, side_j, C, pair_method, n_s, pair_opts, refit)
    ref = ens.reference
    alpha = np.concatenate([[0.0], np.cumsum([p.value for p in pairs])])
    alpha -= alpha[ref]
    boot_alpha = None
    if boot:
        boot_alpha = np.concatenate([np.zeros((n_bootstrap, 1)), np.cumsum(boot_steps, axis=1)], axis=1)
        boot_alpha -= boot_alpha[:, ref : ref + 1]
    return CurveResult(method, ens.P.copy(), ens.ks.copy(), alpha, pairs, used, boot_alpha, n_s,
                       tuple(bridged))


def _interval(values: np.ndarray) -> tuple[float | None, float | None, float | None]:
    values = values[np.isfinite(values)]
    if values.size < 3:
        return None, None, None
    lo, hi = np.percentile(values, [2.5, 97.5])
    return float(np.std(values, ddof=1)), float(lo), float(hi)


SINGLE_SERIES_NOTE = (
    "one series only: error bars are not estimable (clusters of one packing overlap and"
    " are strongly correlated, so resampling them would understate the error several-fold);"
    " run more seeds for A_err and P_c_err"
)


def fit_curve(curve: CurveResult, d: int, m: int, P_min: float | None = None,
              P_max: float | None = None) -> dict:
    """Fit A, P_c, offset; confidence intervals from refitting every series-bootstrap replicate."""
    try:
        fit = fit_angoricity(curve.P, curve.alpha, curve.step_stderr, P_min, P_max)
    except ValueError as exc:
        # The curve stands without a fit (a too-short ladder inside the range): say so.
        keys = ("A", "c1", "P_c", "offset", "A_over_dm", "chi2_dof", "A_err", "A_ci",
                "P_c_err", "P_c_ci", "A_over_dm_err", "A_over_dm_ci")
        return {**{k: None for k in keys}, "fit_P_min": P_min, "fit_P_max": P_max,
                "n_points": 0, "n_series": curve.n_series, "n_bootstrap": 0,
                "n_bootstrap_failed": 0, "note": f"no fit: {exc}"}
    out = {
        "A": fit.A, "c1": fit.c1, "P_c": fit.P_c if np.isfinite(fit.P_c) else None,
        "offset": fit.offset, "A_over_dm": fit.A / (d * m),
        "fit_P_min": fit.P_min, "fit_P_max": fit.P_max, "n_points": fit.n_points,
        "chi2_dof": fit.chi2_dof if np.isfinite(fit.chi2_dof) else None,
        "n_series": curve.n_series, "weights": "1/stderr^2 (iid) of each difference",
        "A_err": None, "A_ci": None, "P_c_err": None, "P_c_ci": None,
        "A_over_dm_err": None, "A_over_dm_ci": None, "n_bootstrap": 0,
        "n_bootstrap_failed": 0, "note": "",
    }
    if not np.isfinite(fit.P_c):
        out["note"] = "c1 = A/sqrt(P_c) <= 0 in the fit range: no crossover pressure. "
    out["n_bridged"] = len(curve.bridged)
    if curve.bridged:
        out["note"] += (f"{len(curve.bridged)} of {len(curve.pairs)} differences had no overlap"
                        " and were bridged by the variance estimator (step_method in the curve). ")
    if curve.boot_alpha is None:
        out["note"] += SINGLE_SERIES_NOTE
        return out
    A_b, Pc_b, failed = [], [], 0
    for row in curve.boot_alpha:
        if not np.all(np.isfinite(row)):
            failed += 1
            continue
        f = fit_angoricity(curve.P, row, curve.step_stderr, P_min, P_max)
        A_b.append(f.A)
        Pc_b.append(f.P_c)
    A_b, Pc_b = np.array(A_b), np.array(Pc_b)
    out["n_bootstrap"], out["n_bootstrap_failed"] = int(A_b.size), failed
    err, lo, hi = _interval(A_b)
    out["A_err"], out["A_ci"] = err, (None if lo is None else [lo, hi])
    if err is not None:
        out["A_over_dm_err"], out["A_over_dm_ci"] = err / (d * m), [lo / (d * m), hi / (d * m)]
    err, lo, hi = _interval(Pc_b)
    out["P_c_err"], out["P_c_ci"] = err, (None if lo is None else [lo, hi])
    if np.isfinite(Pc_b).sum() < Pc_b.size:
        out["note"] += (f"{Pc_b.size - int(np.isfinite(Pc_b).sum())} bootstrap replicates had"
                        " no crossover (c1 <= 0) and are left out of P_c_err. ")
    if failed:
        out["note"] += f"{failed} bootstrap replicates failed (a difference had no overlap). "
    out["note"] = out["note"].strip()
    return out


def curve_frame(curve: CurveResult) -> pd.DataFrame:
    """Rows of the angoricity_curve CSV for one estimator (layout: CONTRACTS.md)."""
    n = curve.P.size
    nan = np.full(n, np.nan)

    def per_step(values):
        return np.concatenate([[np.nan], values])

    diag = [p.diagnostics for p in curve.pairs]
    return pd.DataFrame({
        "estimator": curve.method,
        "k": curve.ks,
        "P": curve.P,
        "alpha": curve.alpha,
        "alpha_err": curve.alpha_err if curve.boot_alpha is not None else nan,
        "n_series": curve.n_series,
        "step_value": per_step(np.array([p.value for p in curve.pairs])),
        "step_stderr_iid": per_step(curve.step_stderr),
        "step_n_series": per_step(curve.n_series_pair.astype(float)),
        "step_method": [""] + [p.method for p in curve.pairs],
        "separation": per_step(np.array([g.separation for g in diag])),
        "k_eff": per_step(np.array([g.k_eff_j for g in diag])),
        "shape_z": per_step(np.array([g.shape_z for g in diag])),
    })


def ladder_diagnostics(curves: Mapping[str, CurveResult]) -> dict:
    """Along-the-ladder checks: overlap, shape change, logistic against variance."""
    out = {}
    # The pair diagnostics do not depend on the estimator; take them from the main one.
    any_curve = curves.get("logistic") or next(iter(curves.values()))
    diag = [p.diagnostics for p in any_curve.pairs]
    sep = np.array([g.separation for g in diag])
    z = np.array([g.shape_z for g in diag])
    zf = z[np.isfinite(z)]
    out["separation_median"] = float(np.median(sep))
    out["separation_max"] = float(sep.max())
    out["shape_z_total"] = float(zf.sum() / math.sqrt(zf.size)) if zf.size else None
    out["shape_flagged_pairs"] = int((np.abs(zf) > SHAPE_Z_LIMIT).sum())
    out["n_pairs"] = len(diag)
    if "logistic" in curves and "variance" in curves:
        a, b = curves["logistic"], curves["variance"]
        diff = np.array([p.value - q.value for p, q in zip(a.pairs, b.pairs)])
        se = np.array([p.stderr for p in a.pairs])
        out["logistic_vs_variance_pairs_beyond_2se"] = int((np.abs(diff) > 2 * se).sum())
        out["logistic_vs_variance_total_difference"] = float(diff.sum())
    return out


def analyze(series_list: Sequence, estimators: Sequence[str] = METHODS, main: str = "logistic",
            d: int | None = None, m: int | None = None, bins: int = 10,
            P_min: float | None = None, P_max: float | None = None,
            n_bootstrap: int = 200, seed: int = 0,
            bridge_gaps: bool = False) -> tuple[pd.DataFrame, dict]:
    """Curves of every estimator and their fits: the two outputs of the angoricity rule."""
    for name in estimators:
        if name not in METHODS:
            raise ValueError(f"estimator {name!r}: expected one of {METHODS}")
    if main not in estimators:
        raise ValueError(f"main estimator {main!r} is not among the estimators {list(estimators)}")
    if d is None or m is None:
        attrs = series_list[0].attrs
        d = int(attrs["d"]) if d is None else d
        m = int(attrs["m"]) if m is None else m
    ens = Ensemble.from_series(series_list)
    curves, fits, frames = {}, {}, []
    for i, name in enumerate(estimators):
        options = {"bins": bins} if name == "histogram" else {}
        # The same seed replicates for every estimator, so their spreads compare directly.
        curve = angoricity_curve(ens, name, n_bootstrap, np.random.default_rng(seed),
                                 bridge_gaps=bridge_gaps, **options)
        curves[name] = curve
        fits[name] = fit_curve(curve, d, m, P_min, P_max)
        frames.append(curve_frame(curve))
    if ens.dropped:
        for fit in fits.values():
            fit["note"] = (f"{ens.dropped} ladder steps reached by a single series were left"
                           f" out. {fit['note']}").strip()
    doc = {"main_estimator": main, "d": d, "m": m, "n_series": ens.n_series,
           "reference_k": int(ens.ks[ens.reference]), "steps_dropped": ens.dropped,
           "estimators": fits, "diagnostics": ladder_diagnostics(curves)}
    doc.update({k: v for k, v in fits[main].items()})
    return pd.concat(frames, ignore_index=True), doc
