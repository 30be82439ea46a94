"""The paper's constants of one setting of one (d, N), refitted as the scene's stages fit them.

:func:`refit_system` runs the angoricity stage's :func:`jamming.angoricity.analyze` on
the kept local-pressure series (the main estimator only: the others do not enter the
constants) and the scaling stage's :func:`jamming.scaling.system.fit_system` on the kept
ladders and force volumes with that curve and fit. The errors are those stages' own:
bootstrap over whole series (A, P_c from the angoricity bootstrap; B, gamma, C, h_f,
delta z_c from the scaling bootstrap).

A constant that cannot be fitted for a setting (e.g. neighbouring steps of a coarse
ladder whose local pressures no longer overlap, or too few force volumes for the V_f
fit) is recorded as NaN with the reason in its ``<name>_status``, never an exception:
the other constants of that setting still count.

:func:`shifts` compares a setting's constants with the full setting's: the shift
value - full value, in units of the full setting's error, and whether it is inside
that error bar.

This module must not read or write files.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from jamming.thinning.thin import ThinnedSystem

__all__ = ["CONSTANTS", "refit_system", "shifts"]

#: The constants of the paper, as the summary table names them.
CONSTANTS = ("B", "gamma", "C", "P_c", "A", "h_f", "dz_c")
ANGORICITY = ("P_c", "A")


def _angoricity(ts: ThinnedSystem, settings, seed: int):
    """(curve P, alpha, alpha_err of the main estimator, fit document) or (None, reason)."""
    from jamming.angoricity import analyze

    try:
        frame, doc = analyze(ts.localpressure, settings, seed=seed)
    except ValueError as exc:  # OverlapError is a ValueError: steps too far apart
        return None, f"angoricity not fitted: {' '.join(str(exc).split())}"
    rows = frame[frame["estimator"] == settings.main_estimator].sort_values("P")
    curve = rows[["P", "alpha", "alpha_err"]].reset_index(drop=True)
    if doc.get("A") is None or doc.get("P_c") is None:
        return (curve, doc), f"angoricity fit failed: {doc.get('note') or 'no fit'}"
    return (curve, doc), ""


def refit_system(
    ts: ThinnedSystem, fit_options, angoricity_settings, seed: int = 0
) -> dict[str, Any]:
    """One row: d, N, n_series, every constant, ``<c>_err`` and ``<c>_status``.

    ``fit_options``: :class:`jamming.scaling.FitOptions`; ``angoricity_settings``:
    :class:`jamming.angoricity.AngoricitySettings` (its main estimator is fitted).
    """
    import dataclasses

    from jamming.scaling.system import fit_system

    settings = angoricity_settings.replace(estimators=[angoricity_settings.main_estimator])
    sd = ts.data
    row: dict[str, Any] = {"d": sd.d, "N": sd.N, "n_series": len(ts.seeds)}
    ang, ang_note = _angoricity(ts, settings, seed)
    if ang is not None:
        curve, doc = ang
        sd = dataclasses.replace(sd, curve=curve, angoricity_fit=doc)
    status = dict.fromkeys(CONSTANTS, "")
    try:
        summary, _ = fit_system(sd, fit_options)
    except ValueError as exc:
        summary = {}
        status = dict.fromkeys(CONSTANTS, f"not fitted: {' '.join(str(exc).split())}")
    for name in CONSTANTS:
        value = float(summary.get(name, math.nan))
        err = float(summary.get(f"{name}_err", math.nan))
        if not status[name]:
            if ang_note and name in (*ANGORICITY, "h_f", "dz_c"):
                status[name] = ang_note
            elif not np.isfinite(value):
                status[name] = f"not fitted: {summary.get('notes') or 'no value'}"
            elif not np.isfinite(err):
                status[name] = "no error bar"
            else:
                status[name] = "ok"
        row[name], row[f"{name}_err"], row[f"{name}_status"] = value, err, status[name]
    return row


def shifts(row: Mapping[str, Any], full: Mapping[str, Any]) -> dict[str, float]:
    """``<c>_shift`` = value - full value, ``<c>_shift_over_err`` = |shift| / full error,
    ``<c>_err_ratio`` = error / full error, ``<c>_within`` (|shift| <= full error; NaN
    where either is missing)."""
    out: dict[str, float] = {}
    for name in CONSTANTS:
        value, ref, ref_err = (float(x) for x in (row[name], full[name], full[f"{name}_err"]))
        shift = value - ref
        known = np.isfinite(shift) and np.isfinite(ref_err) and ref_err > 0
        out[f"{name}_shift"] = shift
        out[f"{name}_shift_over_err"] = abs(shift) / ref_err if known else math.nan
        out[f"{name}_err_ratio"] = float(row[f"{name}_err"]) / ref_err if known else math.nan
        out[f"{name}_within"] = float(abs(shift) <= ref_err) if known else math.nan
    return out
