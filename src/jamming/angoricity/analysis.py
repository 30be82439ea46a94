"""The angoricity stage on one (d, N): curves of every estimator, their fits, diagnostics.

:func:`analyze` takes the local-pressure series of one system and returns the two
outputs of the stage: the curve table (:func:`curve_frame`, one block per estimator)
and the fit document (:func:`fit_curve` per estimator, the main one copied to the top,
:func:`ladder_diagnostics`). The fit document is built in the file layout of
``angoricity_fit``: uncertainties are ``<name>_err`` (bootstrap SDs over whole series)
and ``<name>_ci`` (95 % percentile intervals); :func:`jamming.angoricity.files.fit_constant`
turns one constant back into an :class:`jamming.estimate.Estimate`.

Settings are :class:`AngoricitySettings`, whose defaults are the scene schema's
(``angoricity.*``); this module has none of its own.

This module must not read or write files, or compute local pressures.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import pandas as pd

from jamming.angoricity.bootstrap import CurveResult, Ensemble, angoricity_curve
from jamming.angoricity.chain import fit_angoricity
from jamming.angoricity.pairs import METHODS, SHAPE_Z_LIMIT
from jamming.config import section_defaults

__all__ = [
    "SINGLE_SERIES_NOTE",
    "AngoricitySettings",
    "analyze",
    "curve_frame",
    "fit_curve",
    "ladder_diagnostics",
    "system_of",
]


@dataclass(frozen=True)
class AngoricitySettings:
    """The ``angoricity`` section of a scene; :meth:`from_config` fills in the schema's defaults."""

    estimators: tuple[str, ...]
    main_estimator: str
    histogram_bins: int
    fit_P_min: float | None
    fit_P_max: float | None
    n_bootstrap: int
    bridge_gaps: bool

    def __post_init__(self):
        object.__setattr__(self, "estimators", tuple(self.estimators))
        for name in self.estimators:
            if name not in METHODS:
                raise ValueError(f"estimator {name!r}: expected one of {METHODS}")
        if self.main_estimator not in self.estimators:
            raise ValueError(
                f"main estimator {self.main_estimator!r} is not among the"
                f" estimators {list(self.estimators)}"
            )
        if self.histogram_bins < 3:
            raise ValueError(f"histogram_bins={self.histogram_bins}: expected at least 3")
        if self.n_bootstrap < 0:
            raise ValueError(f"n_bootstrap={self.n_bootstrap}: expected >= 0")

    @classmethod
    def from_config(
        cls, section: Mapping[str, Any] | None = None, **overrides: Any
    ) -> AngoricitySettings:
        """Settings from a config section (or none) and overrides, the rest from the schema."""
        values = {**section_defaults("angoricity"), **(section or {}), **overrides}
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(
                f"unknown angoricity settings {unknown}: expected some of {sorted(known)}"
            )
        return cls(**values)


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


def fit_curve(
    curve: CurveResult, d: int, m: int, P_min: float | None = None, P_max: float | None = None
) -> dict:
    """Fit A, P_c, offset; errors and intervals from refitting every bootstrap replicate.

    Returns one estimator's fit in the ``angoricity_fit`` file layout (docs/contracts.md):
    ``A_err``, ``P_c_err``, ``A_over_dm_err`` are bootstrap SDs over whole series, the
    ``*_ci`` 95 % percentile intervals; all None (with ``note``) for a single series.
    ``P_min``/``P_max`` None: the whole ladder.
    """
    try:
        fit = fit_angoricity(curve.P, curve.alpha, curve.step_stderr, P_min, P_max)
    except ValueError as exc:
        # The curve stands without a fit (a too-short ladder inside the range): say so.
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
        )
        return {
            **{k: None for k in keys},
            "fit_P_min": P_min,
            "fit_P_max": P_max,
            "n_points": 0,
            "n_series": curve.n_series,
            "n_bootstrap": 0,
            "n_bootstrap_failed": 0,
            "note": f"no fit: {exc}",
        }
    out = {
        "A": fit.A,
        "c1": fit.c1,
        "P_c": fit.P_c if np.isfinite(fit.P_c) else None,
        "offset": fit.offset,
        "A_over_dm": fit.A / (d * m),
        "fit_P_min": fit.P_min,
        "fit_P_max": fit.P_max,
        "n_points": fit.n_points,
        "chi2_dof": fit.chi2_dof if np.isfinite(fit.chi2_dof) else None,
        "n_series": curve.n_series,
        "weights": "1/step_value_err^2 (iid) of each difference",
        "A_err": None,
        "A_ci": None,
        "P_c_err": None,
        "P_c_ci": None,
        "A_over_dm_err": None,
        "A_over_dm_ci": None,
        "n_bootstrap": 0,
        "n_bootstrap_failed": 0,
        "note": "",
    }
    if not np.isfinite(fit.P_c):
        out["note"] = "c1 = A/sqrt(P_c) <= 0 in the fit range: no crossover pressure. "
    out["n_bridged"] = len(curve.bridged)
    if curve.bridged:
        out["note"] += (
            f"{len(curve.bridged)} of {len(curve.pairs)} differences had no overlap"
            " and were bridged by the variance estimator (step_method in the curve). "
        )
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
        out["note"] += (
            f"{Pc_b.size - int(np.isfinite(Pc_b).sum())} bootstrap replicates had"
            " no crossover (c1 <= 0) and are left out of P_c_err. "
        )
    if failed:
        out["note"] += f"{failed} bootstrap replicates failed (a difference had no overlap). "
    out["note"] = out["note"].strip()
    return out


