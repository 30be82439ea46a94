"""The fit alpha = A (1/P + 1/sqrt(P_c P)) + offset of a chained angoricity curve.

What is fitted (docs/science.md sections 5 and 9):

- **A and c1 = A / sqrt(P_c)** by weighted least squares on the neighbouring
  differences D_a = alpha_(a+1) - alpha_a = A Delta(1/P) + c1 Delta(1/sqrt P), weights
  1 / sigma_a^2 with sigma_a the difference's own error (:class:`StepCovariance`; the
  stage uses the series bootstrap's, smoothed along the ladder). The differences, not
  the chained levels, are the data: the levels are their cumulative sums, and a fit to
  the levels with independent weights counts every step many times.
- **The offset**, the constant of integration of the chain, is not determined by the
  differences at all. It is fixed by a stated convention: the mean of the level
  residuals alpha_k - A u_k - c1 v_k over the fit range, weighted by 1 / f_k^2 with
  f = A (1/P + 1/sqrt(P_c P)) the fitted model. That makes the relative residuals,
  which the collapse shows, small on average; and since the error of a chained level
  counted from the top of the range grows about like f itself, it is close to the
  inverse-variance weight. The unweighted mean (the old convention) is dominated by the
  huge low-pressure levels and turned any misfit into a shift visible only at high P.
- **The model test.** The errors of neighbouring differences are correlated along the
  ladder (one packing is compressed from step to step), mostly in the direction of the
  model (a packing's own A), but also over a few steps beyond it. :class:`ResidualNoise`
  holds what the series bootstrap says about the residuals once the model is fitted:
  their SD at every step and their correlation by lag. chi^2 of the standardised
  residuals then has mean n under the model and spread sqrt(2 sum_ab rho_ab^2)
  (reported as chi^2/dof with an effective dof), and a window of residuals sums to
  N(0, var) with var from the same correlations.

:func:`find_fit_range` finds where the residuals leave the model: the top of the range
moves down, half a window at a time, while a window of residuals is off by more than a
threshold. The threshold is ``z_max`` made family-wise (:func:`window_threshold`): a range
of many windows would otherwise fail by chance alone (the largest of 20 independent
N(0, 1) exceeds 3 one time in 19).

:func:`linear_fit_operator` returns the fit as a matrix, so that the bootstrap refits
A, c1 and the offset of every replicate with one product
(:mod:`jamming.angoricity.refit`).

This module must not resample, read files or know about series.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

__all__ = [
    "MIN_STEPS",
    "AngoricityFit",
    "FitRange",
    "ResidualNoise",
    "StepCovariance",
    "find_fit_range",
    "fit_angoricity",
    "linear_fit_operator",
    "model",
    "range_tops",
    "residual_noise",
    "window_steps",
    "window_threshold",
]

MIN_STEPS = 4  # fewest differences a fit of two parameters with a residual needs
_EDGE = 1e-12  # relative tolerance of the range ends


def model(P, A: float, c1: float) -> np.ndarray:
    """A/P + c1/sqrt(P): the fitted angoricity without its offset."""
    P = np.asarray(P, dtype=float)
    return A / P + c1 / np.sqrt(P)


@dataclass(frozen=True)
class StepCovariance:
    """Errors of the neighbouring differences, ``sigma`` (the weights are 1/sigma^2)."""

    sigma: np.ndarray
    source: str = "given"

    def __post_init__(self):
        object.__setattr__(self, "sigma", np.asarray(self.sigma, dtype=float))

    def weights_on(self, use: np.ndarray) -> np.ndarray:
        s = self.sigma[use]
        if not np.all(np.isfinite(s) & (s > 0)):
            raise ValueError("every difference inside the fit range needs a positive error")
        return 1.0 / s


@dataclass(frozen=True)
class ResidualNoise:
    """The noise of the weighted residuals r_a = (D_a - model_a) / sigma_a, by the bootstrap.

    ``scale[a]``: SD of r_a under the model (1 without a bootstrap); ``acf[l]``: the
    correlation of standardised residuals l steps apart (acf[0] = 1), pooled along the
    ladder.
    """

    scale: np.ndarray
    acf: np.ndarray
    source: str

    def corr(self, n: int) -> np.ndarray:
        lags = np.abs(np.subtract.outer(np.arange(n), np.arange(n)))
        acf = np.concatenate([self.acf, np.zeros(max(0, n - self.acf.size))])
        return acf[lags]

    def window_z(self, z: np.ndarray, width: int) -> np.ndarray:
        """Sums of ``width`` consecutive standardised residuals over their SD."""
        if z.size < width or width < 1:
            return np.zeros(0)
        c = np.concatenate([[0.0], np.cumsum(z)])
        var = float(self.corr(width).sum())
        return (c[width:] - c[:-width]) / math.sqrt(max(var, 1e-12))

    def chi2(self, z: np.ndarray) -> tuple[float, float, float]:
        """(chi^2/n, its SD under the model, effective dof) of standardised residuals z."""
        n = z.size
        if n == 0:
            return math.nan, math.nan, math.nan
        sum_rho2 = float((self.corr(n) ** 2).sum())
        spread = math.sqrt(2.0 * sum_rho2) / n
        return float(z @ z / n), spread, 2.0 / spread**2


@dataclass(frozen=True)
class AngoricityFit:
    """alpha = A (1/P + 1/sqrt(P_c P)) + offset over [P_min, P_max]."""

    A: float
    c1: float  # A / sqrt(P_c)
    offset: float
    P_c: float  # nan when c1 <= 0 or A <= 0 (no crossover inside the model)
    P_min: float
    P_max: float
    n_points: int  # ladder steps inside the range
    chi2_dof: float  # mean squared standardised residual (1 under the model)
    chi2_dof_spread: float  # its SD under the model
    dof: float  # effective degrees of freedom: 2 / spread^2
    residuals: np.ndarray = field(repr=False)  # standardised difference residuals inside

    @property
    def chi2_p_value(self) -> float:
        """P(chi^2 >= observed) under the model (chi^2 with the effective dof)."""
        if not (self.dof > 0 and np.isfinite(self.chi2_dof)):
            return math.nan
        return float(stats.chi2.sf(self.chi2_dof * self.dof, self.dof))


def _check_curve(P, alpha):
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
    return P, alpha


def _inside(P, P_min, P_max):
    lo = P.min() if P_min is None else float(P_min)
    hi = P.max() if P_max is None else float(P_max)
    return lo, hi, (P >= lo * (1 - _EDGE)) & (P <= hi * (1 + _EDGE))


def _covariance(P, step_stderr) -> StepCovariance:
    if isinstance(step_stderr, StepCovariance):
        cov = step_stderr
    elif step_stderr is None:
        cov = StepCovariance(np.ones(P.size - 1), "equal weights")
    else:
        cov = StepCovariance(np.asarray(step_stderr, dtype=float))
    if cov.sigma.shape != (P.size - 1,):
        raise ValueError(f"step errors must hold {P.size - 1} values, got {cov.sigma.shape}")
    return cov


def _design(P):
    """Rows alpha -> differences, and the differences of the columns 1/P, 1/sqrt(P)."""
    n = P.size
    diff = (np.eye(n, k=1) - np.eye(n))[:-1]
    return diff, diff @ np.column_stack([1.0 / P, 1.0 / np.sqrt(P)])


def linear_fit_operator(P, cov: StepCovariance, inside: np.ndarray, weights_f=None):
    """The fit as linear maps of the chained levels alpha (one entry per ladder step).

    Returns (M, o): ``M @ alpha`` is (A, c1) and ``o @ alpha`` the offset, with the
    offset weights 1 / f^2 of ``weights_f`` (the model f at every step; None, or a model
    that is not positive over the range: 1/u^2, i.e. the pure 1/P law).
    """
    P = np.asarray(P, dtype=float)
    use = inside[:-1] & inside[1:]
    if use.sum() < MIN_STEPS:
        raise ValueError(
            f"the fit range holds {int(use.sum())} differences (expected at least {MIN_STEPS})"
        )
    diff, D = _design(P)
    w = cov.weights_on(use)
    X = D[use] * w[:, None]
    scale = np.abs(X).max(axis=0)  # 1/P spans many decades more than 1/sqrt(P)
    pinv = np.linalg.pinv(X / scale)
    M = (pinv / scale[:, None]) @ (diff[use] * w[:, None])
    u = 1.0 / P
    f = u if weights_f is None else np.asarray(weights_f, dtype=float)
    if not np.all(f[inside] > 0):
        f = u  # the model crosses zero in the range (c1 < 0): the 1/P weights instead
    ow = np.where(inside, 1.0 / f**2, 0.0)
    ow /= ow.sum()
    # offset = sum_k ow_k (alpha_k - A u_k - c1 v_k), linear in alpha through M
    o = ow - (ow @ np.column_stack([u, 1.0 / np.sqrt(P)])) @ M
    return M, o


def smooth_sd(values: np.ndarray, half: int) -> np.ndarray:
    """sqrt of the running mean of values^2 over +-half entries (finite, positive ones).

    SDs from a bootstrap over a few series scatter like chi with n-1 degrees of freedom;
    the mean of their squares is unbiased where a median (of their logs) is not, by
    about 20 % in the variance for 4 series.
    """
    ok = np.isfinite(values) & (values > 0)
    if not ok.any():
        return np.ones(values.size)
    sq = np.where(ok, values, 0.0) ** 2
    c = np.concatenate([[0.0], np.cumsum(sq)])
    k = np.concatenate([[0], np.cumsum(ok)])
    idx = np.arange(values.size)
    lo, hi = np.maximum(0, idx - half), np.minimum(values.size, idx + half + 1)
    count = k[hi] - k[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.sqrt((c[hi] - c[lo]) / count)
    good = count > 0
    return np.interp(idx, np.flatnonzero(good), out[good])


def residual_noise(
    P,
    cov: StepCovariance,
    inside_fit: np.ndarray,
    evaluate: np.ndarray,
    boot: np.ndarray | None,
    n_series: int,
    max_lag: int,
    smooth_half: int,
) -> ResidualNoise:
    """The noise of the residuals on the differences ``evaluate`` for a fit on ``inside_fit``.

    Every replicate of ``boot`` (n_boot, n_steps) is refitted on the same range; the
    spread of its residuals about their mean is the noise (times n/(n-1), the bootstrap's
    small-sample bias), smoothed along the ladder over +-``smooth_half`` differences (the
    SDs of a few series scatter like chi with n-1 dof, and along a ladder of one packing
    per series they scatter together: only a wide window averages that out); the
    correlation by lag is pooled over the evaluated differences, up to ``max_lag``. Without replicates: scale 1, no
    correlation (then chi^2/dof also holds whatever correlation the steps have).
    """
    n_eval = int(evaluate.sum())
    if boot is None or boot.shape[0] < 3 or n_series < 2:
        return ResidualNoise(np.ones(n_eval), np.array([1.0]), "the step errors (no bootstrap)")
    M, _ = linear_fit_operator(P, cov, inside_fit)
    _, D = _design(np.asarray(P, dtype=float))
    r = (np.diff(boot, axis=1) - (boot @ M.T) @ D.T)[:, evaluate] / cov.sigma[evaluate]
    e = r - r.mean(axis=0)
    sd = np.std(e, axis=0, ddof=1)
    scale = smooth_sd(sd * math.sqrt(n_series / (n_series - 1)), max(1, smooth_half))
    es = e / np.where(sd > 0, sd, np.inf)
    lags = min(max_lag, n_eval - 1)
    acf = np.ones(lags + 1)
    for lag in range(1, lags + 1):
        acf[lag] = float(np.mean((es[:, :-lag] * es[:, lag:]).sum(axis=0) / (es.shape[0] - 1)))
    return ResidualNoise(scale, acf, "series bootstrap, every replicate refitted on the range")


def fit_angoricity(
    P,
    alpha,
    step_stderr=None,
    P_min: float | None = None,
    P_max: float | None = None,
    noise: ResidualNoise | None = None,
) -> AngoricityFit:
    """Weighted fit of A, c1 on the differences inside [P_min, P_max]; the offset by convention.

    ``step_stderr``: a :class:`StepCovariance`, the SDs of the n-1 differences, or None
    (equal weights). Only differences with both ends inside the range enter. ``noise``
    (from :func:`residual_noise` on this range): the residuals' SDs and correlations for
    chi^2/dof and its spread; None: the step errors as they are, independent. ValueError
    for fewer than ``MIN_STEPS`` differences.
    """
    P, alpha = _check_curve(P, alpha)
    cov = _covariance(P, step_stderr)
    lo, hi, inside = _inside(P, P_min, P_max)
    try:
        M, _ = linear_fit_operator(P, cov, inside)
    except ValueError as exc:
        raise ValueError(
            f"angoricity fit range [{lo:.3g}, {hi:.3g}]: {exc} (the steps span"
            f" [{P.min():.3g}, {P.max():.3g}])"
        ) from None
    A, c1 = M @ alpha
    # The offset weights use the fitted model: recompute the map with them.
    M, o = linear_fit_operator(P, cov, inside, model(P, A, c1))
    use = inside[:-1] & inside[1:]
    _, D = _design(P)
    r = (np.diff(alpha) - D @ np.array([A, c1]))[use] / cov.sigma[use]
    if noise is None:
        noise = ResidualNoise(np.ones(r.size), np.array([1.0]), "independent step errors")
    if noise.scale.size != r.size:
        raise ValueError(f"noise model for {noise.scale.size} differences, the range has {r.size}")
    z = r / noise.scale
    chi2, spread, dof = noise.chi2(z)
    P_c = float((A / c1) ** 2) if (A > 0 and c1 > 0) else math.nan
    return AngoricityFit(
        float(A),
        float(c1),
        float(o @ alpha),
        P_c,
        float(lo),
        float(hi),
        int(inside.sum()),
        chi2,
        spread,
        dof,
        z,
    )


@dataclass(frozen=True)
class FitRange:
    """Where the model holds: the range found, its largest window z, and what lies above."""

    P_min: float
    P_max: float
    P_cap: float
    window_steps: int
    z_max_inside: float  # the largest |window z| of the accepted fit
    z_above: float | None  # window z of the first window above the range (None: none)
    holds: bool  # False: no range of the minimal span passes; the whole range is returned
    note: str
    fit: AngoricityFit = field(repr=False)
    noise: ResidualNoise = field(repr=False)
    # the range's fit: chi^2/dof over everything up to the cap, and its spread
    chi2_dof_cap: tuple[float, float] = (math.nan, math.nan)
    tested: bool = True  # False: no noise model (one series), the range is [P_min, P_cap]


def window_threshold(z_max: float, n_differences: int, width: int) -> float:
    """|z| beyond which the largest of the sliding windows of a range is significant.

    The family-wise false-alarm probability of all the windows together equals that of
    one two-sided test at ``z_max``: the threshold is Phi^-1(1 - p / (2 n_eff)) with
    p = 2 Phi(-z_max) and n_eff = 1.8 n / sqrt(width) effectively independent windows
    (overlapping sliding sums; calibrated by Monte Carlo on white noise for n = 60..300
    differences and widths 5..20 at z_max = 3, within 20 % in n_eff, i.e. a few percent
    in the threshold). Correlated residuals make overlapping windows more alike: fewer
    effective tests, so the threshold errs on the safe side.
    """
    n_eff = max(1.0, 1.8 * n_differences / math.sqrt(max(width, 1)))
    p = 2.0 * stats.norm.sf(z_max)
    return float(stats.norm.isf(p / (2.0 * n_eff)))


def _try_range(P, alpha, cov, lo, hi, cap, boot, n_series, width, smooth_half):
    """Fit on [lo, hi], test on [lo, cap]: (fit, noise, worst |z| inside, z above, chi^2 to cap).

    The noise of the residuals is estimated on [lo, cap] with the fit of [lo, hi]; the
    window above the range and chi^2 over the whole of [lo, cap] use it too.
    """
    _, _, inside = _inside(P, lo, hi)
    _, _, upto_cap = _inside(P, lo, cap)
    evaluate = upto_cap[:-1] & upto_cap[1:]
    noise_all = residual_noise(P, cov, inside, evaluate, boot, n_series, width, smooth_half)
    used_in_eval = (inside[:-1] & inside[1:])[evaluate]
    noise = ResidualNoise(noise_all.scale[used_in_eval], noise_all.acf, noise_all.source)
    fit = fit_angoricity(P, alpha, cov, lo, hi, noise)
    z = noise.window_z(fit.residuals, min(width, fit.residuals.size))
    worst = float(np.max(np.abs(z))) if z.size else 0.0
    _, D = _design(P)
    r = (np.diff(alpha) - D @ np.array([fit.A, fit.c1]))[evaluate] / cov.sigma[evaluate]
    z_all = r / noise_all.scale
    above = None
    if (~used_in_eval).any():
        za = z_all[~used_in_eval][:width]
        above = float(za.sum() / math.sqrt(noise_all.corr(za.size).sum()))
    return fit, noise, worst, above, noise_all.chi2(z_all)[:2]


def window_steps(P, window_decades: float, smoothing_decades: float) -> tuple[int, int]:
    """(steps in a residual window, half-width in steps of the noise smoothing) on ladder P."""
    P = np.asarray(P, dtype=float)
    steps_per_decade = (P.size - 1) / max(math.log10(P[-1] / P[0]), 1e-12)
    width = max(3, int(round(window_decades * steps_per_decade)))
    half = max(1, int(round(smoothing_decades / 2 * steps_per_decade)))
    return width, half


def range_tops(P, lo: float, cap: float, window_decades: float, min_decades: float) -> list:
    """The tops :func:`find_fit_range` tries, in order: ``cap``, then half a window lower
    each time, down to the last one still ``min_decades`` above ``lo``.

    The sequence depends on the ladder and the settings only, not on the data, so the
    bootstrap can test every replicate on the same candidate ranges
    (:mod:`jamming.angoricity.reselect`).
    """
    P = np.asarray(P, dtype=float)
    tops, hi = [float(cap)], float(cap)
    while True:
        below = np.flatnonzero(P <= hi / 10 ** (window_decades / 2) * (1 + _EDGE))
        if below.size == 0 or math.log10(P[below[-1]] / lo) < min_decades:
            return tops
        if P[below[-1]] >= hi:  # a window narrower than one step: no lower top
            return tops
        hi = float(P[below[-1]])
        tops.append(hi)


def find_fit_range(
    P,
    alpha,
    cov: StepCovariance,
    P_min: float | None,
    P_cap: float | None,
    window_decades: float,
    z_max: float,
    min_decades: float,
    boot: np.ndarray | None = None,
    n_series: int = 1,
    smoothing_decades: float = 2.0,
    test: bool = True,
) -> FitRange:
    """The top of the fit range, found from the data.

    Start at [P_min, P_cap]; fit; while the largest window (``window_decades`` of steps)
    of standardised difference residuals is beyond the family-wise threshold of
    ``z_max`` (:func:`window_threshold`), lower the top by half a window and refit. The
    range found is where the residuals leave the model; the window just above it,
    extrapolated from the range's fit, is reported (``z_above``). If every range of at
    least ``min_decades`` fails, the model holds nowhere at that span: the whole range is
    returned with ``holds=False`` (a warning for the caller). ``boot`` (replicates of
    alpha) and ``n_series`` give the residual noise (:func:`residual_noise`, smoothed over
    ``smoothing_decades``; without them the errors ``cov`` are taken as they are).
    ``test=False`` (no honest errors: one series) skips the test: the range is
    [P_min, P_cap] (``tested=False``). ValueError when [P_min, P_cap] holds too few steps.
    """
    P, alpha = _check_curve(P, alpha)
    cov = _covariance(P, cov)
    lo, cap, _ = _inside(P, P_min, P_cap)
    width, half = window_steps(P, window_decades, smoothing_decades)

    def attempt(hi):
        out = _try_range(P, alpha, cov, lo, hi, cap, boot, n_series, width, half)
        limit = window_threshold(z_max, out[0].residuals.size, width)
        return out, limit

    full, full_limit = attempt(cap)
    hi, ((fit, noise, worst, above, chi2_cap), limit) = cap, (full, full_limit)
    if not test:
        note = (
            "not tested: the residuals have no noise model (with one series the iid errors"
            " are too small for overlapping clusters); the fit uses"
            f" [{lo:.3g}, {cap:.3g}]"
        )
        return FitRange(lo, cap, cap, width, worst, None, True, note, fit, noise, chi2_cap, False)
    tops = range_tops(P, lo, cap, window_decades, min_decades)
    j = 0
    while worst > limit:
        j += 1
        if j >= len(tops):
            note = (
                f"the model holds over no range of {min_decades:g} decades from"
                f" P={lo:.3g}: over [{lo:.3g}, {cap:.3g}] a window of {width} residuals"
                f" reaches |z|={full[2]:.1f} (limit {full_limit:.2f} for its"
                f" {full[0].residuals.size} differences, z_max={z_max:g}), and every shorter"
                f" range down to {min_decades:g} decades fails too; the fit uses the whole"
                " range"
            )
            return FitRange(
                lo, cap, cap, width, full[2], None, False, note, full[0], full[1], full[4]
            )
        hi = tops[j]
        (fit, noise, worst, above, chi2_cap), limit = attempt(hi)
    if above is None:
        note = (
            f"the model holds up to the top P={hi:.3g} (largest window |z|={worst:.1f},"
            f" limit {limit:.2f})"
        )
    else:
        note = (
            f"the residuals leave the model above P={hi:.3g}: up to P={cap:.3g} a window of"
            f" residuals reaches |z|={full[2]:.1f} (limit {full_limit:.2f}); extrapolated"
            f" from the fit up to P={hi:.3g}, the next differences deviate by z={above:.1f}"
        )
    return FitRange(lo, hi, cap, width, worst, above, True, note, fit, noise, chi2_cap)
