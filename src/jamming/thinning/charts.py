"""The work-precision charts of the whole workflow: one per constant.

Each chart has two panels against the setting's cost (core-hours by the cost model, or
as the finished files recorded them): the
constant's bootstrap error over the full setting's, and |shift| from the full value over
the full setting's error, both the largest over the scene's (d, N) (the worst system
decides whether a setting is good enough). One curve per knob, through the full setting
(error 1, shift 0); the dotted line at 1 is the full setting's error bar. A setting where
the constant could not be fitted in some (d, N) is drawn as an open marker at the top of
its panel.

This module must not read results files or fit anything; it draws a table made by
:func:`jamming.thinning.table.work_precision` and saves through
:func:`jamming.figures.style.save`.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from jamming.thinning.refit import CONSTANTS
from jamming.thinning.settings import KNOBS

__all__ = ["COSTS", "LABELS", "chart_stem", "draw_all", "draw_constant"]

#: Axis names of the constants, in the paper's symbols.
LABELS = {
    "B": "B",
    "gamma": r"$\gamma$",
    "C": "C",
    "P_c": r"$P_c$",
    "A": "A",
    "h_f": r"$h_f$",
    "dz_c": r"$\delta z_c$",
}
KNOB_STYLE = {
    "stride": ("#1f77b4", "o", "steps per decade / s"),
    "seeds": ("#d62728", "s", "seeds"),
    "clusters": ("#2ca02c", "^", "clusters per step"),
    "fv_runs": ("#7b3fa0", "D", "force-volume runs"),
    "fv_per_delta_z": ("#e6a700", "v", "force volumes per $\\Delta Z$"),
}


def chart_stem(name: str) -> str:
    """File stem of the chart of one constant (``thinning_<name>``)."""
    return f"thinning_{name}"


def _worst(rows: pd.DataFrame, column: str) -> tuple[float, bool]:
    """(largest value over the systems, whether every system has one)."""
    values = rows[column].to_numpy(dtype=float)
    finite = np.isfinite(values)
    return (float(values[finite].max()) if finite.any() else np.nan), bool(finite.all())


#: The cost columns a chart can use as its x axis, and their axis labels.
COSTS = {
    "core_hours": "core-hours (cost model)",
    "core_hours_measured": "core-hours recorded (packings, rigidity, force volume)",
}


def draw_constant(table: pd.DataFrame, name: str, cost: str = "core_hours"):
    """The figure of one constant (two panels) against ``cost`` (a column of
    :data:`COSTS`); returns the matplotlib figure."""
    if cost not in COSTS:
        raise ValueError(f"cost={cost!r}: expected one of {sorted(COSTS)}")
    from jamming.figures import style

    style.apply()
    fig = style.figure(style.PAGE, 2.6)
    axes = fig.subplots(1, 2)
    mine = table[table["constant"] == name]
    full = mine[mine["knob"] == "full"]
    full_cost = float(full[cost].iloc[0])
    tops = [1.0, 1.0]
    points = {}
    for knob in [k for k in KNOBS if k != "full"]:
        rows = mine[mine["knob"] == knob]
        if rows.empty:
            continue
        pts = [(full_cost, 1.0, 0.0, True)]
        for _, group in rows.groupby("setting"):
            err, ok_err = _worst(group, "err_ratio")
            shift, ok_shift = _worst(group, "shift_over_err")
            pts.append((float(group[cost].iloc[0]), err, shift, ok_err and ok_shift))
        pts.sort()
        points[knob] = pts
        for i, col in enumerate((1, 2)):
            vals = [p[col] for p in pts if np.isfinite(p[col])]
            tops[i] = max(tops[i], *vals) if vals else tops[i]
    for knob, pts in points.items():
        colour, mark, label = KNOB_STYLE[knob]
        for i, (ax, col) in enumerate(zip(axes, (1, 2))):
            x = np.array([p[0] for p in pts])
            y = np.array([p[col] for p in pts])
            ok = np.array([p[3] for p in pts]) & np.isfinite(y)
            ax.plot(x[ok], y[ok], marker=mark, color=colour, label=label if i == 0 else None)
            bad = ~ok
            if bad.any():
                ax.plot(x[bad], np.full(bad.sum(), tops[i] * 1.15), ls="none", marker=mark,
                        mfc="none", color=colour)  # fmt: skip
    for ax, what in zip(axes, ("error / full error", "|shift| / full error")):
        ax.axhline(1.0, color="k", ls=":", lw=0.8)
        ax.set_xscale("log")
        ax.set_xlabel(COSTS[cost])
        ax.set_ylabel(f"{LABELS.get(name, name)}: {what}")
    axes[0].set_yscale("log")
    axes[0].legend(loc="best", frameon=False)
    fig.suptitle(
        f"{LABELS.get(name, name)}: worst (d, N); open markers: not fitted in some (d, N)",
        fontsize=7,
    )
    return fig


def draw_all(
    table: pd.DataFrame,
    out_dir: str | Path,
    formats: Iterable[str] = ("pdf", "png"),
    record=None,
    cost: str = "core_hours",
) -> list[Path]:
    """Every constant's chart as ``out_dir/thinning_<name>.<fmt>``; returns the paths."""
    from jamming.figures import style

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in CONSTANTS:
        fig = draw_constant(table, name, cost)
        paths += style.save(fig, out_dir / chart_stem(name), formats, record)
    return paths
