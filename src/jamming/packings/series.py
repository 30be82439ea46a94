"""The packings series file of one (d, N, seed) ladder: its writer and its reader.

Kind ``packings_series``, at ``results/packings/d{d}/N{N}/seed{seed}.h5`` (layout:
docs/contracts.md). Root attributes: provenance, ``d``, ``N``, ``seed``, the ladder
settings (one attribute per settings key that the readers use, and all of them as
canonical JSON in ``settings``), ``complete``, ``low_end`` with ``low_end_reason``,
``P_low``, ``P_isostatic`` and ``k_isostatic``. One group ``steps/k{k:+05d}`` per
ladder step (datasets ``positions``, ``positions_lo``, ``diameters``; the scalars of
:data:`SCALAR_FIELDS` as attributes), a ``table`` of the scalars, one row per step,
and an ``events`` table (:data:`EVENT_FIELDS`): the re-jams, and the changes of the
contact network below the first isostatic step.

What a file is about is read from its attributes, never from its path.

This module must not run the ladder or compute anything from the packings.
"""

from __future__ import annotations

import json
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from jamming.io import (
    FileFormatError,
    canonical_json,
    hdf5_atomic,
    open_hdf5,
    read_hdf5_provenance,
    require_finite,
)
from jamming.packings.minimize import extended_positions

__all__ = [
    "EVENT_FIELDS",
    "KIND",
    "PackingSeries",
    "SCALAR_FIELDS",
    "events_table",
    "load_series",
    "step_name",
    "write_series",
]

KIND = "packings_series"
ARRAY_FIELDS = ("positions", "positions_lo", "diameters")
SCALAR_FIELDS = (
    ("k", np.int64),
    ("box_length", np.float64),
    ("P_target", np.float64),
    ("P", np.float64),
    ("p_ohern", np.float64),
    ("phi", np.float64),
    ("energy", np.float64),
    ("residual", np.float64),
    ("n_stable", np.int64),
    ("n_contacts", np.int64),
    ("delta_z", np.int64),
    ("fire_iterations", np.int64),
    ("newton_iterations", np.int64),
    ("seconds", np.float64),
    ("adjustments", np.int64),
    ("dP_dphi", np.float64),
    ("pair_evaluations", np.int64),
    ("cpu_seconds", np.float64),
    ("factorizations", np.int64),
    ("fire_fallback", np.int64),
    ("rejams", np.int64),
    ("phi_unjammed", np.float64),
    ("contacts_opened", np.int64),
    ("contacts_closed", np.int64),
    ("saddle_escapes", np.int64),
    ("negative_modes", np.int64),
)
# fields a step saved before they were recorded (a resumed store) is written with
UNRECORDED = {"saddle_escapes": -1, "negative_modes": -1}
# one row per event on the way down, at step k (from step k + 1, the one above it)
EVENT_FIELDS = (
    ("k", np.int64),
    ("kind", "S16"),  # "rejam" or "network_change"
    ("P_target", np.float64),
    ("phi_before", np.float64),  # phi of step k + 1
    ("phi_unjammed", np.float64),  # where the decompression unjammed (NaN: it did not)
    ("phi_after", np.float64),  # phi of step k
    ("phi_jump", np.float64),  # phi_after - phi_before
    ("delta_z_before", np.int64),
    ("delta_z_after", np.int64),
    ("contacts_opened", np.int64),
    ("contacts_closed", np.int64),
)
# settings copied to root attributes, one each (the readers of later stages use them)
SETTINGS_ATTRS = (
    "d",
    "N",
    "seed",
    "P_start",
    "n_per_decade",
    "convention",
    "P_max",
    "P_min",
    "P_floor",
    "isostatic_decades",
    "P_tolerance",
    "residual_tolerance",
    "protocol",
    "stop_delta_z",
)


def step_name(k: int) -> str:
    """Group name of ladder step k (k+0003, k-0012); later stages use the same names."""
    return f"k{int(k):+05d}"


