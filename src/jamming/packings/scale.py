"""The cost of ladder series at scale: per-step CPU by pressure regime, measured from
finished or partial series, and extrapolated to a whole series (the table
``results/benchmarks/ladder_scale.csv`` that ``benchmarks/bench_ladder.py scale`` writes
and :mod:`jamming.cluster`'s cost model reads).

Measured rows: one per leg of the ladder (``initial``, ``down`` above the first
Delta Z = 0, ``isostatic`` below it, ``up``) and decade of P, with ``status = "measured"``.
One ``full_series`` row per series with ``status = "extrapolated"`` (or ``"measured"``
where the series is complete): the steps a whole series has and the CPU it costs, by
the rule in its ``rule`` column:

- the first Delta Z = 0: where the series reached it, measured; else from the lowest
  step reached by Delta Z = c N-independent * P^(1/2), i.e. P_iso = P_low / Delta Z_low^2
  times a calibration c from a complete series of the same d in the same table (the
  law alone underestimates P_iso where Delta Z is large);
- steps = n_per_decade * (log10(P_start / P_iso) + isostatic_decades (or down to P_min
  when that is lower) + log10(P_max / P_start));
- CPU: the measured steps as measured; every step not measured at the median CPU per
  step of the last measured decade of the down leg (the nearest regime measured:
  at N = 1024, d = 3 the steps get cheaper towards Delta Z = 0, so this is an upper
  bound for the down and isostatic legs and a guess for the up leg, whose steps
  rearrange more).

This module must not run ladders, and it reads series only through their step tables.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import h5py
import numpy as np
import pandas as pd

from jamming.io import partial_dir
from jamming.packings.series import load_series

__all__ = ["SCALE_COLUMNS", "scale_table", "series_steps", "time_log"]

SCALE_COLUMNS = (
    "series",
    "d",
    "N",
    "protocol",
    "n_per_decade",
    "regime",
    "P_high",
    "P_low",
    "delta_z_high",
    "delta_z_low",
    "steps",
    "cpu_s_per_step_median",
    "cpu_s_per_step_mean",
    "cpu_s_total",
    "newton_per_step_median",
    "fire_per_step_median",
    "factorizations_per_step_mean",
    "fallback_fraction",
    "peak_mb",
    "wall_s",
    "process_cpu_s",
    "status",
    "rule",
)


def series_steps(path: str | Path) -> tuple[pd.DataFrame, dict]:
    """(step table, settings and attributes) of a series file, or of its step store
    (``<path>.partial/``) where the file is not written yet."""
    path = Path(path)
    if path.exists():
        series = load_series(path)
        attrs = dict(series.attrs["settings"])
        attrs.update(complete=bool(series.attrs.get("complete")))
        if "k_isostatic" in series.attrs:
            attrs["k_isostatic"] = int(series.attrs["k_isostatic"])
        return series.table, attrs
    folder = partial_dir(path)
    rows = []
    for step_file in sorted(folder.glob("k*.h5")):
        with h5py.File(step_file, "r") as f:
            rows.append({key: f.attrs[key] for key in f.attrs if not key.startswith("_")})
    if not rows:
        raise FileNotFoundError(f"{path}: neither the series nor steps in {folder}")
    attrs = json.loads((folder / "settings.json").read_text())
    attrs["complete"] = False
    table = pd.DataFrame(rows).sort_values("P").reset_index(drop=True)
    return table, attrs


def time_log(path: str | Path | None) -> dict:
    """peak_mb, wall_s, process_cpu_s from a ``/usr/bin/time -v`` log (empty if none)."""
    if path is None or not Path(path).exists():
        return {}
    text = Path(path).read_text()
    found = {}
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", text)
    if m:
        found["peak_mb"] = int(m.group(1)) / 1024
    m = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", text)
    if m:
        parts = [float(v) for v in m.group(1).split(":")]
        found["wall_s"] = sum(v * 60**i for i, v in enumerate(reversed(parts)))
    user = re.search(r"User time \(seconds\): ([\d.]+)", text)
    system = re.search(r"System time \(seconds\): ([\d.]+)", text)
    if user and system:
        found["process_cpu_s"] = float(user.group(1)) + float(system.group(1))
    return found


def _legs(table: pd.DataFrame, attrs: dict) -> pd.DataFrame:
    k = table["k"].to_numpy()
    leg = np.where(k > 0, "up", np.where(k == 0, "initial", "down")).astype(object)
    k_iso = attrs.get("k_isostatic")
    if k_iso is None:  # a partial series: its first Delta Z = 0 on the way down
        down = table[(table["k"] < 0) & (table["delta_z"] <= 0)]
        k_iso = int(down["k"].max()) if len(down) else None
    if k_iso is not None:
        leg[k < k_iso] = "isostatic"
    decade = np.floor(np.log10(table["P"].to_numpy()) + 1e-9).astype(int)
    return table.assign(leg=leg, decade=decade), k_iso


def _row(name, attrs, regime, group, timing, status, rule) -> dict:
    return {
        "series": name,
        "d": int(attrs["d"]),
        "N": int(attrs["N"]),
        "protocol": attrs.get("protocol", ""),
        "n_per_decade": int(attrs["n_per_decade"]),
        "regime": regime,
        "P_high": float(group["P"].max()),
        "P_low": float(group["P"].min()),
        "delta_z_high": int(group["delta_z"].max()),
        "delta_z_low": int(group["delta_z"].min()),
        "steps": len(group),
        "cpu_s_per_step_median": float(group["cpu_seconds"].median()),
        "cpu_s_per_step_mean": float(group["cpu_seconds"].mean()),
        "cpu_s_total": float(group["cpu_seconds"].sum()),
        "newton_per_step_median": float(group["newton_iterations"].median()),
        "fire_per_step_median": float(group["fire_iterations"].median()),
        "factorizations_per_step_mean": float(group["factorizations"].mean()),
        "fallback_fraction": float((group["fire_fallback"] > 0).mean()),
        "peak_mb": timing.get("peak_mb", np.nan),
        "wall_s": timing.get("wall_s", np.nan),
        "process_cpu_s": timing.get("process_cpu_s", np.nan),
        "status": status,
        "rule": rule,
    }


def _calibration(found: list[tuple[pd.DataFrame, dict, int | None]], d: int) -> float | None:
    """P_iso / (P_0 / Delta Z_0^2) of a complete series of dimension d (from its k = 0)."""
    for table, attrs, k_iso in found:
        if int(attrs["d"]) == d and k_iso is not None:
            top = table[table["k"] == 0].iloc[0]
            iso = table[table["k"] == k_iso].iloc[0]
            return float(iso["P"] / (top["P"] / top["delta_z"] ** 2))
    return None


def scale_table(specs: list[tuple[str | Path, str | Path | None]]) -> pd.DataFrame:
    """The ladder_scale table of the series ``specs`` ((series path, time log or None))."""
    found, rows = [], []
    for path, _ in specs:
        table, attrs = series_steps(path)
        table, k_iso = _legs(table, attrs)
        found.append((table, attrs, k_iso))
    for (path, log), (table, attrs, k_iso) in zip(specs, found):
        name = Path(path).name
        timing = time_log(log)
        for (leg, decade), group in table.groupby(["leg", "decade"], sort=False):
            regime = leg if leg == "initial" else f"{leg} 1e{decade + 1}..1e{decade}"
            rows.append(_row(name, attrs, regime, group, timing, "measured", ""))
        rows.append(_full_series(name, attrs, table, k_iso, timing, found))
    frame = pd.DataFrame(rows, columns=list(SCALE_COLUMNS))
    last = (frame["regime"] == "full_series").astype(int)  # each series' whole row last
    order = np.lexsort((-frame["P_high"], last, frame["series"], frame["N"], frame["d"]))
    return frame.iloc[order].reset_index(drop=True)


def _full_series(name, attrs, table, k_iso, timing, found) -> dict:
    n = int(attrs["n_per_decade"])
    P_start, P_max = float(attrs["P_start"]), float(attrs["P_max"])
    if k_iso is not None:
        P_iso = float(table.loc[table["k"] == k_iso, "P"].iloc[0])
        how = "P_iso measured"
    else:
        lowest = table[table["k"] <= 0].sort_values("k").iloc[0]
        c = _calibration(found, int(attrs["d"]))
        P_iso = float(lowest["P"] / lowest["delta_z"] ** 2) * (c if c else 1.0)
        how = (
            f"P_iso = P_low / Delta Z_low^2 * {c:.3g} (calibrated on a complete d={attrs['d']}"
            " series)"
            if c
            else "P_iso = P_low / Delta Z_low^2 (uncalibrated)"
        )
    # the low end as LadderSettings.low_end_pressure has it
    decades = float(attrs.get("isostatic_decades", 0.0))
    low = float(attrs["P_min"])
    if decades > 0:
        low = min(low, P_iso * 10.0**-decades)
    low = max(low, float(attrs.get("P_floor", 0.0)))
    steps_down = n * math.log10(P_start / max(P_iso, low))
    steps_iso = n * max(math.log10(P_iso / low), 0.0)
    steps_up = n * math.log10(P_max / P_start)
    total = int(round(steps_down + steps_iso + steps_up)) + 1
    down = table[table["leg"] == "down"]
    last = down[down["decade"] == down["decade"].min()] if len(down) else table
    per_step = float(last["cpu_seconds"].median())
    measured = float(table["cpu_seconds"].sum())
    missing = max(total - len(table), 0)
    cpu = measured + missing * per_step
    complete = bool(attrs.get("complete")) and missing == 0
    rule = (
        f"{how}={P_iso:.3g}; steps = {n}/decade x (down {steps_down / n:.2f} + isostatic"
        f" {steps_iso / n:.2f} + up {steps_up / n:.2f} decades) = {total}; CPU = the"
        f" {len(table)} measured steps + {missing} x {per_step:.3g} s (median of the last"
        " measured decade down)"
    )
    return {
        **_row(name, attrs, "full_series", table, timing, "measured" if complete else "", rule),
        "P_high": P_max,
        "P_low": low,
        "delta_z_low": 0,
        "steps": total,
        # the rate the missing steps were costed at (all steps' median where none is)
        "cpu_s_per_step_median": per_step if missing else float(table["cpu_seconds"].median()),
        "cpu_s_total": cpu,
        "status": "measured" if complete else "extrapolated",
    }