def curve_frame(curve: CurveResult) -> pd.DataFrame:
    """Rows of the angoricity_curve CSV for one estimator (layout: docs/contracts.md)."""
    n = curve.P.size
    nan = np.full(n, np.nan)

    def per_step(values):
        return np.concatenate([[np.nan], values])

    diag = [p.diagnostics for p in curve.pairs]
    return pd.DataFrame(
        {
            "estimator": curve.method,
            "k": curve.ks,
            "P": curve.P,
            "alpha": curve.alpha,
            "alpha_err": curve.alpha_stderr if curve.boot_alpha is not None else nan,
            "n_series": curve.n_series,
            "step_value": per_step(np.array([p.value for p in curve.pairs])),
            "step_value_err": per_step(curve.step_stderr),
            "step_n_series": per_step(curve.n_series_pair.astype(float)),
            "step_method": [""] + [p.method for p in curve.pairs],
            "separation": per_step(np.array([g.separation for g in diag])),
            "k_eff": per_step(np.array([g.k_eff_j for g in diag])),
            "shape_z": per_step(np.array([g.shape_z for g in diag])),
        }
    )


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


def system_of(series_list: Sequence) -> tuple[int, int, int]:
    """(d, N, m) shared by every series, from their attributes; ValueError if they mix."""
    if not series_list:
        raise ValueError("no local-pressure series given")
    systems = set()
    for s in series_list:
        try:
            systems.add((int(s.attrs["d"]), int(s.attrs["N"]), int(s.attrs["m"])))
        except KeyError as exc:
            where = getattr(s, "path", None) or "a local-pressure series"
            raise ValueError(f"{where}: no attribute {exc.args[0]!r} (expected d, N, m)") from None
    if len(systems) != 1:
        raise ValueError(f"the inputs mix systems (d, N, m) = {sorted(systems)}; expected one")
    return systems.pop()


def analyze(
    series_list: Sequence,
    settings: AngoricitySettings | Mapping[str, Any] | None = None,
    *,
    seed: int = 0,
    **overrides: Any,
) -> tuple[pd.DataFrame, dict]:
    """Curves of every estimator and their fits: the two outputs of the angoricity rule.

    ``series_list``: local-pressure series of one system (``.table`` with k, P;
    ``.samples(k)``; ``.attrs`` with d, N, m). ``settings``: an
    :class:`AngoricitySettings` or a config section; ``overrides`` (schema key names,
    e.g. ``n_bootstrap=40``) go on top, the schema's defaults fill the rest. ``seed``
    seeds the bootstrap draws. Returns (curve table, fit document).
    """
    if not isinstance(settings, AngoricitySettings):
        settings = AngoricitySettings.from_config(settings, **overrides)
    elif overrides:
        settings = AngoricitySettings.from_config(
            {f.name: getattr(settings, f.name) for f in fields(settings)}, **overrides
        )
    d, n, m = system_of(series_list)
    ens = Ensemble.from_series(series_list)
    curves, fits, frames = {}, {}, []
    for name in settings.estimators:
        options = {"bins": settings.histogram_bins} if name == "histogram" else {}
        # The same seed replicates for every estimator, so their spreads compare directly.
        curve = angoricity_curve(
            ens,
            name,
            settings.n_bootstrap,
            np.random.default_rng(seed),
            bridge_gaps=settings.bridge_gaps,
            **options,
        )
        curves[name] = curve
        fits[name] = fit_curve(curve, d, m, settings.fit_P_min, settings.fit_P_max)
        frames.append(curve_frame(curve))
    if ens.dropped:
        for fit in fits.values():
            fit["note"] = (
                f"{ens.dropped} ladder steps reached by a single series were left"
                f" out. {fit['note']}"
            ).strip()
    doc = {
        "main_estimator": settings.main_estimator,
        "d": d,
        "N": n,
        "m": m,
        "n_series": ens.n_series,
        "reference_k": int(ens.ks[ens.reference]),
        "steps_dropped": ens.dropped,
        "estimators": fits,
        "diagnostics": ladder_diagnostics(curves),
    }
    doc.update({k: v for k, v in fits[settings.main_estimator].items()})
    return pd.concat(frames, ignore_index=True), doc
