"""Shared look of every figure: colours by d and markers by N as in the paper, sizes, saving.

Paper convention (Fig. 2 caption): d = 2 red, 3 yellow, 4 purple, 5 green; N = 256 circles,
1024 squares, 4096 triangles. Other d and N get distinct, stable choices. Sizes are for a
two-column journal page: ``COLUMN`` inches wide for one column, ``PAGE`` for the full width.

This module must not read results files or compute anything.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

COLUMN = 3.4  # inches, one column of a two-column page
PAGE = 7.0  # inches, full page width

COLORS = {
    2: "#d62728",
    3: "#e6a700",
    4: "#7b3fa0",
    5: "#2ca02c",
    6: "#1f77b4",
    7: "#8c564b",
    8: "#7f7f7f",
}
MARKERS = {256: "o", 1024: "s", 4096: "^"}
# Other N, by log2 N, so that a scene's own sizes stay distinguishable and stable.
_EXTRA_MARKERS = {
    4: "x",
    5: "P",
    6: "X",
    7: "d",  # not "v": too close to N = 4096's "^" at small sizes
    9: "D",
    11: "p",
    13: "h",
    14: "*",
    15: "v",
    16: ">",
}

RC = {
    "font.size": 8,
    "axes.labelsize": 8,
    "axes.titlesize": 8,
    "legend.fontsize": 6.5,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "lines.linewidth": 1.0,
    "lines.markersize": 4,
    "axes.linewidth": 0.6,
    "savefig.dpi": 300,
    "pdf.fonttype": 42,
    "figure.constrained_layout.use": True,
}


def color(d: int) -> str:
    """Colour of dimension d."""
    return COLORS.get(int(d), "#333333")


def marker(n: int) -> str:
    """Marker of system size N."""
    n = int(n)
    if n in MARKERS:
        return MARKERS[n]
    return _EXTRA_MARKERS.get(int(round(math.log2(n))), "8")


def apply() -> None:
    """Set the shared rcParams."""
    plt.rcParams.update(RC)


def figure(width: float = COLUMN, height: float | None = None, **kwargs):
    """A new figure with the shared style (height defaults to width / golden ratio)."""
    apply()
    return plt.figure(figsize=(width, height or width / 1.618), **kwargs)


def legend_handles(pairs: Iterable[tuple[int, int]]):
    """Legend proxies: one per d (colour) and one per N (marker, grey)."""
    from matplotlib.lines import Line2D

    # (d, N) may come from a table's float columns: labels and markers want integers
    pairs = [(int(d), int(n)) for d, n in pairs]
    ds = sorted({d for d, _ in pairs})
    ns = sorted({n for _, n in pairs})
    handles = [Line2D([], [], color=color(d), marker="o", ls="", label=f"$d={d}$") for d in ds]
    handles += [Line2D([], [], color="0.4", marker=marker(n), ls="", label=f"$N={n}$") for n in ns]
    return handles


def n_axis(ax, ns: Iterable[int], fontsize: float | None = None) -> None:
    """Log x axis with one labelled tick per system size N (no minor labels)."""
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator

    ns = sorted({int(n) for n in ns})
    ax.set_xscale("log")
    if ns:
        lo, hi = ns[0], ns[-1]
        ax.set_xlim(lo / 1.5, hi * 1.5)
    ax.xaxis.set_major_locator(FixedLocator(ns))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xticklabels([str(n) for n in ns], fontsize=fontsize)


def padded_limits(ax, values, log: bool) -> None:
    """y limits that show every value even when they coincide; whole decades on a log axis."""
    import numpy as np
    from matplotlib.ticker import LogFormatterSciNotation, NullFormatter, ScalarFormatter

    v = np.asarray([x for x in values if np.isfinite(x) and (x > 0 or not log)], dtype=float)
    if v.size == 0:
        return
    if log:
        ax.set_yscale("log")
        lo = 10.0 ** np.floor(np.log10(v.min()) - 1e-9)
        hi = 10.0 ** np.ceil(np.log10(v.max()) + 1e-9)
        if hi / lo < 10.0**1.01:
            hi = lo * 10.0
        ax.set_ylim(lo, hi)
        ax.yaxis.set_major_formatter(LogFormatterSciNotation())
        ax.yaxis.set_minor_formatter(NullFormatter())
    else:
        lo, hi = v.min(), v.max()
        pad = 0.15 * (hi - lo) if hi > lo else 0.1 * max(abs(hi), 1e-12)
        ax.set_ylim(lo - pad, hi + pad)
        ax.yaxis.set_major_formatter(ScalarFormatter(useOffset=False))


#: Provenance record of the figure being drawn; the ``jamming figure`` command sets it
#: (with the workflow's config hash) before it calls a figure module's ``make``.
PROVENANCE: dict | None = None


def save(fig, stem: str | Path, formats: Iterable[str] = ("pdf", "png"), record=None) -> list[Path]:
    """Write ``stem.<fmt>`` for every format atomically; returns the paths.

    The provenance record (``record``, else :data:`PROVENANCE`, else a fresh one) goes
    into the file's metadata: a ``jamming_provenance`` text chunk of the PNG, the
    ``Subject`` of the PDF, as JSON.
    """
    from jamming.io import atomic_path, canonical_json, provenance

    stem = Path(stem)
    text = canonical_json(record or PROVENANCE or provenance())
    metadata = {
        "pdf": {"Creator": "jamming", "Subject": text},
        "png": {"Software": "jamming", "jamming_provenance": text},
    }
    out = []
    for fmt in formats:
        if fmt not in ("pdf", "png"):
            raise ValueError(f"figure format {fmt!r}: expected 'pdf' or 'png'")
        path = stem.with_name(stem.name + f".{fmt}")
        with atomic_path(path, suffix=f".{fmt}") as tmp:
            fig.savefig(tmp, format=fmt, metadata=metadata[fmt])
        out.append(path)
    plt.close(fig)
    return out
