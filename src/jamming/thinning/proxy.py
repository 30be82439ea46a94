"""The thinning proxy check: a thinned ladder against a ladder really run at that step size.

Every s-th step of an n-per-decade ladder has the targets of an n/s-per-decade ladder,
not its packings: a coarser ladder takes bigger jumps and can follow other
rearrangements. :func:`proxy_check` measures, on a system run both ways (same seeds,
same settings otherwise), whether the constants of the thinned fine scene and of the
coarse scene agree within their errors, and what the two cost as recorded in their files
(packings, rigidity, force volume: a coarse step may take more work than a fine one).

Rows: one per (n_fine -> n_coarse, d, N, constant): the thinned and the real value with
their bootstrap errors, ``z`` = difference / sqrt(err_thinned^2 + err_real^2) (the two
scenes share their seeds, so their errors are correlated and ``z`` is conservative) and
``within`` (|difference| <= that combined error). Cost rows (``constant`` = ``cost_<stage>``, d and N empty): the core-hours the files of
that stage recorded for the kept steps of the thinned and of the real run (all systems,
the start step k = 0 left out; the files record wall-clock seconds, so on a shared
machine these are noisy).

This module must not read or write files.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from jamming.thinning.refit import CONSTANTS, refit_system
from jamming.thinning.scene import FinishedScene
from jamming.thinning.settings import Setting
from jamming.thinning.thin import thin_system

__all__ = ["PROXY_COLUMNS", "proxy_check"]


def _recorded(scene: FinishedScene, thinned, stage: str, stride: int) -> float:
    """Core-hours the files of ``stage`` recorded for the kept steps, the start step
    (k = 0: jamming from random positions, the same in both runs, and in a fresh Numba
    cache also the compilation) left out."""
    total = 0.0
    for system in scene.systems:
        ts = thinned[(system.d, system.N)]
        for seed, table in system.seconds.get(stage, {}).items():
            ks = table["k"].to_numpy(dtype=np.int64)
            keep = (ks % stride == 0) & (ks != 0)
            if stage == "forcevolume":
                fv = ts.data.forcevolume
                keep &= np.isin(ks, fv.loc[fv["series"] == seed, "k"].astype(int).to_numpy())
            total += float(np.nansum(table["seconds"].to_numpy(dtype=float)[keep]))
    return total / 3600.0


PROXY_COLUMNS = [
    "n_fine", "n_coarse", "d", "N", "n_series", "constant", "thinned", "thinned_err",
    "real", "real_err", "z", "within",
]  # fmt: skip


def proxy_check(
    fine: FinishedScene, coarse: FinishedScene, fit_options, angoricity_settings
) -> pd.DataFrame:
    """Constants of ``fine`` thinned to ``coarse``'s steps per decade against ``coarse``'s."""
    if fine.n_per_decade % coarse.n_per_decade:
        raise ValueError(
            f"the coarse scene's n_per_decade={coarse.n_per_decade} does not divide the fine"
            f" scene's {fine.n_per_decade}: no stride thins one into the other"
        )
    if fine.P_start != coarse.P_start:
        raise ValueError(
            f"P_start differs (fine {fine.P_start}, coarse {coarse.P_start}): the ladders"
            " share no targets"
        )
    stride = fine.n_per_decade // coarse.n_per_decade
    thinned_setting = Setting("stride", stride) if stride > 1 else Setting("full")
    fine_sys = {(s.d, s.N): s for s in fine.systems}
    rows = []
    thinned_all, real_all = {}, {}
    for system in coarse.systems:
        key = (system.d, system.N)
        if key not in fine_sys:
            raise ValueError(f"d={key[0]}, N={key[1]} is in the coarse scene only")
        seeds = sorted(set(system.seeds) & set(fine_sys[key].seeds))
        if seeds != system.seeds or seeds != fine_sys[key].seeds:
            raise ValueError(
                f"d={key[0]}, N={key[1]}: the two scenes must have the same seeds (fine"
                f" {fine_sys[key].seeds}, coarse {system.seeds})"
            )
        thinned = thin_system(fine, fine_sys[key], thinned_setting)
        real = thin_system(coarse, system, Setting("full"))
        thinned_all[key], real_all[key] = thinned, real
        a = refit_system(thinned, fit_options, angoricity_settings)
        b = refit_system(real, fit_options, angoricity_settings)
        for name in CONSTANTS:
            diff = a[name] - b[name]
            err = math.hypot(a[f"{name}_err"], b[f"{name}_err"])
            z = diff / err if np.isfinite(err) and err > 0 else math.nan
            rows.append(
                {
                    "n_fine": fine.n_per_decade,
                    "n_coarse": coarse.n_per_decade,
                    "d": key[0],
                    "N": key[1],
                    "n_series": len(seeds),
                    "constant": name,
                    "thinned": a[name],
                    "thinned_err": a[f"{name}_err"],
                    "real": b[name],
                    "real_err": b[f"{name}_err"],
                    "z": z,
                    "within": float(abs(z) <= 1.0) if np.isfinite(z) else math.nan,
                }  # fmt: skip
            )
    for stage in ("packings", "rigidity", "forcevolume"):
        rows.append(
            {
                "n_fine": fine.n_per_decade,
                "n_coarse": coarse.n_per_decade,
                "d": math.nan,
                "N": math.nan,
                "n_series": len(coarse.seeds),
                "constant": f"cost_{stage}",
                "thinned": _recorded(fine, thinned_all, stage, stride),
                "thinned_err": math.nan,
                "real": _recorded(coarse, real_all, stage, 1),
                "real_err": math.nan,
                "z": math.nan,
                "within": math.nan,
            }  # fmt: skip
        )
    return pd.DataFrame(rows, columns=PROXY_COLUMNS)
