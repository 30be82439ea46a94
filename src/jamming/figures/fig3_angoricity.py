"""Figure 3: scaled angoricity alpha P_c / A against P / P_c for every (d, N).

y = (alpha - offset) P_c / A with A, P_c, offset of the angoricity stage's fit; the master
curve x^-1 + x^-1/2 (black); points inside the fit range filled, outside it open.
Insets: P_c(N, d) (top right) and A / (d m) (bottom left) from the summary table.

Reads the angoricity curves and fits and ``summary.csv``; fits nothing.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from jamming.figures import style
from jamming.figures.insets import inset_vs_n


def scaled(curve: pd.DataFrame, fit: Mapping) -> pd.DataFrame:
    """x = P / P_c, y = (alpha - offset) P_c / A, y_err = alpha_err P_c / A."""
    A, P_c, off = float(fit["A"]), float(fit["P_c"]), float(fit["offset"])
    return pd.DataFrame(
        {
            "x": curve["P"] / P_c,
            "y": (curve["alpha"] - off) * P_c / A,
            "y_err": np.nan_to_num(curve["alpha_err"].to_numpy(dtype=float)) * P_c / A,
            "in_fit": _in_range(curve["P"].to_numpy(), fit),
        }
    )


def _in_range(P, fit):
    lo = fit.get("fit_P_min")
    hi = fit.get("fit_P_max")
    lo = -np.inf if lo is None else float(lo)
    hi = np.inf if hi is None else float(hi)
    return (P >= lo * (1 - 1e-9)) & (P <= hi * (1 + 1e-9))


def plot_angoricity(
    curves: Mapping[tuple[int, int], tuple[pd.DataFrame, Mapping]], summary: pd.DataFrame
):
    """curves: {(d, N): (curve with P, alpha, alpha_err; fit dict)}."""
    fig = style.figure(style.COLUMN, 2.8)
    ax = fig.add_subplot(111)
    xs = []
    for (d, N), (curve, fit) in sorted(curves.items()):
        s = scaled(curve, fit)
        s = s[s["y"] > 0]
        xs.append(s["x"].to_numpy())
        c, m = style.color(d), style.marker(N)
        for inside, face in ((True, c), (False, "none")):
            part = s[s["in_fit"] == inside]
            ax.errorbar(
                part["x"],
                part["y"],
                yerr=part["y_err"],
                ls="",
                marker=m,
                ms=2.5,
                mfc=face,
                mec=c,
                ecolor=c,
                elinewidth=0.4,
                mew=0.5,
                zorder=2,
            )
    if xs:
        allx = np.concatenate(xs)
        x = np.logspace(np.log10(allx.min()), np.log10(allx.max()), 200)
        ax.plot(
            x, 1 / x + 1 / np.sqrt(x), color="black", lw=1.0, zorder=3, label=r"$x^{-1}+x^{-1/2}$"
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$P/P_c$")
    ax.set_ylabel(r"$\alpha P_c / A$")
    handles = style.legend_handles(curves.keys())
    line_handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=line_handles + handles, loc="center left", frameon=False, ncol=1)
    if len(summary) > 0:
        ins = ax.inset_axes([0.67, 0.66, 0.3, 0.27])
        inset_vs_n(ins, summary, "P_c", "P_c_err", r"$P_c$", log=True)
        ins2 = ax.inset_axes([0.13, 0.08, 0.3, 0.27])
        inset_vs_n(
            ins2,
            summary.assign(A_over_dm_err=summary["A_err"] * summary["A_over_dm"] / summary["A"]),
            "A_over_dm",
            "A_over_dm_err",
            r"$A/dm$",
            log=False,
        )
    return fig


#: The ``jamming figure`` options this figure reads (files) and takes (settings).
INPUTS = ("angoricity", "summary")
SETTINGS = ("estimator",)


def make(
    angoricity: Iterable[str | Path], summary, estimator: str, out_stem, formats=("pdf", "png")
):
    """Read every angoricity curve and fit (of ``estimator``) and the summary; draw and save."""
    from jamming.scaling import load_summary, read_angoricity

    curves = {}
    for path in angoricity:
        one = read_angoricity(path, estimator)
        curves[(one.d, one.N)] = (one.curve, one.fit)
    if not curves:
        raise ValueError("no angoricity curves given")
    fig = plot_angoricity(curves, load_summary(summary).table)
    return style.save(fig, out_stem, formats)
