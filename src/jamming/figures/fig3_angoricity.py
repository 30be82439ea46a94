"""Figure 3: scaled angoricity alpha P_c / A against P / P_c for every (d, N), and its residuals.

Main panel: y = (alpha - offset) P_c / A against x = P / P_c with A, P_c, offset of the
angoricity stage's fit, and the master curve x^-1 + x^-1/2 (black). Residual panel under
it: y / (x^-1 + x^-1/2). Every step is drawn: filled inside the fit range, open outside
it; a point with alpha - offset <= 0 (no place on a log axis) or off the residual panel
is drawn on the panel's edge as an arrow (down at the bottom, up at the top), never
dropped. Error bars are the stage's ``alpha_scaled_err``: the bootstrap with A, c1 and
the offset refitted in every replicate. The x axis covers the paper's 1e-6 .. 1e4 (wider
if the data are). Insets: P_c(N, d) (top right) and A / (d m) (bottom left) from the
summary table. Colours by d and markers by N: :mod:`jamming.figures.style`.

The scaled points come from :func:`jamming.angoricity.scaled_points`, the function the
stage's collapse numbers come from. Reads the angoricity curves and fits and
``summary.csv``; fits nothing.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from jamming.angoricity import master_curve, scaled_points
from jamming.figures import style
from jamming.figures.insets import inset_vs_n

X_RANGE = (1e-6, 1e4)  # the paper's Fig. 3
RATIO_RANGE = (0.0, 2.0)
EDGE_DOWN, EDGE_UP = r"$\downarrow$", r"$\uparrow$"  # distinct from every N marker


def scaled(curve: pd.DataFrame, fit: Mapping) -> pd.DataFrame:
    """x, y, y_err, ratio, ratio_err and in_fit of every step of one curve."""
    A, P_c, off = float(fit["A"]), float(fit["P_c"]), float(fit["offset"])
    if "alpha_scaled" in curve:
        a = curve["alpha_scaled"].to_numpy(dtype=float)
        e = curve["alpha_scaled_err"].to_numpy(dtype=float)
    else:  # a curve of another producer: no refitted errors
        a = (curve["alpha"].to_numpy(dtype=float) - off) / A
        e = np.full(a.size, np.nan)
    pts = scaled_points(curve["P"].to_numpy(dtype=float), a, e, P_c)
    pts["in_fit"] = _in_range(curve, fit)
    return pts


def _in_range(curve, fit):
    if "in_fit" in curve:
        return curve["in_fit"].to_numpy(dtype=float) > 0.5
    P = curve["P"].to_numpy(dtype=float)
    lo = -np.inf if fit.get("fit_P_min") is None else float(fit["fit_P_min"])
    hi = np.inf if fit.get("fit_P_max") is None else float(fit["fit_P_max"])
    return (P >= lo * (1 - 1e-9)) & (P <= hi * (1 + 1e-9))


def _draw(ax, x, y, err, lim, color, mark, inside, log):
    """Points inside ``lim`` with error bars; those beyond it as carets on the edge."""
    lo, hi = lim
    low = ~(y > lo) if not log else ~(y > lo)
    high = y > hi
    mid = ~low & ~high
    for part, face in ((inside, color), (~inside, "none")):
        sel = mid & part
        ax.errorbar(
            x[sel], y[sel], yerr=np.nan_to_num(err[sel]), ls="", marker=mark, ms=2.5,
            mfc=face, mec=color, ecolor=color, elinewidth=0.4, mew=0.5, zorder=2,
        )  # fmt: skip
    for sel, where, m in ((low, lo, EDGE_DOWN), (high, hi, EDGE_UP)):
        if sel.any():
            ax.plot(
                x[sel], np.full(sel.sum(), where), ls="", marker=m, ms=5, color=color,
                mew=0.6, zorder=3, clip_on=False,
            )  # fmt: skip


def plot_angoricity(
    curves: Mapping[tuple[int, int], tuple[pd.DataFrame, Mapping]],
    summary: pd.DataFrame,
    left_out: Iterable[str] = (),
):
    """curves: {(d, N): (curve with P, alpha, alpha_scaled, alpha_scaled_err, in_fit; fit dict)}.

    ``left_out`` names the systems that could not be scaled (no A or P_c); they are
    listed on the figure, so that a reader sees what is missing.
    """
    fig = style.figure(style.COLUMN, 4.0)
    grid = fig.add_gridspec(2, 1, height_ratios=(3, 1.25))
    ax = fig.add_subplot(grid[0])
    res = fig.add_subplot(grid[1], sharex=ax)
    points = {key: scaled(curve, fit) for key, (curve, fit) in sorted(curves.items())}
    xs = np.concatenate([p["x"].to_numpy() for p in points.values()] + [np.array(X_RANGE)])
    xs = xs[np.isfinite(xs) & (xs > 0)]
    x_lim = (min(X_RANGE[0], xs.min() / 2), max(X_RANGE[1], xs.max() * 2))
    y_lim = (master_curve(x_lim[1]) / 10, master_curve(x_lim[0]) * 10)
    ys = np.concatenate([p["y"].to_numpy() for p in points.values()])
    ys = ys[np.isfinite(ys) & (ys > 0)]
    if ys.size:
        y_lim = (min(y_lim[0], ys.min() / 3), max(y_lim[1], ys.max() * 3))
    for (d, N), p in points.items():
        c, mk = style.color(d), style.marker(N)
        x, inside = p["x"].to_numpy(), p["in_fit"].to_numpy(dtype=bool)
        _draw(ax, x, p["y"].to_numpy(), p["y_err"].to_numpy(), y_lim, c, mk, inside, True)
        _draw(
            res, x, p["ratio"].to_numpy(), p["ratio_err"].to_numpy(), RATIO_RANGE, c, mk,
            inside, False,
        )  # fmt: skip
    grid_x = np.logspace(np.log10(x_lim[0]), np.log10(x_lim[1]), 300)
    ax.plot(grid_x, master_curve(grid_x), color="black", lw=1.0, zorder=4)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(*x_lim)
    ax.set_ylim(*y_lim)
    ax.set_ylabel(r"$\alpha P_c / A$")
    ax.tick_params(labelbottom=False)
    res.axhline(1.0, color="black", lw=0.8, zorder=4)
    res.axhspan(0.85, 1.15, color="0.88", zorder=0, lw=0)
    res.set_ylim(*RATIO_RANGE)
    res.set_xlabel(r"$P/P_c$")
    res.set_ylabel(r"$y\,/\,(x^{-1}+x^{-1/2})$", fontsize=6.5)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    extra = [
        Line2D([], [], color="black", lw=1.0, label=r"$x^{-1}+x^{-1/2}$"),
        Patch(color="0.88", label=r"$\pm15\,\%$"),
        Line2D([], [], color="0.4", marker="o", mfc="none", ls="", label="outside fit"),
        Line2D([], [], color="0.4", marker=EDGE_DOWN, ls="", label=r"$\alpha-$offset$\leq0$"),
    ]
    handles = extra + style.legend_handles(curves.keys())
    fig.legend(
        handles=handles, loc="outside lower center", frameon=False,
        ncol=min(5, len(handles)), fontsize=5.5, handletextpad=0.3, columnspacing=0.8,
    )  # fmt: skip
    left_out = list(left_out)
    if left_out:
        ax.text(
            0.98, 0.02, "not scaled: " + "; ".join(left_out), transform=ax.transAxes,
            ha="right", va="bottom", fontsize=5, color="0.3",
        )  # fmt: skip
    if len(summary) > 0:
        ins = ax.inset_axes([0.68, 0.62, 0.29, 0.3])
        inset_vs_n(ins, summary, "P_c", "P_c_err", r"$P_c$", log=True)
        ins2 = ax.inset_axes([0.12, 0.09, 0.29, 0.3])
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


def read(path: str | Path, estimator: str) -> tuple[tuple[int, int], pd.DataFrame, dict]:
    """(d, N), the curve rows of ``estimator`` (every column) and its fit, from one curve file."""
    from jamming.angoricity import fit_path_for, load_curve, load_fit

    curve = load_curve(path)
    fit = load_fit(fit_path_for(path), estimator)
    key = (int(curve.attrs["d"]), int(curve.attrs["N"]))
    if (fit.get("d"), fit.get("N")) != key:
        raise ValueError(
            f"{fit_path_for(path)}: the fit is for d={fit.get('d')}, N={fit.get('N')}, its"
            f" curve {path} for d={key[0]}, N={key[1]}"
        )
    return key, curve.for_estimator(estimator), fit


def make(
    angoricity: Iterable[str | Path], summary, estimator: str, out_stem, formats=("pdf", "png")
):
    """Read every angoricity curve and fit (of ``estimator``) and the summary; draw and save.

    A system whose fit has no A or P_c (no fit, or no crossover) cannot be scaled: it is
    named on the figure and in the log instead of being left out silently. With no
    system left to draw: ValueError naming them.
    """
    from jamming.scaling import load_summary

    curves, left_out = {}, []
    for path in angoricity:
        key, curve, fit = read(path, estimator)
        missing = [name for name in ("A", "P_c") if fit.get(name) is None]
        if missing:
            why = f"d={key[0]}, N={key[1]}: no {' or '.join(missing)}"
            note = str(fit.get("note", "") or "").strip()
            left_out.append(why)
            print(f"fig3: {path}: the {estimator} fit of {why}" + (f" ({note})" if note else ""))
            continue
        curves[key] = (curve, fit)
    if not curves:
        raise ValueError(
            "no angoricity curve can be scaled: "
            + ("; ".join(left_out) if left_out else "no curves given")
        )
    fig = plot_angoricity(curves, load_summary(summary).table, left_out)
    return style.save(fig, out_stem, formats)
