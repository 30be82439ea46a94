"""Delta Z / N against sqrt(P) for every (d, N): the collapse that gives B(d).

Every ladder step of every series (rigidity stage); filled inside the fit range
P N^2 >= min_pn2, P <= max_P of the scaling stage, open outside it; lines B(d) sqrt(P)
with B(d) pooled over N (summary column ``B_d``).

Reads the rigidity series, ``summary.csv`` and the scaling diagnostics; fits nothing.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from jamming.figures import style
from jamming.scaling.fits import in_B_fit_range


def plot_collapse(
    ladders: pd.DataFrame, summary: pd.DataFrame, min_pn2: float, max_P: float = math.inf
):
    """ladders: columns d, N, P, delta_z (all series); fit range P N^2 >= min_pn2, P <= max_P."""
    fig = style.figure(style.COLUMN, 2.6)
    ax = fig.add_subplot(111)
    ladders = ladders[ladders["delta_z"] > 0]
    for (d, N), rows in ladders.groupby(["d", "N"]):
        x = np.sqrt(rows["P"].to_numpy())
        y = rows["delta_z"].to_numpy() / N
        inside = in_B_fit_range(rows["P"].to_numpy(), N, min_pn2, max_P)
        c, m = style.color(d), style.marker(N)
        ax.scatter(x[inside], y[inside], s=5, marker=m, color=c, lw=0, alpha=0.8, zorder=2)
        ax.scatter(
            x[~inside],
            y[~inside],
            s=5,
            marker=m,
            facecolor="none",
            edgecolor=c,
            lw=0.4,
            alpha=0.8,
            zorder=2,
        )
    if not ladders.empty:
        xs = np.sqrt(np.logspace(np.log10(ladders["P"].min()), np.log10(ladders["P"].max()), 50))
        for d, rows in summary.groupby("d"):
            b, be = float(rows["B_d"].iloc[0]), float(rows["B_d_err"].iloc[0])
            label = rf"$d={d}$: $B={b:.3g}$" + (rf"$\pm{be:.2g}$" if np.isfinite(be) else "")
            ax.plot(xs, b * xs, color=style.color(d), lw=0.9, zorder=3, label=label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$\sqrt{P}$")
    ax.set_ylabel(r"$\Delta Z / N$")
    handles, _ = ax.get_legend_handles_labels()
    n_handles = [
        h
        for h in style.legend_handles(zip(summary["d"], summary["N"]))
        if h.get_label().startswith("$N")
    ]
    ax.legend(handles=handles + n_handles, frameon=False, loc="upper left", ncol=2)
    upper = rf", $P \leq {max_P:g}$" if math.isfinite(max_P) else ""
    ax.set_title(rf"fit range $PN^2 \geq {min_pn2:g}${upper} (filled)", loc="right", fontsize=6.5)
    return fig


#: The ``jamming figure`` options this figure reads (files) and takes (settings).
INPUTS = ("rigidity", "summary", "fits")
SETTINGS = ()


def make(rigidity: Iterable[str | Path], summary, fits, out_stem, formats=("pdf", "png")):
    """Read the rigidity series (d, N, seed from their attributes), the summary and the fit range."""
    from jamming.scaling import load_fits, load_summary, read_ladder

    frames = []
    for path in rigidity:
        series = read_ladder(path)
        frames.append(series.table.assign(d=series.d, N=series.N, series=series.seed))
    if not frames:
        raise ValueError("no rigidity series given")
    options = load_fits(fits).record["options"]
    min_pn2 = float(options["min_pn2"])
    max_P = float(options.get("max_P", math.inf))  # absent in files from before the bound
    fig = plot_collapse(
        pd.concat(frames, ignore_index=True), load_summary(summary).table, min_pn2, max_P
    )
    return style.save(fig, out_stem, formats)
