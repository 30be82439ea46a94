"""Figure 4: delta z_c(N, d) (upper) and h_f(N, d) (lower), from the summary table.

Filled symbols: h_f from P_c (the paper's route); open symbols: h_f from matching the
force-volume entropy to the integrated angoricity (``h_f_entropy``).

Reads ``summary.csv``; fits nothing.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from jamming.figures import style


def _series(ax, summary, col, err, open_=False, offset=1.0):
    for d, rows in summary.groupby("d"):
        rows = rows.sort_values("N")
        ok = np.isfinite(rows[col])
        if not ok.any():
            continue
        c = style.color(d)
        ax.plot(
            rows["N"][ok] * offset,
            rows[col][ok],
            color=c,
            lw=0.6,
            ls=":" if open_ else "-",
            zorder=1,
        )
        for _, r in rows[ok].iterrows():
            e = r[err] if np.isfinite(r[err]) else 0.0
            ax.errorbar(
                r["N"] * offset,
                r[col],
                yerr=e,
                ls="",
                marker=style.marker(r["N"]),
                color=c,
                mfc="none" if open_ else c,
                mew=0.7,
                elinewidth=0.6,
                zorder=2,
            )


def plot_constants(summary: pd.DataFrame):
    fig = style.figure(style.COLUMN, 3.6)
    up, low = fig.subplots(2, 1, sharex=True)
    _series(up, summary, "dz_c", "dz_c_err")
    up.set_ylabel(r"$\delta z_c = 2B\sqrt{P_c}$")
    _series(low, summary, "h_f", "h_f_err")
    _series(low, summary, "h_f_entropy", "h_f_entropy_err", open_=True, offset=1.08)
    style.n_axis(low, summary["N"])
    style.padded_limits(up, list(summary["dz_c"]), log=True)
    style.padded_limits(low, list(summary["h_f"]) + list(summary["h_f_entropy"]), log=True)
    low.set_xlabel("$N$")
    low.set_ylabel("$h_f$")
    from matplotlib.lines import Line2D

    handles = style.legend_handles(zip(summary["d"], summary["N"]))
    up.legend(handles=handles, frameon=False, ncol=2, loc="best")
    low.legend(
        handles=[
            Line2D([], [], marker="o", color="0.3", ls="-", label=r"from $P_c$"),
            Line2D([], [], marker="o", color="0.3", mfc="none", ls=":", label="from entropy match"),
        ],
        frameon=False,
        loc="best",
    )
    return fig


#: The ``jamming figure`` options this figure reads (files) and takes (settings).
INPUTS = ("summary",)
SETTINGS = ()


def make(summary, out_stem, formats=("pdf", "png")):
    from jamming.scaling import load_summary

    return style.save(plot_constants(load_summary(summary).table), out_stem, formats)
