"""A finished scene as the thinning reads it: every series of every (d, N), in memory.

:func:`load_scene` reads the per-series files of the finished stages through those
stages' own readers (``jamming.scaling.inputs`` for the ladders and the usable force
volumes, ``jamming.forcevolume.load_forcevolume`` for the error bars and methods,
``jamming.localpressure.load_samples``, and, where given, ``jamming.packings.load_series``
for the packings' recorded seconds) and groups them by the (d, N, seed) their attributes
record. Every series needs its ladder, force volume and local pressures.

This module must not thin or fit anything (:mod:`jamming.thinning.thin`,
:mod:`jamming.thinning.refit`).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from jamming.thinning.settings import SceneShape

__all__ = ["FinishedScene", "FinishedSystem", "load_scene"]

#: Columns of a force-volume table here: the scaling stage's, and what emulating fewer
#: rare-event runs needs (the recorded error of ln V_f and the method of each step).
FV_COLUMNS = ["k", "P", "delta_z", "log_V_f", "log_V_f_err", "method"]


@dataclasses.dataclass
class FinishedSystem:
    """All series of one (d, N), by seed.

    ``ladder[seed]``: k, P, delta_z of the good rigidity steps; ``forcevolume[seed]``:
    :data:`FV_COLUMNS` of the usable steps; ``fv_failed[seed]``: k, P, delta_z, note of
    the failed ones; ``localpressure[seed]``: the series (``.table`` k, P;
    ``.samples(k)``; ``.attrs``); ``seconds[stage][seed]``: k, seconds of every step a
    stage recorded (packings, rigidity, forcevolume; absent where not given).
    """

    d: int
    N: int
    ladder: dict[int, pd.DataFrame]
    forcevolume: dict[int, pd.DataFrame]
    fv_failed: dict[int, pd.DataFrame]
    localpressure: dict[int, object]
    seconds: dict[str, dict[int, pd.DataFrame]] = dataclasses.field(default_factory=dict)

    @property
    def seeds(self) -> list[int]:
        return sorted(self.ladder)


@dataclasses.dataclass
class FinishedScene:
    """The systems of a finished scene and the settings they ran with (from the files)."""

    systems: list[FinishedSystem]
    n_per_decade: int
    P_start: float
    m: int
    n_clusters: int
    n_runs: int
    max_per_delta_z: int
    max_delta_z: int
    #: The ladder settings the packings files record (P_min, P_max, isostatic_decades,
    #: ...), for the cost model; empty without packings files.
    ladder_settings: dict = dataclasses.field(default_factory=dict)

    @property
    def seeds(self) -> list[int]:
        return sorted(set().union(*(s.seeds for s in self.systems)))

    def shape(self) -> SceneShape:
        """What the knobs are checked against (:func:`jamming.thinning.settings.settings_for`)."""
        return SceneShape(
            n_per_decade=self.n_per_decade,
            n_seeds=min(len(s.seeds) for s in self.systems),
            min_steps=min(len(t) for s in self.systems for t in s.ladder.values()),
            n_clusters=self.n_clusters,
            n_runs=self.n_runs,
            max_per_delta_z=self.max_per_delta_z,
        )


def _one(values: set, what: str, paths) -> object:
    if len(values) != 1:
        raise ValueError(
            f"the finished series disagree on {what} ({sorted(values)}); thinning needs one"
            f" scene (first file: {next(iter(paths), '?')})"
        )
    return values.pop()


def _fv_settings(attrs: Mapping) -> dict:
    raw = attrs.get("settings", "{}")
    return json.loads(raw) if isinstance(raw, str) else dict(raw)


def load_scene(
    rigidity: Iterable[str | Path],
    forcevolume: Iterable[str | Path],
    localpressure: Iterable[str | Path],
    packings: Iterable[str | Path] = (),
) -> FinishedScene:
    """Read and group the finished series; ValueError naming a file that does not fit."""
    from jamming.forcevolume import load_forcevolume
    from jamming.localpressure import load_samples
    from jamming.packings import load_series
    from jamming.rigidity import load_rigidity
    from jamming.scaling.inputs import read_forcevolume, read_ladder

    rigidity, forcevolume = list(rigidity), list(forcevolume)
    localpressure, packings = list(localpressure), list(packings)
    systems: dict[tuple[int, int], FinishedSystem] = {}

    def system(d, N) -> FinishedSystem:
        return systems.setdefault((d, N), FinishedSystem(d, N, {}, {}, {}, {}, {}))

    def put(table: dict, key, value, path, what):
        if key in table:
            raise ValueError(f"{path}: a second {what} series of (d, N, seed) = {key}")
        table[key] = value

    per_decade, starts = set(), set()
    for path in rigidity:
        steps = read_ladder(path)
        loaded = load_rigidity(path)
        attrs = loaded.attrs
        per_decade.add(int(attrs["n_per_decade"]))
        starts.add(float(attrs["P_start"]))
        sysm = system(steps.d, steps.N)
        put(sysm.ladder, steps.seed, steps.table, path, "rigidity")
        full = pd.DataFrame(loaded.table)
        sysm.seconds.setdefault("rigidity", {})[steps.seed] = full[["k", "seconds"]]
    runs, caps, max_dz = set(), set(), set()
    for path in forcevolume:
        steps = read_forcevolume(path)
        series = load_forcevolume(path)
        settings = _fv_settings(series.attrs)
        runs.add(int(settings.get("n_runs", 0)))
        caps.add(int(settings.get("max_per_delta_z") or 0))
        max_dz.add(int(settings.get("max_delta_z", 0)))
        raw = series.table.set_index(pd.to_numeric(series.table["k"]).astype(int))
        table = steps.table.copy()
        ks = table["k"].astype(int)
        table["log_V_f_err"] = pd.to_numeric(raw.loc[ks, "log_V_f_err"]).to_numpy(dtype=float)
        table["method"] = raw.loc[ks, "method"].astype(str).to_numpy()
        sysm = system(steps.d, steps.N)
        put(sysm.forcevolume, steps.seed, table[FV_COLUMNS], path, "forcevolume")
        sysm.fv_failed[steps.seed] = steps.failed
        seconds = series.table[["k", "seconds"]].apply(pd.to_numeric)
        sysm.seconds.setdefault("forcevolume", {})[steps.seed] = seconds
    ms, clusters = set(), set()
    for path in localpressure:
        series = load_samples(path)
        d, N, seed = (int(series.attrs[key]) for key in ("d", "N", "seed"))
        ms.add(int(series.attrs["m"]))
        clusters.add(min(len(series.samples(int(k))) for k in series.table["k"]))
        put(system(d, N).localpressure, seed, series, path, "localpressure")
    ladder_settings: dict = {}
    for path in packings:
        series = load_series(path)
        if not ladder_settings:
            ladder_settings = dict(series.attrs.get("settings") or {})
        d, N, seed = (int(series.attrs[key]) for key in ("d", "N", "seed"))
        if (d, N) in systems:
            table = pd.DataFrame(series.table)[["k", "seconds"]]
            systems[(d, N)].seconds.setdefault("packings", {})[seed] = table
    if not systems:
        raise ValueError("no finished series given (rigidity, forcevolume, localpressure)")
    for (d, N), sysm in sorted(systems.items()):
        for name in ("forcevolume", "localpressure"):
            have = sorted(getattr(sysm, name))
            if have != sysm.seeds:
                raise ValueError(
                    f"d={d}, N={N}: {name} series of seeds {have}, but rigidity series of"
                    f" seeds {sysm.seeds}; every series needs all three stages"
                )
    return FinishedScene(
        systems=[systems[key] for key in sorted(systems)],
        n_per_decade=int(_one(per_decade, "n_per_decade", rigidity)),
        P_start=float(_one(starts, "P_start", rigidity)),
        m=int(_one(ms, "the cluster size m", localpressure)),
        n_clusters=int(min(clusters)),
        n_runs=int(_one(runs, "forcevolume n_runs", forcevolume)),
        max_per_delta_z=int(_one(caps, "forcevolume max_per_delta_z", forcevolume)),
        max_delta_z=int(_one(max_dz, "forcevolume max_delta_z", forcevolume)),
        ladder_settings=ladder_settings,
    )


def total_seconds(tables: Mapping[int, pd.DataFrame]) -> float:
    """Sum of the recorded seconds of every step of every series."""
    return float(sum(np.nansum(t["seconds"].to_numpy(dtype=float)) for t in tables.values()))
