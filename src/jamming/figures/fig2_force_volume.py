"""Figure 2: V_f against Delta Z for the scene's main (d, N), with the fit C gamma^(Delta Z).

The distribution of log10 V_f over series at each Delta Z as a violin (colour of d), its
median as a white circle, the fitted line from the summary table; insets gamma(N, d)
(bottom left) and C(N, d) (top right) from the summary table.

Reads the force-volume series of the main system and ``summary.csv``; fits nothing.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from jamming.figures import style
from jamming.figures.insets import inset_vs_n

LOG10E = 1.0 / math.log(10.0)


def plot_force_volume(fv: pd.DataFrame, d: int, N: int, summary: pd.DataFrame):
    """fv: columns delta_z, log_V_f (all series of (d, N)); summary: the summary table."""
    fig = style.figure(style.COLUMN, 2.7)
    ax = fig.add_subplot(111)
    fv = fv[np.isfinite(fv["log_V_f"].to_numpy(dtype=float))]
    if fv.empty:  # every series ended above the force-volume range (the summary's notes)
        ax.text(0.5, 0.5, "no force volumes", transform=ax.transAxes, ha="center")
    groups = sorted(fv.groupby("delta_z"), key=lambda g: g[0])
    dz = np.array([g[0] for g in groups], dtype=float)
    values = [g[1]["log_V_f"].to_numpy() * LOG10E for g in groups]
    spread = [v for v in values if v.size > 1 and np.ptp(v) > 0]
    spread_dz = [x for x, v in zip(dz, values) if v.size > 1 and np.ptp(v) > 0]
    if spread:
        parts = ax.violinplot(spread, positions=spread_dz, widths=0.8, showextrema=False)
        for body in parts["bodies"]:
            body.set_facecolor(style.color(d))
            body.set_edgecolor("none")
            body.set_alpha(0.75)
    for x, v in zip(dz, values):
        if v.size <= 1 or np.ptp(v) == 0:
            ax.scatter([x] * v.size, v, s=6, color=style.color(d), zorder=2)
    med = np.array([np.median(v) for v in values])
    ax.scatter(
        dz, med, s=12, facecolor="white", edgecolor="black", lw=0.5, zorder=3, label="median"
    )
    row = summary[(summary["d"] == d) & (summary["N"] == N)]
    if not row.empty and np.isfinite(row["gamma"].iloc[0]):
        g, c = float(row["gamma"].iloc[0]), float(row["C"].iloc[0])
        x = np.linspace(0, dz.max() if dz.size else 1, 100)
        ax.plot(
            x,
            (math.log(c) + x * math.log(g)) * LOG10E,
            color="black",
            lw=0.9,
            zorder=2,
            label=rf"$C\gamma^{{\Delta Z}}$, $\gamma={g:.3g}$, $C={c:.2g}$",
        )
    ax.set_xlabel(r"$\Delta Z$")
    ax.set_ylabel(r"$\log_{10} V_f$")
    ax.set_title(f"$d={d}$, $N={N}$", loc="left")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="lower left", bbox_to_anchor=(0.0, 0.0), frameon=False)
    if len(summary) > 0:
        ins = ax.inset_axes([0.13, 0.3, 0.3, 0.27])
        inset_vs_n(ins, summary, "gamma", "gamma_err", r"$\gamma$", log=True)
        ins2 = ax.inset_axes([0.66, 0.66, 0.3, 0.27])
        inset_vs_n(ins2, summary, "C", "C_err", "$C$", log=False)
    return fig


#: The ``jamming figure`` options this figure reads (files) and takes (settings).
INPUTS = ("forcevolume", "summary")
SETTINGS = ("d", "N")


def make(
    forcevolume: Iterable[str | Path], summary, d: int, N: int, out_stem, formats=("pdf", "png")
):
    """Read the main system's force volumes and the summary table; draw and save.

    Series of other systems among ``forcevolume`` (by the d, N their files record) are
    left out.
    """
    from jamming.scaling import load_summary, read_forcevolume

    frames, found = [], 0
    for path in forcevolume:
        series = read_forcevolume(path)
        if (series.d, series.N) == (d, N):
            found += 1
            frames.append(series.table.astype({"delta_z": float, "log_V_f": float}))
    if not found:
        raise ValueError(f"no force-volume series of the main system d={d}, N={N} among the inputs")
    # an empty series (no step in the force-volume range) adds nothing
    frames = [f for f in frames if len(f)] or frames[:1]
    fig = plot_force_volume(pd.concat(frames, ignore_index=True), d, N, load_summary(summary).table)
    return style.save(fig, out_stem, formats)
