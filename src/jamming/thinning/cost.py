"""What a setting costs, in core-hours: by the cost model, and as the finished files recorded.

``core_hours``: :func:`jamming.cluster.scene_estimate` (summed over its stages) of the
scene as the setting would run it (:func:`setting_config`: n_per_decade / s, the kept
seeds, the fewer clusters, runs or force volumes). Where the cost model has no term for a
knob (its estimate of the stage the knob acts on does not move with it), the stage's
modelled cost is scaled by the fraction of that stage's work the setting keeps, and
``cost_basis`` says so:

- ``clusters`` f: the local-pressure stage x f (the k-nearest-neighbour query per
  cluster is its work; the per-step contact list is not, so this is the most it saves);
- ``fv_runs`` r: the force-volume stage x the recorded seconds of its steps with the
  rare-event steps' share scaled by (r + 1) / (R + 1) (R runs and a pilot run);
- ``fv_per_delta_z`` c: the force-volume stage x the recorded seconds of the kept steps
  over all.

``core_hours_measured``: the sum of the seconds the packings, rigidity and force-volume
files recorded for the kept steps of the kept series (the local pressures and the
angoricity record none); a coarser ladder's packings take bigger jumps, so for a stride
this is a lower bound of a real run's cost.

This module must not read files or fit anything; it calls the cost model's public
functions and never changes them.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from jamming.thinning.scene import FinishedScene
from jamming.thinning.settings import Setting
from jamming.thinning.thin import ThinnedSystem

__all__ = ["scene_config", "setting_config", "setting_cost"]

#: The stage whose cost each knob changes, where the cost model may lack a term for it.
KNOB_STAGE = {
    "clusters": "localpressure",
    "fv_runs": "forcevolume",
    "fv_per_delta_z": "forcevolume",
}


def scene_config(scene: FinishedScene) -> dict[str, Any]:
    """The finished scene as a config for the cost model: the schema's defaults, the
    ladder settings its packings files record, and what its other files say."""
    from jamming.config import section_defaults

    packing = section_defaults("packing")
    # the settings the packings ran with (P_min, isostatic_decades, ...), where recorded
    packing.update({k: v for k, v in scene.ladder_settings.items() if k in packing})
    top = max(int(t["k"].max()) for s in scene.systems for t in s.ladder.values())
    packing.update(
        P_start=scene.P_start,
        P_max=scene.P_start * 10.0 ** (top / scene.n_per_decade),
        n_per_decade=scene.n_per_decade,
    )
    forcevolume = section_defaults("forcevolume")
    forcevolume.update(
        n_runs=scene.n_runs,
        max_per_delta_z=scene.max_per_delta_z,
        max_delta_z=scene.max_delta_z,
    )
    localpressure = section_defaults("localpressure")
    localpressure.update(m=scene.m, n_clusters=scene.n_clusters)
    return {
        "systems": [{"d": s.d, "N": s.N} for s in scene.systems],
        "seeds": scene.seeds,
        "packing": packing,
        "forcevolume": forcevolume,
        "localpressure": localpressure,
    }


def setting_config(base: Mapping[str, Any], setting: Setting) -> dict[str, Any]:
    """``base`` as ``setting`` would run it."""
    config = copy.deepcopy(dict(base))
    if setting.knob == "stride":
        config["packing"]["n_per_decade"] = config["packing"]["n_per_decade"] // setting.value
    elif setting.knob == "seeds":
        config["seeds"] = list(config["seeds"])[: int(setting.value)]
    elif setting.knob == "clusters":
        n = config["localpressure"]["n_clusters"]
        config["localpressure"]["n_clusters"] = int(round(setting.value * n))
    elif setting.knob == "fv_runs":
        config["forcevolume"]["n_runs"] = int(setting.value)
    elif setting.knob == "fv_per_delta_z":
        config["forcevolume"]["max_per_delta_z"] = int(setting.value)
    return config


def _model(config) -> dict[str, float]:
    from jamming.cluster import scene_estimate

    return {stage: row["core_hours"] for stage, row in scene_estimate(config).items()}


def _measured(scene, thinned: Mapping[tuple[int, int], ThinnedSystem], setting) -> dict:
    """Recorded seconds of the kept steps, by stage, and the forcevolume fraction kept."""
    out = {"packings": 0.0, "rigidity": 0.0, "forcevolume": 0.0}
    fv_all = 0.0
    for system in scene.systems:
        ts = thinned[(system.d, system.N)]
        for stage, tables in system.seconds.items():
            for seed, table in tables.items():
                secs = table["seconds"].to_numpy(dtype=float)
                ks = table["k"].to_numpy(dtype=np.int64)
                if stage == "forcevolume":
                    fv_all += float(np.nansum(secs))
                if seed not in ts.seeds:
                    continue
                if stage == "forcevolume":
                    fv = ts.data.forcevolume
                    failed = ts.data.fv_failed
                    kept = set(fv.loc[fv["series"] == seed, "k"].astype(int))
                    if len(failed):
                        kept |= set(failed.loc[failed["series"] == seed, "k"].astype(int))
                    mask = np.isin(ks, sorted(kept))
                    if setting.knob == "fv_runs":
                        src = system.forcevolume[seed]
                        rare = set(src.loc[src["method"] == "rare_event", "k"].astype(int))
                        scale = (setting.value + 1) / (scene.n_runs + 1)
                        secs = np.where(np.isin(ks, sorted(rare)), secs * scale, secs)
                elif setting.knob == "stride":
                    mask = ks % int(setting.value) == 0
                else:
                    mask = np.ones(ks.size, dtype=bool)
                out[stage] += float(np.nansum(secs[mask]))
    out["forcevolume_all"] = fv_all
    return out


def setting_cost(
    scene: FinishedScene,
    setting: Setting,
    thinned: Mapping[tuple[int, int], ThinnedSystem],
    base_config: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """``core_hours`` (model), ``cost_basis``, ``core_hours_measured`` of one setting."""
    base = base_config or scene_config(scene)
    full = _model(base)
    mine = _model(setting_config(base, setting))
    measured = _measured(scene, thinned, setting)
    basis = "cost model"
    stage = KNOB_STAGE.get(setting.knob)
    if stage is not None and math.isclose(mine[stage], full[stage], rel_tol=1e-12):
        if setting.knob == "clusters":
            fraction = float(setting.value)
        else:
            total = measured["forcevolume_all"]
            fraction = measured["forcevolume"] / total if total > 0 else 1.0
        mine[stage] = full[stage] * fraction
        basis = f"cost model, {stage} x {fraction:.3g} (no {setting.knob} term in the model)"
    recorded = sum(measured[s] for s in ("packings", "rigidity", "forcevolume"))
    return {
        "core_hours": float(sum(mine.values())),
        "cost_basis": basis,
        "core_hours_measured": recorded / 3600.0,
    }
