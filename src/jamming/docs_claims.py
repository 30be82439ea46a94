"""The paper's claims tested on a run's summary table, and a scene run's cost, for the docs.

Two generated blocks of ``docs/results.md`` (see :mod:`jamming.docs_pages`):

- ``claims`` (``results/tables/summary.csv``), or ``claims:<scene>``
  (``results/scenes/<scene>/tables/summary.csv``, a copy of another scene's table): B
  against the paper's values; P_c and delta z_c against ln N (a weighted straight line
  per d, slope with its error, where a d has two or more N); A / (d m) against 0.7; C
  against 1; gamma and h_f from one N to the next and from one d to the next.
- ``run:<scene>`` (``results/benchmarks/scene_runs.csv``, written by
  ``jamming cluster-estimate --measured ... --wall``): date, commit, cores, wall and CPU
  time of the last run of that scene.

Each claim is stated with our value, its error and the distance in errors (z); what
counts as agreement is the reader's (|z| < 2 is the usual). This module only tabulates
and fits straight lines through numbers a run wrote; it computes no physics.
"""

from __future__ import annotations

import math

import numpy as np

from jamming.docs_pages import Source, format_number, format_value, markdown_table

#: The paper's B(d) (its text) and the constants it reports as near a value.
PAPER_B = {2: 2.1, 3: 6.0, 4: 12.5, 5: 23.0}
PAPER_A_OVER_DM = 0.7
PAPER_C = 1.0


def _z(value, err, target) -> str:
    if not (np.isfinite(value) and np.isfinite(err) and err > 0):
        return "–"
    return f"{(value - target) / err:+.1f}"


def _err(row, name):
    if name == "A_over_dm":
        if "A_over_dm_err" in row and np.isfinite(row["A_over_dm_err"]):
            return float(row["A_over_dm_err"])
        return float(row["A_err"] * row["A_over_dm"] / row["A"]) if row.get("A") else math.nan
    return float(row.get(f"{name}_err", math.nan))


def slope_in_ln_n(ns, values, errs) -> tuple[float, float]:
    """Weighted least-squares slope of value against ln N and its standard error.

    With two points the error is the propagated one of the two values; NaN without two
    finite points.
    """
    x, y, e = (np.asarray(a, dtype=float) for a in (np.log(ns), values, errs))
    keep = np.isfinite(y) & np.isfinite(e) & (e > 0)
    x, y, e = x[keep], y[keep], e[keep]
    if len(set(x)) < 2:
        return math.nan, math.nan
    w = 1.0 / e**2
    xm = np.sum(w * x) / np.sum(w)
    sxx = np.sum(w * (x - xm) ** 2)
    slope = float(np.sum(w * (x - xm) * y) / sxx)
    return slope, float(math.sqrt(1.0 / sxx))


def _trend(frame, name, by, within) -> list[str]:
    """'gamma(d=3): 0.08 -> 0.044 (N 128 -> 256, z = ...)' for consecutive values of ``by``."""
    lines = []
    for key, group in frame.groupby(within):
        group = group.sort_values(by)
        rows = list(group.itertuples(index=False))
        for a, b in zip(rows, rows[1:], strict=False):
            va, vb = getattr(a, name), getattr(b, name)
            ea, eb = getattr(a, f"{name}_err"), getattr(b, f"{name}_err")
            diff, err = vb - va, math.hypot(ea, eb)
            z = diff / err if err > 0 else math.nan
            word = "falls" if diff < 0 else "rises"
            where = f"{within} = {key}" if within != "at" else f"each d at its {key}"
            lines.append(
                f"{name} ({where}): {format_value(va, ea)} at {by} = "
                f"{format_number(getattr(a, by))} -> {format_value(vb, eb)} at {by} = "
                f"{format_number(getattr(b, by))}: {word} (z = {z:+.1f})"
            )
    return lines