def _write_step_group(group, step: dict) -> None:
    for name in ARRAY_FIELDS:
        data = np.asarray(step[name], dtype=np.float64)
        group.create_dataset(
            name, data=data, chunks=True, compression="gzip", compression_opts=4, shuffle=True
        )
    for name, _ in SCALAR_FIELDS:
        group.attrs[name] = step[name]


def _read_step_group(group) -> dict:
    step = {name: group.attrs[name].item() for name, _ in SCALAR_FIELDS if name in group.attrs}
    for name in ARRAY_FIELDS:
        step[name] = group[name][()]
    return step


def events_table(steps: list[dict], k_isostatic: int | None) -> np.ndarray:
    """The events of the way down: every step that re-jammed, and every step below the
    first isostatic one (``k_isostatic``) whose stable contacts differ from the step's
    above it."""
    by_k = {step["k"]: step for step in steps}
    rows = []
    for k in sorted(by_k):
        step, above = by_k[k], by_k.get(k + 1)
        if k >= 0 or above is None:
            continue
        changed = step["contacts_opened"] + step["contacts_closed"] > 0
        if step["rejams"] > 0:
            kind = "rejam"
        elif k_isostatic is not None and k < k_isostatic and changed:
            kind = "network_change"
        else:
            continue
        rows.append(
            (
                k,
                kind.encode(),
                step["P_target"],
                above["phi"],
                step["phi_unjammed"],
                step["phi"],
                step["phi"] - above["phi"],
                above["delta_z"],
                step["delta_z"],
                step["contacts_opened"],
                step["contacts_closed"],
            )
        )
    return np.array(rows, dtype=list(EVENT_FIELDS))


def write_series(settings, out: str | Path, steps: list[dict], record, low: dict) -> Path:
    """Write the series file atomically; ``settings`` is a LadderSettings, ``low`` the
    low end the ladder reached (``low_end``, ``reason``, ``P_low``, ``k_isostatic``)."""
    out = Path(out)
    steps = [{**UNRECORDED, **step} for step in steps]
    table = np.zeros(len(steps), dtype=list(SCALAR_FIELDS))
    by_k = {step["k"]: step for step in steps}
    k_iso = low.get("k_isostatic")
    with hdf5_atomic(out, KIND, record) as f:
        for key in SETTINGS_ATTRS:
            if getattr(settings, key) is not None:
                f.attrs[key] = getattr(settings, key)
        f.attrs["settings"] = canonical_json(settings.as_dict())
        f.attrs["complete"] = low["low_end"] in ("P_min", "delta_z")
        f.attrs["low_end"] = low["low_end"]
        f.attrs["low_end_reason"] = low.get("reason", "")
        f.attrs["P_low"] = float(low["P_low"])
        # the first step with Delta Z = 0 on the way down (no attribute k_isostatic and
        # P_isostatic NaN where the way down ended before one)
        f.attrs["P_isostatic"] = float(by_k[k_iso]["P"]) if k_iso in by_k else np.nan
        if k_iso in by_k:
            f.attrs["k_isostatic"] = int(k_iso)
        group = f.create_group("steps")
        for row, step in enumerate(steps):
            _write_step_group(group.create_group(step_name(step["k"])), step)
            for name, _ in SCALAR_FIELDS:
                table[row][name] = step[name]
        f.create_dataset("table", data=table, chunks=True, compression="gzip", compression_opts=4)
        f.create_dataset("events", data=events_table(steps, k_iso))
    return out


def _open(path: Path):
    return open_hdf5(path, KIND)


@contextmanager
def _layout(path: Path, what: str):
    """A missing group, dataset or attribute (a file of the right kind but not written
    by :func:`write_series`) as a one-line FileFormatError naming the file."""
    try:
        yield
    except KeyError as exc:
        raise FileFormatError(
            f"{path}: {what}: missing {exc.args[0] if exc.args else 'entry'}; not a packings"
            " series as write_series lays it out (rerun the packings stage)"
        ) from None


def _checked_step(path: Path, k: int, step: dict) -> dict:
    """``step`` with its arrays and box length checked finite (naming file and step)."""
    for name in ARRAY_FIELDS:
        if name in step:
            step[name] = require_finite(step[name], path, f"{name} of ladder step k={k}")
    if "box_length" in step:
        box = float(require_finite(step["box_length"], path, f"box_length of ladder step k={k}"))
        step["box_length"] = box
    return step


