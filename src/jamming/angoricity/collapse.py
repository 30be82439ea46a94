"""The collapse of Fig. 3 as numbers: scaled points, their deviation from the master curve.

With a fit (A, P_c, offset), x = P / P_c and y = (alpha - offset) P_c / A; the model says
y = x^-1 + x^-1/2. :func:`scaled_points` gives every step's x, y, its error and the ratio
y / (x^-1 + x^-1/2) (the residual panel of the figure); :func:`collapse_stats` the numbers
a reader checks (issue 14's "done when"): over P <= P_max, the decades spanned, the
median and 90th-percentile deviation |ratio - 1|, the points at or below zero (drawn at
the bottom edge of the figure, never dropped) and the points that cannot be drawn at all
(non-finite: "hidden"). The figure and the fit JSON use these same functions, so what is
drawn is what is reported.

This module must not fit anything or read files.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

__all__ = ["collapse_stats", "master_curve", "scaled_points"]


def master_curve(x) -> np.ndarray:
    """x^-1 + x^-1/2."""
    x = np.asarray(x, dtype=float)
    return 1.0 / x + 1.0 / np.sqrt(x)


def scaled_points(P, alpha_scaled, alpha_scaled_err, P_c: float) -> pd.DataFrame:
    """x, y = alpha_scaled P_c, y_err, ratio = y / master, ratio_err, for every step.

    ``alpha_scaled`` is (alpha - offset) / A; ``alpha_scaled_err`` its error (NaN: none).
    """
    P = np.asarray(P, dtype=float)
    a = np.asarray(alpha_scaled, dtype=float)
    e = np.asarray(alpha_scaled_err, dtype=float)
    x = P / P_c
    y = a * P_c
    y_err = e * P_c
    m = master_curve(x)
    return pd.DataFrame(
        {"P": P, "x": x, "y": y, "y_err": y_err, "ratio": y / m, "ratio_err": y_err / m}
    )


def collapse_stats(points: pd.DataFrame, P_max: float, thresholds: dict | None = None) -> dict:
    """The collapse numbers over the points with P <= ``P_max``.

    ``thresholds`` (optional): ``min_decades``, ``median_max``, ``p90_max``; with them the
    result says whether each holds (``passes``).
    """
    sel = points[points["P"] <= P_max * (1 + 1e-12)]
    finite = np.isfinite(sel["x"]) & np.isfinite(sel["y"]) & (sel["x"] > 0)
    hidden = int((~finite).sum())
    good = sel[finite]
    dev = np.abs(good["ratio"].to_numpy() - 1.0)
    err = good["ratio_err"].to_numpy()
    with np.errstate(invalid="ignore", divide="ignore"):
        z = (good["ratio"].to_numpy() - 1.0) / np.where(err > 0, err, np.nan)
    z = z[np.isfinite(z)]
    out = {
        "P_max": float(P_max),
        "n_points": int(len(sel)),
        "decades": (float(math.log10(good["P"].max() / good["P"].min())) if len(good) > 1 else 0.0),
        "x_range": [float(good["x"].min()), float(good["x"].max())] if len(good) else None,
        "median_deviation": float(np.median(dev)) if dev.size else None,
        "p90_deviation": float(np.percentile(dev, 90)) if dev.size else None,
        "max_deviation": float(dev.max()) if dev.size else None,
        "median_abs_z": float(np.median(np.abs(z))) if z.size else None,
        "n_nonpositive": int((good["y"] <= 0).sum()),
        "hidden": hidden,
    }
    if thresholds:
        checks = {
            "decades": out["decades"] >= thresholds["min_decades"],
            "median_deviation": (
                out["median_deviation"] is not None
                and out["median_deviation"] <= thresholds["median_max"]
            ),
            "p90_deviation": (
                out["p90_deviation"] is not None and out["p90_deviation"] <= thresholds["p90_max"]
            ),
            "hidden": hidden == 0,
        }
        out["thresholds"] = dict(thresholds)
        out["checks"] = checks
        out["passes"] = bool(all(checks.values()))
    return out