def claims_block(source: Source) -> str:
    """The claims of the paper against the summary table (see the module docstring)."""
    frame = source.table.sort_values(["d", "N"]).reset_index(drop=True)
    out = []
    rows = []
    pooled = frame.drop_duplicates("d") if "B_d" in frame else frame.iloc[:0]
    for _, r in pooled.iterrows():
        d = int(r["d"])
        paper = PAPER_B.get(d, math.nan)
        rows.append(
            [
                format_number(d),
                format_value(r["B_d"], r.get("B_d_err")),
                format_number(paper),
                f"{(r['B_d'] / paper - 1) * 100:+.1f} %",
                _z(r["B_d"], r.get("B_d_err", math.nan), paper),
            ]
        )
    out += [
        "B (pooled over N) against the paper's text values:",
        "",
        markdown_table(["d", "B", "paper", "ours / paper - 1", "z"], rows),
        "",
    ]
    rows = []
    for d, group in frame.groupby("d"):
        ns = group["N"].to_numpy()
        cells = [format_number(d), ", ".join(format_number(n) for n in ns)]
        for name in ("P_c", "dz_c"):
            values, errs = group[name].to_numpy(float), group[f"{name}_err"].to_numpy(float)
            if name == "P_c":  # relative: P_c spans decades across d
                values, errs = np.log(values), errs / values
            slope, err = slope_in_ln_n(ns, values, errs)
            if math.isfinite(slope):
                cells += [format_value(slope, err), f"{slope / err:+.1f}"]
            else:
                cells += ["(one N)", "–"]
        rows.append(cells)
    out += [
        "P_c and delta z_c against ln N (the paper: independent of N; slope 0):",
        "",
        markdown_table(
            ["d", "N", "d ln P_c / d ln N", "z", "d delta z_c / d ln N", "z"],
            rows,
        ),
        "",
    ]
    rows = []
    for _, r in frame.iterrows():
        rows.append(
            [
                format_number(r["d"]),
                format_number(r["N"]),
                format_value(r["A_over_dm"], _err(r, "A_over_dm")),
                _z(r["A_over_dm"], _err(r, "A_over_dm"), PAPER_A_OVER_DM),
                format_value(r["C"], r["C_err"]),
                _z(r["C"], r["C_err"], PAPER_C),
            ]
        )
    out += [
        "A / (d m) against 0.7 and C against 1:",
        "",
        markdown_table(["d", "N", "A/(d m)", "z vs 0.7", "C", "z vs 1"], rows),
        "",
        "gamma and h_f (the paper: both fall with N and with d):",
        "",
    ]
    trends = []
    for name in ("gamma", "h_f"):
        trends += _trend(frame, name, "N", "d")
        smallest = frame.loc[frame.groupby("d")["N"].idxmin()].assign(at="smallest N")
        trends += _trend(smallest, name, "d", "at")
    out += [f"- {line}" for line in trends] or ["- (one system: no trend)"]
    out += [
        "",
        "z: (ours - claim) / our error; errors are bootstrap standard deviations over series.",
        "",
    ]
    return "\n".join(out + [source.stamp()])


def run_block(source: Source, scene: str) -> str:
    """The last run of ``scene`` in scene_runs.csv: date, commit, cores, wall, CPU."""
    table = source.table
    mine = table[table["scene"] == scene]
    if mine.empty:
        return f"(no run of scene {scene!r} in {source.shown} yet)\n\n" + source.stamp()
    r = mine.iloc[-1]
    cells = [
        str(r["scene"]),
        str(r["date_utc"]),
        str(r["commit"])[:7],
        format_number(r["cores"]),
        f"{float(r['wall_s']) / 60:.1f} min",
        f"{float(r['cpu_s']) / 60:.1f} min",
        format_number(r["jobs"]),
        str(r.get("note", "") if isinstance(r.get("note", ""), str) else ""),
    ]
    header = ["scene", "date", "commit", "cores", "wall", "CPU", "jobs", "note"]
    return "\n".join([markdown_table(header, [cells]), "", source.stamp()])
