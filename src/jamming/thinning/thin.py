"""One setting of a finished scene: its series thinned, nothing recomputed.

:func:`thin_system` turns a :class:`~jamming.thinning.scene.FinishedSystem` into what
the fits of that setting read: the ladder and force-volume tables of the kept series and
steps (a :class:`jamming.scaling.SystemData` without its angoricity) and the kept
local-pressure series (:class:`ThinnedSeries`, as the angoricity stage reads them).

How each knob (:mod:`jamming.thinning.settings`) thins:

- ``stride`` s keeps the steps with k divisible by s in every stage: their targets are
  the n_per_decade / s ladder's exactly (:func:`thinned_targets`). A force volume run
  with a cap c per Delta Z on the coarser ladder computes min(c, steps of that Delta Z
  on the coarser ladder) steps of each Delta Z; the thinned series keeps that many of
  the scene's force volumes of that Delta Z (those on the coarser ladder first). It is
  a proxy: a coarser ladder takes bigger jumps and may meet other rearrangements
  (measured once, docs/stages/thinning.md);
- ``seeds`` n keeps the first n seeds;
- ``clusters`` f keeps round(f n) clusters of every step, drawn without replacement
  from the step's own stream (fresh per step, as the stage draws its centres);
- ``fv_runs`` r: a force volume from R runs has the error e of the mean of R runs; one
  from r runs has e sqrt(R / r). The rare-event steps get Gaussian noise of SD
  e sqrt(R / r - 1) on ln V_f (exact and closed-form steps have no run noise). This is
  an emulation (the runs themselves are not in the files), valid while ln V_f of a
  mean of runs is near Gaussian;
- ``fv_per_delta_z`` c: at most c force volumes per Delta Z per series, picked as the
  stage picks them (``jamming.forcevolume.series.select_steps``).

This module must not read files or fit anything.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd

from jamming.scaling.system import SystemData
from jamming.thinning.scene import FinishedScene, FinishedSystem
from jamming.thinning.settings import Setting

__all__ = ["ThinnedSeries", "ThinnedSystem", "thin_system", "thinned_targets"]


def thinned_targets(P_start: float, n_per_decade: int, stride: int, ks) -> np.ndarray:
    """Targets of the steps a stride keeps, written as the coarser ladder writes them.

    Step k of the n_per_decade ladder with k = s j is step j of the n_per_decade / s
    ladder; ``jamming.packings.settings.LadderSettings.pressure`` gives both the same
    float (k / n and j / (n / s) are the same rational, rounded once).
    """
    if n_per_decade % stride:
        raise ValueError(f"stride={stride} does not divide n_per_decade={n_per_decade}")
    ks = np.asarray(ks, dtype=np.int64)
    kept = ks[ks % stride == 0] // stride
    coarse = n_per_decade // stride
    return np.array([P_start * 10.0 ** (int(j) / coarse) for j in kept])


@dataclasses.dataclass
class ThinnedSeries:
    """A local-pressure series with some steps or clusters left out (``.table`` k, P;
    ``.samples(k)``; ``.attrs``), as the angoricity stage reads one."""

    table: pd.DataFrame
    pi: dict[int, np.ndarray]
    attrs: dict
    path: str | None = None

    def samples(self, k: int) -> np.ndarray:
        return self.pi[int(k)]


@dataclasses.dataclass
class ThinnedSystem:
    """One (d, N) of one setting: the fits' tables and the local-pressure series."""

    data: SystemData
    localpressure: list[ThinnedSeries]
    seeds: list[int]


def _step_rng(setting: Setting, seed: int, k: int) -> np.random.Generator:
    """A stream of its own per (knob, series, step): the same thinning on every call."""
    tag = sum(ord(c) * 31**i for i, c in enumerate(setting.knob)) % 2**31
    return np.random.default_rng([tag, int(seed) & 0xFFFFFFFF, int(k) + 2**31])


def _stride_mask(ks, stride: int) -> np.ndarray:
    return np.asarray(ks, dtype=np.int64) % stride == 0


def _fv_for_stride(fv: pd.DataFrame, ladder: pd.DataFrame, stride: int, cap: int) -> pd.DataFrame:
    """The force volumes a run on the coarser ladder would have (see the module doc)."""
    on_grid = _stride_mask(fv["k"], stride)
    if not cap:
        return fv[on_grid]
    coarse = ladder[_stride_mask(ladder["k"], stride)]
    available = coarse["delta_z"].value_counts()
    keep = np.zeros(len(fv), dtype=bool)
    for value in np.unique(fv["delta_z"]):
        where = np.flatnonzero(fv["delta_z"].to_numpy() == value)
        n = min(cap, int(available.get(value, 0)))
        order = where[np.argsort(~on_grid[where], kind="stable")]
        keep[order[:n]] = True
    return fv[keep]


