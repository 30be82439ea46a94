"""Small drawing helpers shared by several figures: the insets of a summary column against N.

Figures 2 and 3 draw the same kind of inset (one constant of the summary table against
N, colour by d, marker by N). This module must not read results files or compute anything.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from jamming.figures import style

__all__ = ["inset_vs_n"]


def inset_vs_n(ax, summary: pd.DataFrame, col: str, err: str, label: str, log: bool) -> None:
    """One quantity of the summary table against N, colour by d, marker by N."""
    for d, rows in summary.groupby("d"):
        rows = rows.sort_values("N")
        ax.plot(rows["N"], rows[col], color=style.color(d), lw=0.6, zorder=1)
        for _, r in rows.iterrows():
            e = r[err] if np.isfinite(r[err]) else 0.0
            ax.errorbar(
                r["N"], r[col], yerr=e, color=style.color(d), marker=style.marker(r["N"]),
                ms=3, lw=0.6, ls="", zorder=2,
            )  # fmt: skip
    style.n_axis(ax, summary["N"], fontsize=5.5)
    style.padded_limits(ax, list(summary[col]), log)
    ax.set_xlabel("$N$", fontsize=6, labelpad=0)
    ax.set_ylabel(label, fontsize=6, labelpad=1)
    ax.tick_params(labelsize=5.5, pad=1)
