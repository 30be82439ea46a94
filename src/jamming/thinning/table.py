"""The work-precision table of a finished scene, and the cheapest setting per constant.

:func:`work_precision` thins the scene to every setting (:mod:`jamming.thinning.settings`),
refits the constants of every (d, N) (:mod:`jamming.thinning.refit`) and prices the
setting (:mod:`jamming.thinning.cost`). Its table is long: one row per setting, (d, N)
and constant, columns :data:`COLUMNS`. :func:`cheapest` reads it: for every constant and
knob, the cheapest setting whose value stays within the full setting's error bar in
every (d, N) (and ``knob = any``: over all knobs); cheapest by the cost model, ties by
the recorded cost.

One knob at a time: the table does not say what two knobs turned down together give.

This module must not read or write files (:mod:`jamming.commands.thinning` does).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import pandas as pd

from jamming.thinning.cost import scene_config, setting_cost
from jamming.thinning.refit import CONSTANTS, refit_system, shifts
from jamming.thinning.scene import FinishedScene
from jamming.thinning.settings import Setting
from jamming.thinning.thin import thin_system

__all__ = ["CHEAPEST_COLUMNS", "COLUMNS", "cheapest", "summary", "work_precision"]

COLUMNS = [
    "knob", "knob_value", "setting", "d", "N", "n_series", "constant", "estimate", "err",
    "status", "full", "full_err", "shift", "shift_over_err", "err_ratio", "within",
    "core_hours", "cost_fraction", "core_hours_measured", "cost_basis",
]  # fmt: skip
CHEAPEST_COLUMNS = [
    "constant", "knob", "setting", "core_hours", "cost_fraction", "core_hours_measured",
    "max_shift_over_err",
    "max_err_ratio", "n_systems", "note",
]  # fmt: skip


def work_precision(
    scene: FinishedScene,
    settings: Sequence[Setting],
    fit_options,
    angoricity_settings,
    log: Callable[[str], None] | None = None,
) -> pd.DataFrame:
    """The long table (:data:`COLUMNS`); ``settings[0]`` must be the full setting."""
    if not settings or settings[0].knob != "full":
        raise ValueError("the first setting must be the full one (the reference of every shift)")
    base = scene_config(scene)
    rows, full_rows, full_cost = [], {}, math.nan
    for setting in settings:
        thinned = {(s.d, s.N): thin_system(scene, s, setting) for s in scene.systems}
        cost = setting_cost(scene, setting, thinned, base)
        if setting.knob == "full":
            full_cost = cost["core_hours"]
        for key, ts in thinned.items():
            row = refit_system(ts, fit_options, angoricity_settings)
            if setting.knob == "full":
                full_rows[key] = row
            diff = shifts(row, full_rows[key])
            for name in CONSTANTS:
                rows.append(
                    {
                        "knob": setting.knob,
                        "knob_value": math.nan if setting.value is None else setting.value,
                        "setting": setting.label,
                        "d": key[0],
                        "N": key[1],
                        "n_series": row["n_series"],
                        "constant": name,
                        "estimate": row[name],
                        "err": row[f"{name}_err"],
                        "status": row[f"{name}_status"],
                        "full": full_rows[key][name],
                        "full_err": full_rows[key][f"{name}_err"],
                        "shift": diff[f"{name}_shift"],
                        "shift_over_err": diff[f"{name}_shift_over_err"],
                        "err_ratio": diff[f"{name}_err_ratio"],
                        "within": diff[f"{name}_within"],
                        "core_hours": cost["core_hours"],
                        "cost_fraction": cost["core_hours"] / full_cost,
                        "core_hours_measured": cost["core_hours_measured"],
                        "cost_basis": cost["cost_basis"],
                    }
                )
        if log is not None:
            log(f"thinning: {setting.label}: {cost['core_hours']:.3g} core-hours (model)")
    return pd.DataFrame(rows, columns=COLUMNS)


def _cost_key(item) -> tuple[float, float, bool]:
    """Cheapest first by the cost model, ties (a model without a term for the knob) by
    the recorded cost, and the full setting last among equals."""
    label, group = item
    return (
        float(group["core_hours"].iloc[0]),
        float(group["core_hours_measured"].iloc[0]),
        label == "full",
    )


def _qualifies(group: pd.DataFrame) -> bool:
    return bool(len(group)) and bool(np.all(group["within"].to_numpy(dtype=float) == 1.0))


def cheapest(table: pd.DataFrame) -> pd.DataFrame:
    """Per constant and knob (and ``any``): the cheapest setting within the full error bar."""
    out = []
    n_systems = table.groupby(["d", "N"]).ngroups
    for name in CONSTANTS:
        mine = table[table["constant"] == name]
        full = mine[mine["knob"] == "full"]
        if full.empty:
            continue
        knobs = [k for k in pd.unique(mine["knob"]) if k != "full"]
        for knob in [*knobs, "any"]:
            pool = mine if knob == "any" else mine[mine["knob"].isin([knob, "full"])]
            best, note = None, ""
            for label, group in sorted(pool.groupby("setting"), key=_cost_key):
                if label == "full" or _qualifies(group):
                    best = group
                    break
            if best is None or best["setting"].iloc[0] == "full":
                note = "no thinner setting stays within the full error bar in every (d, N)"
                best = full
            if not np.isfinite(full["full_err"].to_numpy(dtype=float)).all():
                note = "the full setting has no error bar in some (d, N): nothing to compare"
            out.append(
                {
                    "constant": name,
                    "knob": knob,
                    "setting": best["setting"].iloc[0],
                    "core_hours": best["core_hours"].iloc[0],
                    "cost_fraction": best["cost_fraction"].iloc[0],
                    "core_hours_measured": best["core_hours_measured"].iloc[0],
                    "max_shift_over_err": float(np.nanmax(best["shift_over_err"]))
                    if np.isfinite(best["shift_over_err"]).any()
                    else math.nan,
                    "max_err_ratio": float(np.nanmax(best["err_ratio"]))
                    if np.isfinite(best["err_ratio"]).any()
                    else math.nan,
                    "n_systems": n_systems,
                    "note": note,
                }
            )
    return pd.DataFrame(out, columns=CHEAPEST_COLUMNS)


def summary(table: pd.DataFrame) -> pd.DataFrame:
    """One row per setting: its cost, and per constant the largest |shift| / full error
    over the (d, N) (NaN where some (d, N) could not be fitted), the largest error ratio
    and how many (d, N, constant) could not be fitted."""
    rows = []
    for label, group in table.groupby("setting", sort=False):
        row = {
            "knob": group["knob"].iloc[0],
            "setting": label,
            "core_hours": group["core_hours"].iloc[0],
            "cost_fraction": group["cost_fraction"].iloc[0],
            "core_hours_measured": group["core_hours_measured"].iloc[0],
        }
        for name in CONSTANTS:
            values = group.loc[group["constant"] == name, "shift_over_err"].to_numpy(dtype=float)
            row[name] = float(values.max()) if np.isfinite(values).all() else math.nan
        ratios = group["err_ratio"].to_numpy(dtype=float)
        row["max_err_ratio"] = float(np.nanmax(ratios)) if np.isfinite(ratios).any() else math.nan
        row["not_fitted"] = int((~np.isfinite(group["estimate"].to_numpy(dtype=float))).sum())
        rows.append(row)
    return pd.DataFrame(rows)
