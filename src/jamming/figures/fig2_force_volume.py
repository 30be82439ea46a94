"""Figure 2: V_f against Delta Z for the scene's main (d, N), with the fit C gamma^(Delta Z).

The distribution of log10 V_f over series at each Delta Z as a violin (colour of d), its
median as a white circle, the fitted line from the summary table; insets gamma(N, d)
(bottom left) and C(N, d) (top right) from the summary table.

Reads the force-volume series of the main system and ``summary.csv``; fits nothing.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Iterable

import numpy as np
import pandas as pd

from jamming.figures import style

LOG10E = 1.0 / math.log(10.0)


def _inset_vs_n(ax, summary: pd.DataFrame, col: str, err: str, label: str, log: bool):
    """One quantity of the summary table against N, colour by d, marker by N."""
    for d, rows in summary.groupby("d"):
        rows = rows.sort_values("N")
        ax.plot(rows["N"], rows[col], color=style.color(d), lw=0.6, zorder=1)
        for _, r in rows.iterrows():
            e = r[err] if np.isfinite(r[err]) else 0.0
            ax.errorbar(r["N"], r[col], yerr=e, color=style.color(d), marker=style.marker(r["N"]),
                        ms=3, lw=0.6, ls="", zorder=2)
    style.n_axis(ax, summary["N"], fontsize=5.5)
    style.padded_limits(ax, list(summary[col]), log)
    ax.set_xlabel("$N$", fontsize=6, labelpad=0)
    ax.set_ylabel(label, fontsize=6, labelpad=1)
    ax.tick_params(labelsize=5.5, pad=1)


def plot_force_volume(fv: pd.DataFrame, d: int, N: int, summary: pd.DataFrame):
    """fv: columns delta_z, log_V_f (all series of (d, N)); summary: the summary table."""
    fig = style.figure(style.COLUMN, 2.7)
    ax = fig.add_subplot(111)
    fv = fv[np.isfinite(fv["log_V_f"])]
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
    ax.scatter(dz, med, s=12, facecolor="white", edgecolor="black", lw=0.5, zorder=3, label="median")
    row = summary[(summary["d"] == d) & (summary["N"] == N)]
    if not row.empty and np.isfinite(row["gamma"].iloc[0]):
        g, c = float(row["gamma"].iloc[0]), float(row["C"].iloc[0])
        x = np.linspace(0, dz.max() if dz.size else 1, 100)
        ax.plot(x, (math.log(c) + x * math.log(g)) * LOG10E, color="black", lw=0.9, zorder=2,
                label=rf"$C\gamma^{{\Delta Z}}$, $\gamma={g:.3g}$, $C={c:.2g}$")
    ax.set_xlabel(r"$\Delta Z$")
    ax.set_ylabel(r"$\log_{10} V_f$")
    ax.set_title(f"$d={d}$, $N={N}$", loc="left")
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 0.0), frameon=False)
    if len(summary) > 0:
        ins = ax.inset_axes([0.13, 0.3, 0.3, 0.27])
        _inset_vs_n(ins, summary, "gamma", "gamma_err", r"$\gamma$", log=True)
        ins2 = ax.inset_axes([0.66, 0.66, 0.3, 0.27])
        _inset_vs_n(ins2, summary, "C", "C_err", "$C$", log=False)
    return fig


def make(forcevolume_paths: Iterable[str | Path], summary_path, d: int, N: int, out_stem, formats=("pdf", "png")):
    """Read the main system's force volumes and the summary table; draw and save."""
    from jamming.scaling import load_summary, parse_system_path, read_forcevolume

    frames = []
    for path in forcevolume_paths:
        pd_, pn, _ = parse_system_path(path)
        if (pd_, pn) == (d, N):
            frames.append(read_forcevolume(path))
    if not frames:
        raise ValueError(f"no force-volume series of the main system d={d}, N={N} among the inputs")
    fig = plot_force_volume(pd.concat(frames, ignore_index=True), d, N, load_summary(summary_path))
    return style.save(fig, out_stem, formats)