def _plain(value):
    if isinstance(value, bytes):
        return value.decode()
    return value.item() if hasattr(value, "item") else value


class PackingSeries:
    """A packings series file: ``.path``, ``.attrs``, ``.table`` (sorted by P), ``.events``
    (one row per event of the way down, :data:`EVENT_FIELDS`), ``.ks``,
    ``.packing(k)``, ``.packing_extended(k)``, ``.step(k)`` (every field of step k,
    ``positions_lo`` included).

    ``.attrs`` holds every root attribute (d, N, seed, the settings keys, complete,
    low_end, provenance_*) and, parsed, ``settings`` (the ladder settings) and
    ``provenance`` (the provenance record).
    """

    def __init__(self, path: str | Path):
        import pandas as pd

        self.path = Path(path)
        with _open(self.path) as f, _layout(self.path, "reading the step table"):
            self.attrs = {key: _plain(value) for key, value in f.attrs.items()}
            self.attrs["provenance"] = read_hdf5_provenance(f)
            table = f["table"][()]
            events = f["events"][()] if "events" in f else np.zeros(0, dtype=list(EVENT_FIELDS))
            if "k" not in (table.dtype.names or ()):
                raise KeyError("the column k of the step table")
        self.attrs["settings"] = self._settings()
        self.table = pd.DataFrame(table).sort_values("P").reset_index(drop=True)
        self.events = pd.DataFrame(events)
        if len(self.events):
            self.events["kind"] = self.events["kind"].str.decode("ascii")

    def _settings(self) -> dict:
        if isinstance(self.attrs.get("settings"), str):
            return json.loads(self.attrs["settings"])
        # files of the earlier kind: the full settings are in the provenance record
        saved = self.attrs["provenance"].get("ladder_settings")
        if saved:
            return json.loads(saved)
        return {key: self.attrs[key] for key in SETTINGS_ATTRS if key in self.attrs}

    @property
    def ks(self) -> list[int]:
        return [int(k) for k in self.table["k"]]

    def _group(self, f, k: int):
        name = step_name(int(k))
        with _layout(self.path, f"reading ladder step k={k}"):
            steps = f["steps"]
        if name not in steps:
            raise KeyError(f"{self.path}: no ladder step k={k} (steps: {sorted(self.ks)})")
        return steps[name]

    def _arrays(self, k: int, names) -> dict:
        with _open(self.path) as f:
            g = self._group(f, k)  # a step not in the file: KeyError
            with _layout(self.path, f"reading ladder step k={k}"):
                step = {name: g[name][()] for name in names}
                step["box_length"] = g.attrs["box_length"]
        return _checked_step(self.path, k, step)

    def packing(self, k: int) -> tuple[np.ndarray, np.ndarray, float]:
        """(positions (N, d) float64, diameters (N,), box_length) of step k."""
        step = self._arrays(k, ("positions", "diameters"))
        return step["positions"], step["diameters"], step["box_length"]

    def packing_extended(self, k: int) -> tuple[np.ndarray, np.ndarray, float]:
        """As :meth:`packing`, positions as longdouble positions + positions_lo.

        Rounded to longdouble (64-bit mantissa on x86) that is ~1e-19 L, enough for
        force balance to ~1e-12 at P >= 1e-6; the exact double-double pair is in
        :meth:`step` and :func:`jamming.packings.minimize.contact_forces` uses it.
        """
        step = self._arrays(k, ("positions", "positions_lo", "diameters"))
        x = extended_positions(step["positions"], step["positions_lo"])
        return x, step["diameters"], step["box_length"]

    def step(self, k: int) -> dict:
        with _open(self.path) as f:
            g = self._group(f, k)
            with _layout(self.path, f"reading ladder step k={k}"):
                step = _read_step_group(g)
        return _checked_step(self.path, k, step)


def load_series(path: str | Path) -> PackingSeries:
    """Read a packings series file (raises FileFormatError for a foreign file)."""
    return PackingSeries(path)
