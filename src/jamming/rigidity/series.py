"""The rigidity stage over a ladder: one analysis per step, the ``rigidity_series`` file.

:func:`analyze_series` runs :func:`jamming.rigidity.analysis.analyze` on every step of a
packings series, saving each finished step in the one step store of the workflow
(``jamming.io.store.StepStore``), and writes the ``rigidity_series`` HDF5 file of
docs/contracts.md once every step is done; :func:`load_rigidity` reads it back.

What each step gets (docs/stages/rigidity.md, "Where the basis and the rank are
computed"): the Delta Z counting and the f* checks everywhere; the SSS basis F at the
*basis steps*, those that ``jamming.forcevolume.series.select_steps(delta_z, P,
sss_max_delta_z, sss_max_per_delta_z)`` picks (cap 0: every step with 0 <= Delta Z <=
sss_max_delta_z), the same choice the force volume stage makes with the same cap; rank(R)
and the smallest singular values (the factorisation of K) at the basis steps and at every
step with k % ``rank_every`` == 0; the counting alone (``analyze(..., rank=False)``:
method "counting", rank -1) at the other steps. The basis steps depend on the Delta Z of
every step, so a first pass counts every step (and saves the steps that are counting-only
whatever the choice), a second one analyses the rest. With the defaults (cap 0,
rank_every 1) every step gets the one full analysis it got before.

A rerun resumes from the saved steps when it has the same settings (``sss_max_delta_z``,
``sss_max_per_delta_z``, ``rank_every``, ``method``, ``factorization``, the rank
tolerance, and the identity of the input packings series: every attribute of that file,
its provenance included); the first pass counts the unsaved steps again (cheap), a saved
step is never recomputed. Other settings are refused with the keys that differ;
``resume=False`` (``--no-resume``) starts afresh.

This module must not analyse a packing itself (``jamming.rigidity.analysis``) or read
anything about the series from its path: d, N and seed come from the input file's
attributes.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jamming.io import StepStore, hdf5_atomic, open_hdf5
from jamming.rigidity.analysis import RigidityResult, analyze
from jamming.rigidity.kernel import DEFAULT_FACTORIZATION, FACTORIZATIONS, RANK_RTOL, choose_method

KIND = "rigidity_series"

# Scalar per-step fields: attributes of each step group and columns of the `table` dataset.
TABLE_FIELDS: list[tuple[str, str]] = [
    ("k", "i8"),
    ("P", "f8"),
    ("n_stable", "i8"),
    ("n_contacts", "i8"),
    ("delta_z", "i8"),
    ("dz", "f8"),
    ("rank", "i8"),
    ("n_sss", "i8"),
    ("has_sss", "?"),
    ("sigma_min", "f8"),
    ("sigma_zero_max", "f8"),
    ("sss_gap", "f8"),
    ("force_balance", "f8"),
    ("span_error", "f8"),
    ("sss_residual", "f8"),
    ("orthonormality_error", "f8"),
    ("min_force", "f8"),
    ("seconds", "f8"),
]
STRING_FIELDS = ("method", "flag")
# Datasets of each step group; ``sss`` only where the basis was stored.
ARRAY_FIELDS = ("stable", "contacts", "forces", "singular_values", "sss")
# Root attributes copied from the packings series: what the file is about.
REQUIRED_SERIES_ATTRS = ("d", "N", "seed")
COPIED_SERIES_ATTRS = REQUIRED_SERIES_ATTRS + ("convention", "complete", "P_start", "n_per_decade")


def step_name(k: int) -> str:
    """Group name of ladder step k, the same as in the packings series (k+0003, k-0012)."""
    return f"k{int(k):+05d}"


def step_record(result: RigidityResult, k: int, P: float, seconds: float) -> dict[str, Any]:
    """The scalar fields of one step (attributes and table row)."""
    c = result.checks
    return {
        "k": int(k),
        "P": float(P),
        "n_stable": result.n_stable,
        "n_contacts": result.n_contacts,
        "delta_z": result.delta_z,
        "dz": result.dz,
        "rank": result.rank,
        "n_sss": result.n_sss,
        "has_sss": result.sss is not None and result.counting_ok,
        "sigma_min": result.sigma_min,
        "sigma_zero_max": result.sigma_zero_max,
        "sss_gap": result.sss_gap,
        "force_balance": c.get("force_balance", math.nan),
        "span_error": c.get("span_error", math.nan),
        "sss_residual": c.get("sss_residual", math.nan),
        "orthonormality_error": c.get("orthonormality_error", math.nan),
        "min_force": c.get("min_force", math.nan),
        "seconds": float(seconds),
        "method": result.method,
        "flag": result.flag,
    }


def step_fields(result: RigidityResult, record: Mapping[str, Any]) -> dict[str, Any]:
    """Everything stored for one step: the scalars of ``record`` and the arrays."""
    return {
        **record,
        "stable": result.stable,
        "contacts": result.contacts.astype(np.int64).reshape(-1, 2),
        "forces": result.forces,
        "singular_values": result.singular_values,
        "sss": result.sss if record["has_sss"] else None,
    }


def write_step(group, step: Mapping[str, Any]) -> None:
    """One step (as :func:`step_fields` makes it) into an empty HDF5 group."""
    for name in ARRAY_FIELDS:
        if step.get(name) is not None:
            group.create_dataset(name, data=step[name])
    for key, value in step.items():
        if key not in ARRAY_FIELDS:
            group.attrs[key] = value


def _table_array(records: list[Mapping[str, Any]]) -> np.ndarray:
    import h5py

    dtype = np.dtype(TABLE_FIELDS + [(name, h5py.string_dtype()) for name in STRING_FIELDS])
    table = np.zeros(len(records), dtype=dtype)
    for row, rec in zip(table, records, strict=True):
        for name in dtype.names:
            row[name] = rec[name]
    return table


def _read_attrs(group) -> dict[str, Any]:
    out = {}
    for key, value in group.attrs.items():
        if isinstance(value, bytes):
            value = value.decode()
        elif isinstance(value, np.generic):
            value = value.item()
        out[key] = value
    return out


def store_settings(
    series,
    sss_max_delta_z: int,
    method: str,
    factorization: str = DEFAULT_FACTORIZATION,
    sss_max_per_delta_z: int = 0,
    rank_every: int = 1,
) -> dict[str, Any]:
    """What the saved steps depend on: the options and the input file's identity.

    Every attribute of the packings series (its settings and provenance) is one key
    ``packings.<name>``, so that a refusal names the attribute that differs.
    """
    settings: dict[str, Any] = {
        "sss_max_delta_z": int(sss_max_delta_z),
        "sss_max_per_delta_z": int(sss_max_per_delta_z),
        "rank_every": int(rank_every),
        "method": method,
        "factorization": factorization,
        "rank_rtol": RANK_RTOL,
    }
    for key, value in dict(series.attrs).items():
        settings[f"packings.{key}"] = value
    return settings


def _log_step(log, k: int, step: Mapping[str, Any], result: RigidityResult) -> None:
    rank = result.rank if result.has_rank else "- (counting only)"
    log(
        f"step {step_name(k)}: P={step['P']:.4g} N_stable={result.n_stable}"
        f" N_contacts={result.n_contacts} Delta Z={result.delta_z} rank={rank}"
        f" sss={'yes' if step['has_sss'] else 'no'} gap={result.sss_gap:.3g}"
        f" {step['seconds']:.2f}s" + (f" FLAG: {result.flag}" if result.flag else "")
    )


def _check_int(name: str, value, lowest: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if int(value) < lowest:
        raise ValueError(f"{name} must be >= {lowest}, got {value!r}")
    return int(value)


def is_rank_step(k: int, rank_every: int) -> bool:
    """Whether ladder step k gets rank(R) whatever the basis choice: k % rank_every == 0."""
    return int(k) % int(rank_every) == 0


def basis_covers(rigidity_cap: int, forcevolume_cap: int | None) -> bool:
    """Whether the basis steps of ``sss_max_per_delta_z`` = ``rigidity_cap`` hold every
    step the force volume picks with ``max_per_delta_z`` = ``forcevolume_cap`` (a limit
    ``sss_max_delta_z`` at least the force volume's assumed): per Delta Z, select_steps'
    choice depends on the cap and those steps alone, so a cap of 0 (every step) or the
    same cap. None is no cap, as 0."""
    return int(rigidity_cap) in (0, int(forcevolume_cap or 0))


def basis_steps(delta_z, P, sss_max_delta_z: int, sss_max_per_delta_z: int = 0) -> np.ndarray:
    """Mask of the steps that get the SSS basis: the force volume stage's own choice
    (``jamming.forcevolume.series.select_steps``) with rigidity's limit and cap, so that
    it holds every step the force volume picks with the same cap and a limit up to
    ``sss_max_delta_z``."""
    from jamming.forcevolume.series import select_steps

    return select_steps(delta_z, P, int(sss_max_delta_z), int(sss_max_per_delta_z))


def analyze_series(
    series,
    out_path: str | os.PathLike,
    record: Mapping[str, str],
    sss_max_delta_z: int,
    method: str = "auto",
    resume: bool = True,
    log=None,
    factorization: str = DEFAULT_FACTORIZATION,
    sss_max_per_delta_z: int = 0,
    rank_every: int = 1,
) -> Path:
    """Analyse every ladder step of a packings series and write the ``rigidity_series`` file.

    ``series`` is what ``jamming.packings.series.load_series`` returns (``.table`` with
    columns k and P, ``.attrs`` with d, N and seed, ``.packing(k)`` and optionally
    ``.packing_extended(k)``). Each finished step is saved in ``<out_path>.partial/``; a
    rerun resumes from there when the settings match (else
    ``jamming.io.SettingsMismatch``), ``resume=False`` starts afresh. The final file
    appears atomically and the saved steps are removed. ``factorization`` is the sparse
    route's factor of K (``jamming.rigidity.kernel.FACTORIZATIONS``).

    The SSS basis is computed at the steps :func:`basis_steps` picks (at most
    ``sss_max_per_delta_z`` per Delta Z, 0 = every step with 0 <= Delta Z <=
    ``sss_max_delta_z``), rank(R) and the singular values there and at every step with
    k % ``rank_every`` == 0, the counting alone elsewhere (module docstring).
    """
    sss_max_delta_z = _check_int("sss_max_delta_z", sss_max_delta_z, 0)
    cap = _check_int("sss_max_per_delta_z", sss_max_per_delta_z, 0)
    rank_every = _check_int("rank_every", rank_every, 1)
    choose_method(method, 0)
    if factorization not in FACTORIZATIONS:
        raise ValueError(
            f"factorization must be one of {', '.join(FACTORIZATIONS)}, got {factorization!r}"
        )
    table = series.table
    for column in ("k", "P"):
        if column not in table.columns:
            raise ValueError(
                f"packings series table has no column {column!r} (columns: {list(table.columns)})"
            )
    attrs = dict(series.attrs)
    missing = [key for key in REQUIRED_SERIES_ATTRS if key not in attrs]
    if missing:
        raise ValueError(
            f"packings series has no attribute(s) {missing} (a rigidity_series file records"
            f" {', '.join(REQUIRED_SERIES_ATTRS)} of its input)"
        )
    out_path = Path(out_path)
    settings = store_settings(series, sss_max_delta_z, method, factorization, cap, rank_every)
    # The ladder's minimised packing is positions + positions_lo in longdouble.
    loader = getattr(series, "packing_extended", series.packing)
    ks = [int(k) for k in table["k"].to_numpy()]
    Ps = [float(P) for P in table["P"].to_numpy()]

    def run(k: int, rank: bool, basis: bool) -> tuple[RigidityResult, float]:
        positions, diameters, box_length = loader(k)
        start = time.perf_counter()
        result = analyze(
            positions,
            diameters,
            box_length,
            basis=basis,
            method=method,
            max_basis_delta_z=sss_max_delta_z,
            seed=k & 0x7FFFFFFF,
            factorization=factorization,
            rank=rank,
        )
        return result, time.perf_counter() - start

    with StepStore(out_path, KIND, settings, record, resume=resume) as store:
        steps = store.load()

        def keep(k: int, P: float, result: RigidityResult, seconds: float) -> None:
            steps[k] = step_fields(result, step_record(result, k, P, seconds))
            store.save(k, steps[k])
            if log is not None:
                _log_step(log, k, steps[k], result)

        # Pass 1: the Delta Z of every step. A step whose analysis does not depend on the
        # other steps' Delta Z is finished here: without a cap the basis choice is per
        # step (a rank step then goes straight to its one full analysis), and a step out
        # of 0..sss_max_delta_z never gets the basis. Without a cap the full analysis
        # asks for the basis everywhere, as before the cap existed (analyze leaves it out
        # above sss_max_delta_z; at Delta Z < 0 it serves the checks and is not stored),
        # so that the defaults write the same file bitwise.
        delta_z: dict[int, int] = {}
        undecided: list[int] = []
        for k, P in zip(ks, Ps, strict=True):
            if k in steps:
                delta_z[k] = int(steps[k]["delta_z"])
                continue
            rank_step = is_rank_step(k, rank_every)
            if cap == 0 and rank_step:
                keep(k, P, *run(k, rank=True, basis=True))
                delta_z[k] = int(steps[k]["delta_z"])
                continue
            counted, seconds = run(k, rank=False, basis=False)
            delta_z[k] = counted.delta_z
            in_range = 0 <= counted.delta_z <= sss_max_delta_z
            if not in_range:
                if rank_step:
                    keep(k, P, *run(k, rank=True, basis=cap == 0))
                else:
                    keep(k, P, counted, seconds)
            elif cap == 0:
                keep(k, P, *run(k, rank=True, basis=True))
            else:
                undecided.append(k)
        chosen = basis_steps([delta_z[k] for k in ks], Ps, sss_max_delta_z, cap)
        if log is not None:
            n_range = sum(0 <= delta_z[k] <= sss_max_delta_z for k in ks)
            log(
                f"SSS basis at {int(chosen.sum())} of the {n_range} steps with 0 <= Delta Z <="
                f" {sss_max_delta_z}"
                + (f" (at most {cap} per Delta Z)" if cap else "")
                + f"; rank(R) there and at every step with k % {rank_every} == 0"
            )
        # Pass 2: the steps whose basis depended on the choice.
        pick = dict(zip(ks, chosen.tolist(), strict=True))
        P_of = dict(zip(ks, Ps, strict=True))
        for k in undecided:
            full = pick[k] or is_rank_step(k, rank_every)
            keep(k, P_of[k], *run(k, rank=full, basis=pick[k]))
        _write_series(
            out_path,
            attrs,
            [steps[k] for k in ks],
            record,
            sss_max_delta_z,
            method,
            factorization,
            cap,
            rank_every,
        )
        store.discard()
    return out_path


def _write_series(
    out_path: Path,
    attrs,
    steps,
    record,
    sss_max_delta_z: int,
    method: str,
    factorization: str,
    sss_max_per_delta_z: int = 0,
    rank_every: int = 1,
) -> None:
    with hdf5_atomic(out_path, KIND, record) as out:
        for key in COPIED_SERIES_ATTRS:
            if key in attrs:
                out.attrs[key] = attrs[key]
        out.attrs["sss_max_delta_z"] = int(sss_max_delta_z)
        out.attrs["sss_max_per_delta_z"] = int(sss_max_per_delta_z)
        out.attrs["rank_every"] = int(rank_every)
        out.attrs["method"] = method
        out.attrs["factorization"] = factorization
        out.attrs["rank_rtol"] = RANK_RTOL
        group = out.create_group("steps")
        for step in steps:
            write_step(group.create_group(step_name(step["k"])), step)
        out.create_dataset("table", data=_table_array(steps))


# --------------------------------------------------------------------------- reader


@dataclass(frozen=True)
class RigiditySeries:
    """A ``rigidity_series`` file: ``.path``, ``.attrs`` (d, N, seed, settings,
    provenance), ``.table`` (sorted by P), ``.step(k)``, ``.sss(k)``."""

    path: Path
    attrs: dict[str, Any]
    table: Any  # pandas.DataFrame

    def _group(self, f, k: int):
        name = step_name(k)
        if name not in f["steps"]:
            raise KeyError(f"{self.path}: no ladder step k={k} (group steps/{name})")
        return f["steps"][name]

    def step(self, k: int) -> dict[str, Any]:
        """Every dataset and attribute of step k (``sss`` is None where it was not stored)."""
        with open_hdf5(self.path, KIND) as f:
            g = self._group(f, k)
            out = _read_attrs(g)
            for name in ARRAY_FIELDS:
                out[name] = g[name][()] if name in g else None
        return out

    def sss(self, k: int) -> np.ndarray | None:
        """The SSS basis F of step k, or None where Delta Z exceeded the scene's limit."""
        with open_hdf5(self.path, KIND) as f:
            g = self._group(f, k)
            return g["sss"][()] if "sss" in g else None


def load_rigidity(path: str | os.PathLike) -> RigiditySeries:
    """Read a ``rigidity_series`` file (raises FileFormatError for a foreign or broken one)."""
    import pandas as pd

    from jamming.io import FileFormatError

    path = Path(path)
    with open_hdf5(path, KIND) as f:
        if "table" not in f or "steps" not in f:
            raise FileFormatError(f"{path}: rigidity_series file without 'table' or 'steps'")
        raw = f["table"][()]
        attrs = _read_attrs(f)
    frame = pd.DataFrame({name: raw[name] for name in raw.dtype.names})
    for name in STRING_FIELDS:
        if name in frame:
            frame[name] = [v.decode() if isinstance(v, bytes) else str(v) for v in frame[name]]
    frame = frame.sort_values("P", kind="stable").reset_index(drop=True)
    return RigiditySeries(path, attrs, frame)
