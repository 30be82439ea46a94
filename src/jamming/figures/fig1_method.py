"""Figure 1: the force-volume method on a real tiny 2D packing with Delta Z = 1.

Left: the two orthonormal states of self stress F1, F2 drawn as force networks on the
periodic packing (compressive black, tensile red, line width ~ |f|). Centre: the scatter of
(F1_q, F2_q) over contacts q; a combination lambda = (cos phi, sin phi) is allowed when every
point lies on the positive side of the line through the origin normal to lambda; the
allowed lines sweep the wedge of angle theta = V_f. Right: the two extremal allowed
combinations, each with one force exactly zero (dashed).

The packing is read from the packing stage's series (the step with Delta Z = 1); its SSS
are computed here with ``jamming.rigidity.analyze`` (the only upstream computation a figure
does, on one tiny packing). This module must not compute anything else upstream.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from jamming.figures import style


@dataclasses.dataclass(frozen=True)
class Wedge:
    """The allowed arc of lambda on S^1 for a Delta Z = 1 basis F (n_c x 2)."""

    theta: float  # arc angle = V_f for Delta Z = 1
    lam_low: np.ndarray  # extremal combination at one end
    lam_high: np.ndarray  # ... and at the other
    zero_low: int  # contact brought to zero by lam_low
    zero_high: int


def allowed_wedge(F: np.ndarray, rtol: float = 1e-9) -> Wedge:
    """The arc {lambda : F lambda >= 0, |lambda| = 1} of a two-column F, and its end points.

    Its ends are normal to some row C_q (phi = psi_q +- pi/2, where force q vanishes): the
    candidates that keep every force >= 0 (to ``rtol`` of the largest row) are the two
    ends; the arc between them is the shorter one.
    """
    F = np.asarray(F, dtype=float)
    if F.ndim != 2 or F.shape[1] != 2:
        raise ValueError(f"expected an SSS basis with 2 columns (Delta Z = 1), got shape {F.shape}")
    norms = np.hypot(F[:, 0], F[:, 1])
    scale = norms.max() if norms.size else 0.0
    if scale == 0:
        raise ValueError("the SSS basis is zero")
    psi = np.arctan2(F[:, 1], F[:, 0])
    cand_q = np.repeat(np.arange(F.shape[0]), 2)
    cand_phi = np.concatenate(
        [psi[:, None] + math.pi / 2, psi[:, None] - math.pi / 2], axis=1
    ).ravel()
    lam = np.stack([np.cos(cand_phi), np.sin(cand_phi)], axis=1)
    ok = np.all(F @ lam.T >= -rtol * scale, axis=0) & (norms[cand_q] > rtol * scale)
    if not ok.any():
        raise ValueError("no nonzero combination of the SSS has all forces >= 0 (V_f = 0)")
    lam_ok, q_ok = lam[ok], cand_q[ok]
    cosines = np.clip(lam_ok @ lam_ok.T, -1.0, 1.0)
    i, j = np.unravel_index(np.argmin(cosines), cosines.shape)
    theta = float(np.arccos(cosines[i, j]))
    # order the two ends counter-clockwise
    if lam_ok[i, 0] * lam_ok[j, 1] - lam_ok[i, 1] * lam_ok[j, 0] < 0:
        i, j = j, i
    return Wedge(theta, lam_ok[i], lam_ok[j], int(q_ok[i]), int(q_ok[j]))


def _canonical_signs(F: np.ndarray) -> np.ndarray:
    """Flip each basis vector so that its forces sum to >= 0 (the SVD sign is arbitrary)."""
    signs = np.where(F.sum(axis=0) < 0, -1.0, 1.0)
    return F * signs


def draw_network(
    ax, positions, diameters, box_length, pairs, forces, stable=None, zero_rtol=1e-9, title=None
):
    """Particles and contact forces in the periodic box; compressive black, tensile red."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle

    L = float(box_length)
    x = np.mod(np.asarray(positions, dtype=float), L)
    forces = np.asarray(forces, dtype=float)
    stable = np.ones(len(x), bool) if stable is None else np.asarray(stable, bool)
    fmax = np.abs(forces).max() if forces.size else 1.0
    for i, (c, dia) in enumerate(zip(x, diameters)):
        for sx in (-L, 0, L):
            for sy in (-L, 0, L):
                cc = c + (sx, sy)
                r = dia / 2
                if -r < cc[0] < L + r and -r < cc[1] < L + r:
                    ax.add_patch(
                        Circle(
                            cc, r, fc="0.93" if stable[i] else "white", ec="0.55", lw=0.4, zorder=1
                        )
                    )
    segs, widths, colors, zeros = [], [], [], []
    for (i, j), f in zip(pairs, forces):
        r = x[j] - x[i]
        r -= L * np.round(r / L)
        ends = [(x[i], x[i] + r)]
        if np.any((x[i] + r < 0) | (x[i] + r > L)):
            ends.append((x[j] - r, x[j]))
        for a, b in ends:
            if abs(f) <= zero_rtol * fmax:
                zeros.append((a, b))
                continue
            segs.append((a, b))
            widths.append(0.3 + 2.7 * abs(f) / fmax)
            colors.append("black" if f > 0 else "#d62728")
    ax.add_collection(
        LineCollection(segs, linewidths=widths, colors=colors, capstyle="round", zorder=2)
    )
    if zeros:
        ax.add_collection(
            LineCollection(
                zeros, linewidths=0.8, colors="#1f77b4", linestyles=(0, (1.5, 1.5)), zorder=2
            )
        )
    ax.set_xlim(0, L)
    ax.set_ylim(0, L)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title)


