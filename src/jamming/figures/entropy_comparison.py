"""Entropy from the force volume against entropy from the angoricity, per (d, N).

Both minus ln P (common to both, so the comparison is visible): the line is
S_ang(P) + c - ln P, the integral of the scaled measured angoricity; filled points are
S_fv - ln P = ln V_f - Delta Z ln h_f with the fitted h_f_entropy (mean over series per
ladder step); open points use h_f from P_c instead (each with its own constant c).
Definitions: docs/science.md section 6 and ``jamming.scaling``.

Reads ``entropy_comparison.csv`` and ``summary.csv`` of the scaling stage; fits nothing.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from jamming.figures import style


def _zoom_to_force_volumes(ax, ang: pd.DataFrame, points: pd.DataFrame) -> None:
    """Limit the axes to the pressures where V_f is known: the comparison lives there.

    Beyond them the angoricity integral's bootstrap band grows by orders of magnitude
    and would flatten the part of the curve that can be compared.
    """
    if points.empty:
        return
    lo, hi = points["P"].min() / 1.5, points["P"].max() * 1.5
    ax.set_xlim(lo, hi)
    inside = ang[(ang["P"] >= lo) & (ang["P"] <= hi)]
    values = np.concatenate(
        [inside["S_minus_lnP"].to_numpy(float), points["S_minus_lnP"].to_numpy(float)]
    )
    errors = np.concatenate(
        [
            np.nan_to_num(inside["S_err"].to_numpy(float)),
            np.nan_to_num(points["S_err"].to_numpy(float)),
        ]
    )
    finite = np.isfinite(values)
    if finite.any():
        low = np.min(values[finite] - errors[finite])
        high = np.max(values[finite] + errors[finite])
        pad = 0.1 * max(high - low, 1e-3)
        ax.set_ylim(low - pad, high + pad)


def plot_entropy(curves: pd.DataFrame, summary: pd.DataFrame):
    systems = sorted({(int(d), int(n)) for d, n in zip(curves["d"], curves["N"])})
    if not systems:
        raise ValueError(
            "no entropy curves to plot (the scaling stage found no angoricity/force-volume overlap)"
        )
    ncol = min(2, len(systems))
    nrow = math.ceil(len(systems) / ncol)
    fig = style.figure(style.COLUMN if ncol == 1 else style.PAGE * 0.75, 1.9 * nrow + 0.2)
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    for ax, (d, N) in zip(axes, systems):
        mine = curves[(curves["d"] == d) & (curves["N"] == N)]
        row = summary[(summary["d"] == d) & (summary["N"] == N)]
        c = style.color(d)
        ang = mine[mine["source"] == "angoricity"].sort_values("P")
        ax.plot(ang["P"], ang["S_minus_lnP"], color="black", lw=0.9, label=r"$\int \alpha/A\,dP$")
        err = np.nan_to_num(ang["S_err"].to_numpy(dtype=float))
        ax.fill_between(
            ang["P"], ang["S_minus_lnP"] - err, ang["S_minus_lnP"] + err, color="0.8", lw=0
        )
        hfe = float(row["h_f_entropy"].iloc[0]) if not row.empty else math.nan
        hfp = float(row["h_f"].iloc[0]) if not row.empty else math.nan
        for source, face, label in (
            ("force_volume", c, rf"$V_f$, $h_f={hfe:.3g}$ (fit)"),
            ("force_volume_pc", "none", rf"$V_f$, $h_f={hfp:.3g}$ ($P_c$)"),
        ):
            pts = mine[mine["source"] == source]
            if pts.empty:
                continue
            ax.errorbar(
                pts["P"],
                pts["S_minus_lnP"],
                yerr=np.nan_to_num(pts["S_err"].to_numpy(dtype=float)),
                ls="",
                marker=style.marker(N),
                ms=3,
                color=c,
                mfc=face,
                mew=0.6,
                elinewidth=0.5,
                label=label,
            )
        ax.set_xscale("log")
        _zoom_to_force_volumes(ax, ang, mine[mine["source"] != "angoricity"])
        ax.set_title(f"$d={d}$, $N={N}$", loc="left")
        ax.set_xlabel("$P$")
        ax.set_ylabel(r"$S - \ln P$")
        ax.legend(frameon=False, loc="best", fontsize="small")
    for ax in axes[len(systems) :]:
        ax.set_visible(False)
    return fig


#: The ``jamming figure`` options this figure reads (files) and takes (settings).
INPUTS = ("entropy", "summary")
SETTINGS = ()


def make(entropy, summary, out_stem, formats=("pdf", "png")):
    from jamming.scaling import load_entropy_curves, load_summary

    fig = plot_entropy(load_entropy_curves(entropy).table, load_summary(summary).table)
    return style.save(fig, out_stem, formats)
