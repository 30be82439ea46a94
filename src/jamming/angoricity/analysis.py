"""The angoricity stage on one (d, N): curves of every estimator, their fits, diagnostics.

:func:`analyze` takes the local-pressure series of one system and returns the two
outputs of the stage: the curve table (:func:`curve_frame`, one block per estimator)
and the fit document (:func:`jamming.angoricity.refit.fit_curve` per estimator, the main
one copied to the top, :func:`ladder_diagnostics`). The fit document is built in the file
layout of ``angoricity_fit``: uncertainties are ``<name>_err`` and ``<name>_ci``
(:mod:`jamming.angoricity.refit` says how they are made);
:func:`jamming.angoricity.files.fit_constant` turns one constant back into an
:class:`jamming.estimate.Estimate`.

The inputs must be distinct series of one system: :func:`system_of` refuses a mix of
(d, N, m) and two series with the same (d, N, seed), whatever their file names.

Settings are :class:`~jamming.angoricity.settings.AngoricitySettings`, whose defaults are
the scene schema's (``angoricity.*``); this module has none of its own.

This module must not read or write files, or compute local pressures.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from jamming.angoricity.bootstrap import CurveResult, Ensemble, angoricity_curve
from jamming.angoricity.pairs import SHAPE_Z_LIMIT
from jamming.angoricity.refit import SINGLE_SERIES_NOTE, fit_curve
from jamming.angoricity.settings import AngoricitySettings

__all__ = [
    "SINGLE_SERIES_NOTE",
    "AngoricitySettings",
    "analyze",
    "curve_frame",
    "fit_curve",
    "ladder_diagnostics",
    "system_of",
]


def curve_frame(curve: CurveResult, columns: Mapping[str, np.ndarray]) -> pd.DataFrame:
    """Rows of the angoricity_curve CSV for one estimator (layout: docs/contracts.md).

    ``columns``: the fit's per-step columns (:class:`jamming.angoricity.refit.FitOutput`):
    ``alpha_err`` (of alpha - offset), ``alpha_scaled`` = (alpha - offset) / A and its
    error, ``step_value_boot_err``, ``in_fit``.
    """

    def per_step(values):
        return np.concatenate([[np.nan], values])

    diag = [p.diagnostics for p in curve.pairs]
    return pd.DataFrame(
        {
            "estimator": curve.method,
            "k": curve.ks,
            "P": curve.P,
            "alpha": curve.alpha,
            "alpha_err": columns["alpha_err"],
            "alpha_scaled": columns["alpha_scaled"],
            "alpha_scaled_err": columns["alpha_scaled_err"],
            "in_fit": columns["in_fit"],
            "n_series": curve.n_series,
            "step_value": per_step(np.array([p.value for p in curve.pairs])),
            "step_value_err": per_step(curve.step_stderr),
            "step_value_boot_err": columns["step_value_boot_err"],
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


def _series_name(s) -> str:
    return str(getattr(s, "path", None) or "a local-pressure series")


def system_of(series_list: Sequence) -> tuple[int, int, int]:
    """(d, N, m) shared by every series, from their attributes; ValueError if they mix.

    Also ValueError for two series of the same (d, N, seed): the same series given twice
    (under any names), or two runs from the same random start, which are not
    independent. The series bootstrap needs independent series.
    """
    if not series_list:
        raise ValueError("no local-pressure series given")
    systems = set()
    seen: dict[tuple[int, int, int], Any] = {}
    for s in series_list:
        try:
            systems.add((int(s.attrs["d"]), int(s.attrs["N"]), int(s.attrs["m"])))
            key = (int(s.attrs["d"]), int(s.attrs["N"]), int(s.attrs["seed"]))
        except KeyError as exc:
            raise ValueError(
                f"{_series_name(s)}: no attribute {exc.args[0]!r} (expected d, N, m, seed)"
            ) from None
        if key in seen:
            first = seen[key]
            same = _provenance(first) == _provenance(s)
            what = (
                "the same series given twice"
                if same
                else "two runs from the same random start (their provenance differs)"
            )
            raise ValueError(
                f"{_series_name(s)} and {_series_name(first)} are both d={key[0]}, N={key[1]},"
                f" seed={key[2]}: {what}; expected independent series, one per seed"
            )
        seen[key] = s
    if len(systems) != 1:
        raise ValueError(f"the inputs mix systems (d, N, m) = {sorted(systems)}; expected one")
    return systems.pop()


def _provenance(s) -> tuple:
    """What says which run made a series (without its creation time)."""
    prov = dict(s.attrs.get("provenance") or {})
    prov.pop("created_utc", None)
    return tuple(sorted((k, str(v)) for k, v in prov.items()))


def _compare_estimators(fits: Mapping[str, dict]) -> dict:
    """The fitted constants of every estimator side by side (histogram against binless)."""
    keys = ("A", "A_err", "P_c", "P_c_err", "chi2_dof", "fit_P_max")
    out = {}
    for name, fit in fits.items():
        row = {k: fit.get(k) for k in keys}
        col = fit.get("collapse") or {}
        row["collapse_median_deviation"] = col.get("median_deviation")
        row["collapse_p90_deviation"] = col.get("p90_deviation")
        out[name] = row
    return out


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
        settings = settings.replace(**overrides)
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
        out = fit_curve(curve, d, m, settings)
        for row in (out.doc.get("jackknife") or {}).get("series", []):
            row["seed"] = int(series_list[row["left_out"]].attrs["seed"])  # input order
        fits[name] = out.doc
        frames.append(curve_frame(curve, out.columns))
    if ens.dropped:
        for fit in fits.values():
            fit["note"] = (
                f"{ens.dropped} ladder steps reached by a single series were left"
                f" out. {fit['note']}"
            ).strip()
    diagnostics = ladder_diagnostics(curves)
    diagnostics["estimators_compared"] = _compare_estimators(fits)
    doc = {
        "main_estimator": settings.main_estimator,
        "d": d,
        "N": n,
        "m": m,
        "n_series": ens.n_series,
        "reference_k": int(ens.ks[ens.reference]),
        "steps_dropped": ens.dropped,
        "estimators": fits,
        "diagnostics": diagnostics,
    }
    doc.update({k: v for k, v in fits[settings.main_estimator].items()})
    return pd.concat(frames, ignore_index=True), doc
