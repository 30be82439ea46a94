"""One estimator's fit with honest errors: every bootstrap replicate re-finds its range and
refits A, c1 and the offset there.

:func:`fit_curve` takes a :class:`~jamming.angoricity.bootstrap.CurveResult` and

1. takes the errors of the neighbouring differences from the series bootstrap
   (:func:`step_covariance`): the iid error of each difference times the bootstrap's
   inflation factor, smoothed along the ladder (the raw bootstrap SD of one difference
   from a few series is too noisy to weight with);
2. finds the fit range from the data (:func:`jamming.angoricity.fit.find_fit_range`),
   testing the residuals against their own bootstrap noise (SDs and correlation along
   the ladder, every replicate refitted);
3. fits A, c1 (weighted least squares on the differences) and the offset (its stated
   convention), and in every replicate re-finds the range and refits there
   (:class:`~jamming.angoricity.reselect.RangeSelector`), so that the errors of A, P_c,
   the offset and of every point alpha - offset come from one refit per replicate; the
   chained level anchored at the reference step, whose spread holds the common shift
   the offset absorbs, is not used for any error;
4. refits the paper's two branches separately: A from the 1/P decades alone
   (P / P_c < ``low_branch_x_max``) and P_c from the crossover decades with that A;
5. computes the collapse numbers (:mod:`jamming.angoricity.collapse`) and the warnings.

Errors are the series bootstrap's SDs times sqrt(n / (n - 1)) (the bootstrap over n
series understates a variance by (n - 1) / n); the ``*_ci`` are 95 % Student-t intervals
with n - 1 degrees of freedom (on ln P_c for P_c). Every replicate re-finds its own fit
range (:class:`jamming.angoricity.reselect.RangeSelector`: the data's settings, step
errors and noise model) and refits there, so the range's selection is part of the
errors; ``fit_range`` says how the replicates' tops spread, ``errors_fixed_range`` what
the errors would be with the data's range kept, and every error is at least that
fixed-range one (selection can only add to the error of the estimate the data's range
gives; a replicate that moves to a range where the fit is tighter than the data's must
not shrink it). The branch comparisons stay paired on
the data's range (they test the model on that range). ``jackknife``: the fit with each
series left out (range re-found too), its SD against the bootstrap error, a warning when
one series dominates.

This module must not read or write files, or chain differences.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from jamming.angoricity.bootstrap import CurveResult
from jamming.angoricity.collapse import collapse_stats, scaled_points
from jamming.angoricity.fit import (
    MIN_STEPS,
    StepCovariance,
    _design,
    find_fit_range,
    linear_fit_operator,
    model,
    smooth_sd,
)
from jamming.angoricity.reselect import RangeSelector, Selection
from jamming.angoricity.settings import AngoricitySettings

__all__ = ["SINGLE_SERIES_NOTE", "FitOutput", "fit_curve", "step_covariance"]

SINGLE_SERIES_NOTE = (
    "one series only: error bars are not estimable (clusters of one packing overlap and"
    " are strongly correlated, so resampling them would understate the error several-fold);"
    " run more seeds for A_err and P_c_err"
)
ERR_DEFINITION = (
    "series-bootstrap SD x sqrt(n/(n-1)), every replicate re-finding its fit range (the"
    " data's settings and noise model) and refitting A, c1 and the offset there;"
    " *_ci: 95 % Student-t intervals, n-1 dof (P_c: on ln P_c)"
)
WARN_P = 0.0027  # two-sided p of a 3 sigma normal deviation: the branches' warning level
# Leave-one-series-out SD beyond this many bootstrap errors: one series dominates. For a
# smooth estimate the two agree (both are the series' linear influence); with 4 series
# each is uncertain by ~40 %, so a factor 2 is well beyond their chance disagreement.
JACKKNIFE_WARN_RATIO = 2.0
OFFSET_CONVENTION = "mean of the level residuals over the fit range, weights 1/model^2"


class FitOutput:
    """A fit document (file layout ``angoricity_fit``) and per-step columns of the curve."""

    def __init__(self, doc: dict, columns: dict):
        self.doc = doc
        self.columns = columns


def _finite(value):
    return float(value) if value is not None and np.isfinite(value) else None


def _good_rows(curve: CurveResult) -> np.ndarray | None:
    if curve.boot_alpha is None:
        return None
    return np.all(np.isfinite(curve.boot_alpha), axis=1)


def step_covariance(curve: CurveResult, smooth_half: int) -> StepCovariance:
    """Errors of the differences: iid x (bootstrap SD / iid SD, smoothed) x sqrt(n/(n-1)).

    The inflation factor (how much the overlapping clusters of a packing inflate the iid
    error) is smoothed over +-smooth_half steps (root mean square). With one series (no
    bootstrap): the iid errors, which are too small for correlated clusters.
    """
    iid = curve.step_stderr
    ok = _good_rows(curve)
    if ok is None or ok.sum() < 3:
        return StepCovariance(iid, "iid errors (no series bootstrap)")
    n = curve.n_series
    sd = np.std(curve.boot_steps[ok], axis=0, ddof=1)
    inflation = smooth_sd(sd / iid, max(1, smooth_half))
    return StepCovariance(
        iid * inflation * math.sqrt(n / (n - 1)),
        "iid errors x the series bootstrap's inflation, smoothed along the ladder",
    )


def _sd(reps, log=False):
    reps = np.asarray(reps, dtype=float)
    reps = reps[np.isfinite(reps) & ((reps > 0) if log else True)]
    if reps.size < 3:
        return None
    return float(np.std(np.log(reps) if log else reps, ddof=1))


def _err_ci(value, reps, n, log=False, floor=None):
    """Corrected SD and Student-t 95 % interval from replicate values; (None, None) if too few.

    ``floor``: replicate values of the same estimate on the data's fit range; the error is
    at least theirs (see :func:`fit_curve`: re-selection can only add to the error of the
    estimate the data's range gives).
    """
    sd, sd_log = _sd(reps), _sd(reps, log=True) if log else None
    if sd is None or value is None or not np.isfinite(value) or (log and value <= 0):
        return None, None
    if floor is not None:
        sd = max(sd, _sd(floor) or 0.0)
        if log:
            sd_log = max(sd_log or 0.0, _sd(floor, log=True) or 0.0)
    corr = math.sqrt(n / (n - 1))
    t = float(stats.t.ppf(0.975, n - 1))
    err = sd * corr
    if log:
        s = sd_log * corr
        return err, [float(value * math.exp(-t * s)), float(value * math.exp(t * s))]
    return err, [float(value - t * err), float(value + t * err)]


def _z_p(difference: float, err: float | None, n: int):
    """(z, two-sided p) of a difference with a bootstrap error over n series (t, n-1 dof)."""
    if not err:
        return None, None
    z = difference / err
    return float(z), float(2 * stats.t.sf(abs(z), n - 1))


def _branch_operator(P, cov, use_steps, A_fixed_map=None):
    """Linear map(s) for a branch fit on the steps ``use_steps`` (boolean per step).

    Without ``A_fixed_map``: (A, c1) both free, returns M (2 x n). With it (a row map
    alpha -> A), c1 alone with A fixed: returns the row map alpha -> c1.
    """
    if A_fixed_map is None:
        M, _ = linear_fit_operator(P, cov, use_steps)
        return M
    used = use_steps[:-1] & use_steps[1:]
    if used.sum() < MIN_STEPS:
        raise ValueError(f"{int(used.sum())} differences (expected at least {MIN_STEPS})")
    diff, D = _design(P)
    w = cov.weights_on(used)
    Wd = diff[used] * w[:, None]
    xu, xv = D[used, 0] * w, D[used, 1] * w
    # c1 = xv . (W diff alpha - xu A) / xv . xv, with A = A_fixed_map @ alpha
    return (xv @ Wd - (xv @ xu) * A_fixed_map) / (xv @ xv)


def _no_fit(curve, settings, reason):
    keys = (
        "A",
        "c1",
        "P_c",
        "offset",
        "A_over_dm",
        "chi2_dof",
        "A_err",
        "A_ci",
        "P_c_err",
        "P_c_ci",
        "A_over_dm_err",
        "A_over_dm_ci",
        "offset_err",
    )
    doc = {
        **{k: None for k in keys},
        "fit_P_min": settings.fit_P_min,
        "fit_P_max": None,
        "fit_P_cap": settings.fit_P_max,
        "n_points": 0,
        "n_series": curve.n_series,
        "n_bootstrap": 0,
        "n_bootstrap_failed": 0,
        "warnings": [f"no fit: {reason}"],
        "note": f"no fit: {reason}",
    }
    nan = np.full(curve.P.size, np.nan)
    cols = {"alpha_err": nan, "alpha_scaled": nan, "alpha_scaled_err": nan, "in_fit": nan}
    cols["step_value_boot_err"] = np.concatenate([[np.nan], nan[1:]])
    return FitOutput(doc, cols)


def _range_settings(settings: AngoricitySettings, boot: np.ndarray | None, n: int) -> dict:
    """Keyword arguments of the range's selection, shared by the data's
    (:func:`~jamming.angoricity.fit.find_fit_range`) and the replicates'
    (:class:`~jamming.angoricity.reselect.RangeSelector`): the same settings and noise."""
    return {
        "P_min": settings.fit_P_min,
        "P_cap": settings.fit_P_max,
        "window_decades": settings.residual_window_decades,
        "z_max": settings.residual_z_max,
        "min_decades": settings.fit_min_decades,
        "boot": boot,
        "n_series": n,
        "smoothing_decades": settings.noise_smoothing_decades,
    }


def fit_curve(curve: CurveResult, d: int, m: int, settings: AngoricitySettings) -> FitOutput:
    """Fit, errors from refitting every replicate, branches, collapse numbers, warnings."""
    P, alpha, n = curve.P, curve.alpha, curve.n_series
    per_decade = (P.size - 1) / max(math.log10(P[-1] / P[0]), 1e-12)
    half = max(1, int(round(settings.noise_smoothing_decades / 2 * per_decade)))
    cov = step_covariance(curve, half)
    ok = _good_rows(curve)
    boot = None if ok is None else curve.boot_alpha[ok]
    try:
        found = find_fit_range(
            P,
            alpha,
            cov,
            **_range_settings(settings, boot, n),
            test=boot is not None and boot.shape[0] >= 3 and n > 1,
        )
    except ValueError as exc:
        return _no_fit(curve, settings, str(exc))
    fit = found.fit
    inside = (P >= found.P_min * (1 - 1e-12)) & (P <= found.P_max * (1 + 1e-12))
    M, o = linear_fit_operator(P, cov, inside, model(P, fit.A, fit.c1))
    warnings: list[str] = []
    notes: list[str] = []
    if not found.holds:
        warnings.append(found.note)
    elif found.z_above is not None or not found.tested:
        notes.append(found.note)
    spread = fit.chi2_dof_spread
    if boot is None or boot.shape[0] < 3:
        notes.append(
            "chi2/dof uses the iid step errors (no series bootstrap): it measures how much"
            " overlapping clusters inflate them, not whether the model holds"
        )
    elif np.isfinite(fit.chi2_dof) and fit.chi2_dof > 1 + 3 * spread:
        warnings.append(
            f"chi2/dof = {fit.chi2_dof:.2f} over the fit range, expected 1 +- {spread:.2f}"
            f" ({fit.dof:.1f} effective dof, p = {fit.chi2_p_value:.2g}): the differences"
            " scatter about the model more than their bootstrap noise"
        )
    if np.isfinite(fit.P_c) and fit.P_c > fit.P_max:
        # d = 2, N = 256 of the default scene: the range stopped at 3.2e-3, P_c = 0.031
        warnings.append(
            f"P_c = {fit.P_c:.3g} lies above the top of the fit range (P = {fit.P_max:.3g}):"
            " the crossover is not in the data fitted, so P_c extrapolates the 1/P branch"
        )
    doc = {
        "A": fit.A,
        "c1": fit.c1,
        "P_c": fit.P_c if np.isfinite(fit.P_c) else None,
        "offset": fit.offset,
        "A_over_dm": fit.A / (d * m),
        "fit_P_min": fit.P_min,
        "fit_P_max": fit.P_max,
        "fit_P_cap": found.P_cap,
        "fit_range": {
            "found_from_data": found.tested,
            "holds": found.holds,
            "window_steps": found.window_steps,
            "z_max": settings.residual_z_max,
            "largest_window_z_inside": found.z_max_inside,
            "window_z_above": found.z_above,
            "chi2_dof_to_cap": _finite(found.chi2_dof_cap[0]),
            "chi2_dof_to_cap_spread": _finite(found.chi2_dof_cap[1]),
            "note": found.note,
        },
        "n_points": fit.n_points,
        "chi2_dof": fit.chi2_dof if np.isfinite(fit.chi2_dof) else None,
        "chi2_dof_spread": spread if np.isfinite(spread) else None,
        "dof": fit.dof if np.isfinite(fit.dof) else None,
        "chi2_p_value": fit.chi2_p_value if np.isfinite(fit.chi2_p_value) else None,
        "residual_noise": {
            "source": found.noise.source,
            "acf": [float(v) for v in found.noise.acf],
        },
        "n_series": n,
        "weights": f"1/sigma^2 of each difference; sigma: {cov.source}",
        "offset_convention": OFFSET_CONVENTION,
        "err_definition": ERR_DEFINITION,
        "n_bridged": len(curve.bridged),
    }
    if not np.isfinite(fit.P_c):
        warnings.append("c1 = A/sqrt(P_c) <= 0 in the fit range: no crossover pressure")
    if curve.bridged:
        notes.append(
            f"{len(curve.bridged)} of {len(curve.pairs)} differences had no overlap"
            " and were bridged by the variance estimator (step_method in the curve)"
        )
    cols = {"in_fit": inside.astype(float)}
    A_b = off_b = A_fix_b = None
    if boot is None or boot.shape[0] < 3:
        notes.append(SINGLE_SERIES_NOTE if n == 1 else "too few bootstrap replicates for errors")
        for k in ("A", "P_c", "A_over_dm", "offset"):
            doc[f"{k}_err"], doc[f"{k}_ci"] = None, None
        doc["n_bootstrap"], doc["n_bootstrap_failed"] = 0, 0
        nan = np.full(P.size, np.nan)
        cols.update(alpha_err=nan, alpha_scaled_err=nan)
        cols["step_value_boot_err"] = np.concatenate([[np.nan], nan[1:]])
    else:
        # Every replicate re-finds its fit range (the data's settings and noise model) and
        # refits there: the range's selection is part of every error below.
        selector = RangeSelector(P, alpha, cov, **_range_settings(settings, boot, n))
        sel = selector.select(boot, replicates=True)
        A_b, off_b, Pc_b = sel.A, sel.offset, sel.P_c
        fixed = boot @ M.T  # the data's range kept: for the branches and for comparison
        A_fix_b = fixed[:, 0]
        doc["n_bootstrap"], doc["n_bootstrap_failed"] = int(ok.sum()), int((~ok).sum())
        doc["fit_range"].update(_replicate_ranges(sel, fit.P_max, notes))
        with np.errstate(invalid="ignore", divide="ignore"):
            Pc_fix_b = np.where((fixed > 0).all(axis=1), (A_fix_b / fixed[:, 1]) ** 2, np.nan)
        doc["errors_fixed_range"] = {
            "A_err": _err_ci(fit.A, A_fix_b, n)[0],
            "P_c_err": _err_ci(fit.P_c, Pc_fix_b, n, log=True)[0],
            "offset_err": _err_ci(fit.offset, boot @ o, n)[0],
            "note": "the same replicates with the data's fit range kept (the old error bars)",
        }
        doc["A_err"], doc["A_ci"] = _err_ci(fit.A, A_b, n, floor=A_fix_b)
        doc["A_over_dm_err"] = None if doc["A_err"] is None else doc["A_err"] / (d * m)
        doc["A_over_dm_ci"] = None if doc["A_ci"] is None else [c / (d * m) for c in doc["A_ci"]]
        doc["P_c_err"], doc["P_c_ci"] = _err_ci(fit.P_c, Pc_b, n, log=True, floor=Pc_fix_b)
        doc["offset_err"], doc["offset_ci"] = _err_ci(fit.offset, off_b, n, floor=boot @ o)
        if np.isfinite(fit.P_c) and np.isnan(Pc_b).any():
            notes.append(
                f"{int(np.isnan(Pc_b).sum())} bootstrap replicates had no crossover"
                " (c1 <= 0) and are left out of P_c_err"
            )
        if (~ok).any():
            notes.append(
                f"{int((~ok).sum())} bootstrap replicates failed (a difference had no overlap)"
            )
        corr = math.sqrt(n / (n - 1))
        shifted = boot - off_b[:, None]
        kept = boot - (boot @ o)[:, None]  # on the data's range: the floor of the errors
        cols["alpha_err"] = np.maximum(np.std(shifted, axis=0, ddof=1), kept.std(axis=0, ddof=1))
        cols["alpha_err"] *= corr
        good, good_fix = A_b > 0, A_fix_b > 0
        cols["alpha_scaled_err"] = corr * np.maximum(
            np.std(shifted[good] / A_b[good, None], axis=0, ddof=1),
            np.std(kept[good_fix] / A_fix_b[good_fix, None], axis=0, ddof=1),
        )
        cols["step_value_boot_err"] = np.concatenate(
            [[np.nan], np.std(np.diff(boot, axis=1), axis=0, ddof=1) * corr]
        )
        doc["curve_draws"] = _influence(curve, ok, shifted, A_b, fit, corr)
        doc["jackknife"] = _jackknife(curve, selector, fit, doc, warnings)
    cols["alpha_scaled"] = (alpha - fit.offset) / fit.A if fit.A > 0 else np.full(P.size, np.nan)
    doc["branches"] = _branches(P, alpha, cov, inside, fit, M, boot, A_fix_b, n, settings, warnings)
    doc["collapse"] = _collapse(P, cols, fit, settings, warnings)
    doc["warnings"] = warnings
    doc["note"] = " ".join(s.rstrip(".") + "." for s in notes + warnings)
    return FitOutput(doc, cols)


def _replicate_ranges(sel: Selection, P_max: float, notes: list) -> dict:
    """How the replicates' re-found tops spread about the data's ``P_max``."""
    tops = sel.P_max
    lower = tops < P_max * (1 - 1e-9)
    higher = tops > P_max * (1 + 1e-9)
    q = np.quantile(tops, [0.05, 0.25, 0.5, 0.75, 0.95])
    out = {
        "replicates_refound": True,
        "replicate_P_max": {k: float(v) for k, v in zip(("q05", "q25", "q50", "q75", "q95"), q)},
        "replicate_other_top": float(np.mean(lower | higher)),
        "replicate_lower_top": float(np.mean(lower)),
        "replicate_no_range": int(sel.no_range.sum()),
    }
    if (lower | higher).any():
        notes.append(
            f"the fit range was re-found in every replicate: {np.mean(lower | higher):.0%}"
            f" chose another top than P={P_max:.3g} (5-95 %: {q[0]:.3g} to {q[-1]:.3g}),"
            " and the errors include it (errors_fixed_range: with the range kept)"
        )
    if sel.no_range.any():
        notes.append(
            f"{int(sel.no_range.sum())} of {tops.size} bootstrap replicates found no range"
            " where the model holds over the minimal span; they use the whole range, as the"
            " data would"
        )
    return out


def _jackknife(curve, selector: RangeSelector, fit, doc, warnings) -> dict | None:
    """The fit with each series left out (range re-found), against the bootstrap errors."""
    J = curve.jack_alpha
    n = curve.n_series
    if J is None or n < 3:
        return None
    good = np.all(np.isfinite(J), axis=1)
    rows = [{"left_out": i} for i in range(n)]
    out: dict = {"definition": "the fit with series i left out, its range re-found"}
    if good.any():
        sel = selector.select(J[good], noise_scale=math.sqrt(n / (n - 1)))  # n-1 series
        for i, A, Pc, top, none in zip(
            np.flatnonzero(good), sel.A, sel.P_c, sel.P_max, sel.no_range
        ):
            rows[i].update(A=float(A), P_c=_finite(Pc), fit_P_max=float(top), no_range=bool(none))
    for i in np.flatnonzero(~good):
        rows[i]["note"] = "some steps were reached by this series alone: no fit without it"
    out["series"] = rows
    if not good.all():
        out["note"] = "not every series can be left out: no jackknife SD"
        return out
    k = (n - 1) / n
    A_i = np.array([r["A"] for r in rows])
    out["A_sd"] = float(math.sqrt(k * np.sum((A_i - A_i.mean()) ** 2)))
    Pc_i = np.array([np.nan if r["P_c"] is None else r["P_c"] for r in rows])
    out["P_c_sd"] = (
        float(math.sqrt(k * np.sum((Pc_i - Pc_i.mean()) ** 2))) if np.isfinite(Pc_i).all() else None
    )
    for key in ("A", "P_c"):
        err, sd = doc.get(f"{key}_err"), out[f"{key}_sd"]
        ratio = sd / err if (err and sd is not None) else None
        out[f"{key}_sd_over_err"] = ratio
        if ratio is not None and ratio > JACKKNIFE_WARN_RATIO:
            vals = A_i if key == "A" else Pc_i
            far = int(np.argmax(np.abs(vals - getattr(fit, key))))
            warnings.append(
                f"leaving one series out moves {key} from {getattr(fit, key):.4g} to"
                f" {vals.min():.4g}..{vals.max():.4g} (series {far} the farthest): the"
                f" jackknife SD {sd:.3g} is {ratio:.1f} times the bootstrap error {err:.3g};"
                " one series dominates the fit"
            )
    return out


def _influence(curve, ok, shifted, A_b, fit, corr) -> dict:
    """Per-series influence on (alpha - offset)/A: the linear part of the series bootstrap.

    Regressing the replicates on their series multiplicities c gives I with
    replicate ~ point + (c - 1) @ I; a draw with fresh multiplicities then reproduces
    the bootstrap's spread and its correlation along the ladder (scaling draws curves
    this way, :func:`jamming.angoricity.draws.draw_scaled_curves`).
    """
    C = curve.boot_counts[ok].astype(float) - 1.0
    good = A_b > 0
    scaled = shifted[good] / A_b[good, None]
    point = (curve.alpha - fit.offset) / fit.A
    infl, *_ = np.linalg.lstsq(C[good], scaled - point, rcond=None)
    return {
        "P": curve.P.tolist(),
        "alpha_scaled": point.tolist(),
        "influence": (infl * corr).tolist(),
        "n_series": curve.n_series,
        "definition": "(alpha - offset)/A ~ alpha_scaled + (c - 1) @ influence, c ~ Multinomial(n, 1/n)",
    }


def _branches(P, alpha, cov, inside, fit, M, boot, A_b, n, settings, warnings) -> dict:
    """A from the 1/P decades alone; P_c from the crossover decades with that A."""
    out: dict = {}
    if not np.isfinite(fit.P_c):
        return {"note": "no crossover pressure: the branches are not defined"}
    x = P / fit.P_c
    low = inside & (x < settings.low_branch_x_max)
    cross = inside & (x >= settings.crossover_x_min) & (x <= settings.crossover_x_max)
    try:
        M_low = _branch_operator(P, cov, low)
    except ValueError as exc:
        out["low"] = {"A": None, "note": f"x < {settings.low_branch_x_max:g}: {exc}"}
        return out
    A_low = float(M_low[0] @ alpha)
    low_doc = {
        "x_max": settings.low_branch_x_max,
        "P_range": [float(P[low].min()), float(P[low].max())],
        "n_points": int(low.sum()),
        "A": A_low,
        "A_whole": fit.A,
    }
    if boot is not None:
        A_low_b = boot @ M_low[0]
        low_doc["A_err"], low_doc["A_ci"] = _err_ci(A_low, A_low_b, n)
        err, _ = _err_ci(A_low - fit.A, A_low_b - A_b, n)
        low_doc["difference_z"], low_doc["difference_p"] = _z_p(A_low - fit.A, err, n)
        if low_doc["difference_p"] is not None and low_doc["difference_p"] < WARN_P:
            warnings.append(
                f"A from the 1/P decades alone (x < {settings.low_branch_x_max:g}) is"
                f" {A_low:.4g}, the whole fit's {fit.A:.4g}: {low_doc['difference_z']:.1f}"
                f" standard errors apart (p = {low_doc['difference_p']:.2g}, t with {n - 1} dof)"
            )
    out["low"] = low_doc
    try:
        c_map = _branch_operator(P, cov, cross, A_fixed_map=M_low[0])
    except ValueError as exc:
        out["crossover"] = {"P_c": None, "note": f"x in the crossover window: {exc}"}
        return out
    c1_cross = float(c_map @ alpha)
    Pc_cross = (A_low / c1_cross) ** 2 if (A_low > 0 and c1_cross > 0) else math.nan
    cross_doc = {
        "x_range": [settings.crossover_x_min, settings.crossover_x_max],
        "P_range": [float(P[cross].min()), float(P[cross].max())],
        "n_points": int(cross.sum()),
        "A_fixed": A_low,
        "P_c": Pc_cross if np.isfinite(Pc_cross) else None,
        "P_c_whole": fit.P_c,
    }
    if boot is not None and np.isfinite(Pc_cross):
        c1_b = boot @ c_map
        A_low_b = boot @ M_low[0]
        with np.errstate(invalid="ignore", divide="ignore"):
            Pc_b = np.where((A_low_b > 0) & (c1_b > 0), (A_low_b / c1_b) ** 2, np.nan)
            whole_b = (boot @ M[0]) / (boot @ M[1])
            whole_b = np.where(whole_b > 0, whole_b**2, np.nan)
        cross_doc["P_c_err"], cross_doc["P_c_ci"] = _err_ci(Pc_cross, Pc_b, n, log=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            lr = np.log(Pc_b / whole_b)
        err, _ = _err_ci(math.log(Pc_cross / fit.P_c), lr, n)
        cross_doc["log_ratio_z"], cross_doc["log_ratio_p"] = _z_p(
            math.log(Pc_cross / fit.P_c), err, n
        )
        if cross_doc["log_ratio_p"] is not None and cross_doc["log_ratio_p"] < WARN_P:
            warnings.append(
                f"P_c from the crossover decades ({Pc_cross:.3g}, with A of the 1/P decades)"
                f" and from the whole fit ({fit.P_c:.3g}) are"
                f" {cross_doc['log_ratio_z']:.1f} standard errors apart in ln P_c"
                f" (p = {cross_doc['log_ratio_p']:.2g}, t with {n - 1} dof)"
            )
    out["crossover"] = cross_doc
    return out


def _collapse(P, cols, fit, settings, warnings) -> dict | None:
    if not np.isfinite(fit.P_c):
        return None
    pts = scaled_points(P, cols["alpha_scaled"], cols["alpha_scaled_err"], fit.P_c)
    out = collapse_stats(pts, settings.collapse_P_max, settings.collapse_thresholds)
    if not out["passes"]:
        failed = [k for k, ok in out["checks"].items() if not ok]
        warnings.append(
            f"the collapse over P <= {settings.collapse_P_max:g} fails its checks {failed}:"
            f" {out['decades']:.2f} decades, median deviation {out['median_deviation']:.3g},"
            f" 90th percentile {out['p90_deviation']:.3g}, {out['hidden']} hidden"
        )
    return out