def draw_wedge(ax, F, wedge: Wedge):
    """Scatter of (F1_q, F2_q), the two extremal lines, and the wedge of allowed lines."""
    from matplotlib.patches import Wedge as WedgePatch

    ext = 1.15 * np.abs(F).max()
    # the line through the origin normal to lambda has direction t = rot90(lambda)
    t_lo = np.array([-wedge.lam_low[1], wedge.lam_low[0]])
    t_hi = np.array([-wedge.lam_high[1], wedge.lam_high[0]])
    a_lo, a_hi = (math.degrees(math.atan2(t[1], t[0])) for t in (t_lo, t_hi))
    for shift in (0.0, 180.0):
        ax.add_patch(
            WedgePatch(
                (0, 0),
                ext * 1.5,
                a_lo + shift,
                a_hi + shift,
                fc="#e6a700",
                alpha=0.25,
                ec="none",
                zorder=0,
            )
        )
    for t in (t_lo, t_hi):
        ax.plot(
            [-2 * ext * t[0], 2 * ext * t[0]],
            [-2 * ext * t[1], 2 * ext * t[1]],
            color="#e6a700",
            lw=0.9,
            zorder=1,
        )
    ax.scatter(F[:, 0], F[:, 1], s=9, color="black", zorder=3)
    for q in (wedge.zero_low, wedge.zero_high):
        ax.scatter(F[q, 0], F[q, 1], s=30, facecolor="none", edgecolor="#1f77b4", lw=1.0, zorder=4)
    # label the half of the wedge farther from the points
    mid = 0.5 * (math.radians(a_lo) + math.radians(a_hi))
    spots = [0.7 * ext * np.array([math.cos(a), math.sin(a)]) for a in (mid, mid + math.pi)]
    spot = max(spots, key=lambda p: np.min(np.hypot(F[:, 0] - p[0], F[:, 1] - p[1])))
    ax.annotate(
        rf"$\theta = {wedge.theta:.3f}$",
        spot,
        ha="center",
        va="center",
        fontsize=8,
        bbox=dict(fc="white", ec="none", alpha=0.8, pad=0.5),
    )
    ax.axhline(0, color="0.7", lw=0.4, zorder=0)
    ax.axvline(0, color="0.7", lw=0.4, zorder=0)
    ax.set_xlim(-ext, ext)
    ax.set_ylim(-ext, ext)
    ax.set_aspect("equal")
    ax.set_xlabel(r"$F_1^q$")
    ax.set_ylabel(r"$F_2^q$")


def plot_method(positions, diameters, box_length, pairs, F, stable=None):
    """The whole figure from one packing and its two-column SSS basis; returns (fig, wedge)."""
    F = _canonical_signs(np.asarray(F, dtype=float))
    wedge = allowed_wedge(F)
    fig = style.figure(style.PAGE, 3.3)
    grid = fig.add_gridspec(2, 3, width_ratios=[1, 1.6, 1])
    net = dict(
        positions=positions, diameters=diameters, box_length=box_length, pairs=pairs, stable=stable
    )
    draw_network(fig.add_subplot(grid[0, 0]), forces=F[:, 0], title=r"$F_1$", **net)
    draw_network(fig.add_subplot(grid[1, 0]), forces=F[:, 1], title=r"$F_2$", **net)
    draw_wedge(fig.add_subplot(grid[:, 1]), F, wedge)
    for row, (lam, q) in enumerate(
        ((wedge.lam_low, wedge.zero_low), (wedge.lam_high, wedge.zero_high))
    ):
        f = F @ lam
        f[q] = 0.0  # exactly zero by construction; round-off would draw a hairline
        draw_network(
            fig.add_subplot(grid[row, 2]),
            forces=f,
            title=rf"${lam[0]:+.2f}F_1 {lam[1]:+.2f}F_2$",
            **net,
        )
    return fig, wedge


def pick_step(table) -> int:
    """Ladder index k of the step with Delta Z = 1 (the highest pressure one if several)."""
    rows = table[table["delta_z"] == 1]
    if rows.empty:
        found = sorted(set(int(v) for v in table["delta_z"]))
        raise ValueError(
            f"the Figure 1 series has no ladder step with Delta Z = 1 (Delta Z found: {found});"
            " it must be run down to Delta Z = 1 (config key figure1)"
        )
    return int(rows.sort_values("P").iloc[-1]["k"])


#: The ``jamming figure`` options this figure reads (files) and takes (settings).
INPUTS = ("packing",)
SETTINGS = ()


def make(packing: str | Path, out_stem: str | Path, formats=("pdf", "png")):
    """Read the Figure 1 series, compute the two SSS of its Delta Z = 1 step, draw, save."""
    from jamming.packings import load_series
    from jamming.rigidity import analyze

    series = load_series(packing)
    d = series.attrs.get("d")
    if d is None or int(d) != 2:
        raise ValueError(f"{packing}: Figure 1 needs a 2D packing series, the file records d={d}")
    k = pick_step(series.table)
    positions, diameters, box_length = series.packing(k)
    result = analyze(positions, diameters, box_length, basis=True, method="dense")
    if result.delta_z != 1 or result.sss is None or result.sss.shape[1] != 2:
        raise ValueError(
            f"{packing} step k={k}: the rigidity analysis gives Delta Z = {result.delta_z}"
            f" (flag: {result.flag or 'none'}), expected Delta Z = 1 with a 2-column SSS basis"
        )
    fig, wedge = plot_method(
        positions, diameters, box_length, result.contacts, result.sss, result.stable
    )
    paths = style.save(fig, out_stem, formats)
    return paths, wedge