def _fv_fewer_runs(fv: pd.DataFrame, setting: Setting, n_runs: int, seed: int) -> pd.DataFrame:
    out = fv.copy()
    grow = math.sqrt(n_runs / setting.value - 1.0)
    values = out["log_V_f"].to_numpy(dtype=float).copy()
    errs = out["log_V_f_err"].to_numpy(dtype=float)
    rare = (out["method"] == "rare_event").to_numpy() & np.isfinite(errs)
    for i in np.flatnonzero(rare):
        values[i] += grow * errs[i] * _step_rng(setting, seed, int(out["k"].iloc[i])).normal()
    out["log_V_f"] = values
    out["log_V_f_err"] = np.where(rare, errs * math.sqrt(n_runs / setting.value), errs)
    return out


def _fv_capped(fv: pd.DataFrame, cap: int) -> pd.DataFrame:
    from jamming.forcevolume.series import select_steps

    if fv.empty:
        return fv
    dz = fv["delta_z"].to_numpy()
    keep = select_steps(dz, fv["P"].to_numpy(dtype=float), int(dz.max()), cap)
    return fv[keep]


def _localpressure(series, setting: Setting, seed: int, n_clusters: int) -> ThinnedSeries:
    table = series.table
    if setting.knob == "stride":
        table = table[_stride_mask(table["k"], int(setting.value))]
    pis = {}
    for k in table["k"].astype(int):
        values = series.samples(k)
        if setting.knob == "clusters":
            keep = int(round(setting.value * n_clusters))
            rng = _step_rng(setting, seed, k)
            values = values[np.sort(rng.choice(values.size, size=keep, replace=False))]
        pis[k] = values
    attrs = {key: v for key, v in series.attrs.items() if key != "provenance"}
    if setting.knob == "clusters":
        attrs["n_clusters"] = int(round(setting.value * n_clusters))
    return ThinnedSeries(table.reset_index(drop=True), pis, attrs, getattr(series, "path", None))


def _pooled(tables: dict[int, pd.DataFrame], columns) -> pd.DataFrame:
    frames = [t.assign(series=s)[["series", *columns]] for s, t in tables.items() if len(t)]
    if not frames:
        return pd.DataFrame({c: pd.Series(dtype=float) for c in ["series", *columns]})
    return pd.concat(frames, ignore_index=True)


def thin_system(scene: FinishedScene, system: FinishedSystem, setting: Setting) -> ThinnedSystem:
    """The series of ``system`` as ``setting`` keeps them (nothing is recomputed)."""
    seeds = system.seeds
    if setting.knob == "seeds":
        seeds = seeds[: int(setting.value)]
    ladders, fvs, failed, lps = {}, {}, {}, []
    for seed in seeds:
        ladder, fv = system.ladder[seed], system.forcevolume[seed]
        fail = system.fv_failed[seed]
        if setting.knob == "stride":
            s = int(setting.value)
            fv = _fv_for_stride(fv, ladder, s, scene.max_per_delta_z)
            ladder = ladder[_stride_mask(ladder["k"], s)]
            fail = fail[_stride_mask(fail["k"], s)] if len(fail) else fail
        elif setting.knob == "fv_runs":
            fv = _fv_fewer_runs(fv, setting, scene.n_runs, seed)
        elif setting.knob == "fv_per_delta_z":
            fv = _fv_capped(fv, int(setting.value))
        ladders[seed], fvs[seed], failed[seed] = ladder, fv, fail
        lps.append(_localpressure(system.localpressure[seed], setting, seed, scene.n_clusters))
    fv_cols = ["k", "P", "delta_z", "log_V_f"]
    failed_frames = [f.assign(series=s) for s, f in failed.items() if len(f)]
    data = SystemData(
        d=system.d,
        N=system.N,
        ladder=_pooled(ladders, ["k", "P", "delta_z"]),
        forcevolume=_pooled(fvs, fv_cols),
        fv_failed=(
            pd.concat(failed_frames, ignore_index=True)
            if failed_frames
            else pd.DataFrame(columns=["series", "k", "P", "delta_z", "note"])
        ),
        fv_empty=tuple(sorted(s for s, t in fvs.items() if t.empty)),
    )
    return ThinnedSystem(data, lps, list(seeds))
