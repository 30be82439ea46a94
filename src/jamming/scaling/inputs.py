"""What the scaling stage reads from the earlier stages, through those stages' own readers.

- :func:`read_ladder`: the good steps of one rigidity series (``jamming.rigidity.load_rigidity``);
- :func:`read_forcevolume`: the converged force volumes of one series
  (``jamming.forcevolume.load_forcevolume``), and the steps that failed;
- :func:`read_angoricity`: the main estimator's curve and fit of one (d, N) (the
  angoricity stage's curve CSV and the ``_fit.json`` beside it);
- :func:`load_systems`: all of them, grouped into one :class:`SystemData` per (d, N).

What a file is about (d, N, seed) comes from the file's own attributes, never from its
path; a file whose attributes do not fit with the other files of its system, or with the
workflow path it was found at (``jamming.io.check_layout``), is refused with a message
naming it.

A force-volume step that failed (NaN, or not converged) is not a force volume: it is left
out of the fits, and counted and named (``SeriesSteps.failed``, the summary's
``n_fv_failed`` and notes). A series whose every step failed is refused: it is a broken
file or run, not a measurement. A series without any step (the ladder ended above the
force-volume range) is kept for B and counted in the notes. This module must not fit
anything (:mod:`jamming.scaling.system`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from jamming.io import FileFormatError
from jamming.scaling.system import SystemData

__all__ = [
    "FAILED_COLUMNS",
    "AngoricityData",
    "SeriesSteps",
    "load_systems",
    "read_angoricity",
    "read_forcevolume",
    "read_ladder",
]


#: Columns of ``SeriesSteps.failed``: the force-volume steps left out, and why.
FAILED_COLUMNS = ["k", "P", "delta_z", "note"]


@dataclasses.dataclass(frozen=True)
class SeriesSteps:
    """The ladder steps of one (d, N, seed) series that the fits use.

    ``failed``: for a force-volume series, the steps it computed without a usable force
    volume (columns :data:`FAILED_COLUMNS`); empty otherwise.
    """

    path: Path
    d: int
    N: int
    seed: int
    table: pd.DataFrame
    failed: pd.DataFrame = dataclasses.field(
        default_factory=lambda: pd.DataFrame(columns=FAILED_COLUMNS)
    )


@dataclasses.dataclass(frozen=True)
class AngoricityData:
    """One estimator's angoricity curve of one (d, N) (columns P, alpha, alpha_err) and its fit."""

    path: Path
    d: int
    N: int
    curve: pd.DataFrame
    fit: dict[str, Any]


def _int_attr(attrs: Mapping[str, Any], key: str, path) -> int:
    value = attrs.get(key)
    if value is None:
        raise FileFormatError(f"{path}: the file does not record '{key}' among its attributes")
    try:
        return int(value)
    except (TypeError, ValueError):
        raise FileFormatError(f"{path}: attribute {key}={value!r} is not an integer") from None


def _good_flag(flags: pd.Series) -> np.ndarray:
    def ok(value) -> bool:
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return True
        if isinstance(value, bytes):
            value = value.decode()
        return str(value).strip() == ""

    return np.array([ok(v) for v in flags], dtype=bool)


def _numeric(frame: pd.DataFrame, columns, path, stage: str) -> pd.DataFrame:
    """``frame`` with ``columns`` as floats; FileFormatError naming the first non-number."""
    out = frame.copy()
    for column in columns:
        values = out[column]
        parsed = pd.to_numeric(values, errors="coerce")
        bad = parsed.isna() & values.notna()
        if values.dtype == object:
            bad &= ~values.astype(str).str.strip().str.lower().isin(["", "nan"])
        if bad.any():
            row = int(np.argmax(bad.to_numpy()))
            raise FileFormatError(
                f"{path}: {stage} column {column!r} holds {values.iloc[row]!r} in row"
                f" {row + 1}, expected a number"
            )
        out[column] = parsed.astype(float)
    return out


def _converged(values: pd.Series) -> np.ndarray:
    return values.astype(str).str.strip().str.lower().isin(["true", "1", "1.0"]).to_numpy()


def read_ladder(path: str | Path) -> SeriesSteps:
    """Columns k, P, delta_z of the good steps (empty ``flag``) of one rigidity series."""
    from jamming.rigidity import load_rigidity

    series = load_rigidity(path)
    table = pd.DataFrame(series.table)
    missing = {"k", "P", "delta_z"} - set(table.columns)
    if missing:
        raise FileFormatError(f"{path}: rigidity table lacks columns {sorted(missing)}")
    if "flag" in table.columns:
        table = table[_good_flag(table["flag"])]
    table = _numeric(table[["k", "P", "delta_z"]], ("k", "P", "delta_z"), path, "rigidity")
    attrs = series.attrs
    _check_layout(path, attrs)
    return SeriesSteps(
        Path(path),
        _int_attr(attrs, "d", path),
        _int_attr(attrs, "N", path),
        _int_attr(attrs, "seed", path),
        table.reset_index(drop=True),
    )


def _check_layout(path, attrs) -> None:
    from jamming.io import check_layout

    check_layout(path, attrs)


def read_forcevolume(path: str | Path) -> SeriesSteps:
    """Columns k, P, delta_z, log_V_f of the usable steps of one series (converged, finite
    ln V_f), and in ``.failed`` the steps without a usable force volume, with their note."""
    from jamming.forcevolume import load_forcevolume

    series = load_forcevolume(path)
    frame = series.table
    missing = {"k", "P", "delta_z", "log_V_f"} - set(frame.columns)
    if missing:
        raise FileFormatError(f"{path}: forcevolume table lacks columns {sorted(missing)}")
    frame = _numeric(frame, ("k", "P", "delta_z", "log_V_f"), path, "forcevolume")
    keep = np.isfinite(frame["log_V_f"].to_numpy(dtype=float))
    if "converged" in frame.columns:
        keep &= _converged(frame["converged"])
    notes = frame["note"] if "note" in frame.columns else pd.Series([""] * len(frame))
    failed = frame.loc[~keep, ["k", "P", "delta_z"]].assign(
        note=[str(n) if str(n) not in ("", "nan") else "not converged" for n in notes[~keep]]
    )
    attrs = series.attrs
    _check_layout(path, attrs)
    if len(frame) and not keep.any():
        first = failed["note"].iloc[0]
        raise ValueError(
            f"{path}: none of its {len(frame)} force-volume steps is usable (each failed or"
            f" did not converge; the first: k={int(failed['k'].iloc[0])}, {first}); rerun"
            " the forcevolume stage of this series, or leave the series out"
        )
    return SeriesSteps(
        Path(path),
        _int_attr(attrs, "d", path),
        _int_attr(attrs, "N", path),
        _int_attr(attrs, "seed", path),
        frame.loc[keep, ["k", "P", "delta_z", "log_V_f"]].reset_index(drop=True),
        failed.reset_index(drop=True),
    )


def read_angoricity(curve_path: str | Path, estimator: str) -> AngoricityData:
    """The curve (P, alpha, alpha_err, sorted by P) of ``estimator`` and its fit dict.

    Read with ``jamming.angoricity.load_curve`` and ``load_fit`` (the ``_fit.json`` beside
    the curve); the two must record the same (d, N).
    """
    from jamming.angoricity import fit_path_for, load_curve, load_fit

    curve = load_curve(curve_path)
    fit_path = fit_path_for(curve_path)
    fit = load_fit(fit_path, estimator)
    d, N = _int_attr(curve.attrs, "d", curve_path), _int_attr(curve.attrs, "N", curve_path)
    fd, fN = _int_attr(fit, "d", fit_path), _int_attr(fit, "N", fit_path)
    if (fd, fN) != (d, N):
        raise FileFormatError(
            f"{fit_path}: the angoricity fit is for d={fd}, N={fN}, but its curve {curve_path}"
            f" is for d={d}, N={N}"
        )
    table = curve.for_estimator(estimator)
    return AngoricityData(Path(curve_path), d, N, table[["P", "alpha", "alpha_err"]], fit)


def _group(steps: list[SeriesSteps], stage: str) -> dict[tuple[int, int], dict[int, SeriesSteps]]:
    """{(d, N): {seed: steps}}, refusing two files of one series."""
    out: dict[tuple[int, int], dict[int, SeriesSteps]] = {}
    for one in steps:
        mine = out.setdefault((one.d, one.N), {})
        if one.seed in mine:
            raise ValueError(
                f"{one.path}: {stage} series d={one.d}, N={one.N}, seed={one.seed} is given"
                f" twice (also {mine[one.seed].path})"
            )
        mine[one.seed] = one
    return out


def _check_pairs(first, second, name_first: str, name_second: str) -> None:
    """Every series of ``first`` has its partner (same d, N, seed) in ``second``."""
    for (d, n), seeds in first.items():
        partners = second.get((d, n), {})
        for seed, one in seeds.items():
            if seed not in partners:
                have = sorted(partners) if partners else "none"
                raise ValueError(
                    f"{one.path}: {name_first} series d={d}, N={n}, seed={seed} has no"
                    f" {name_second} series of the same (d, N, seed) among the inputs"
                    f" ({name_second} seeds of d={d}, N={n}: {have})"
                )


def _pooled(series: Mapping[int, SeriesSteps], part: str = "table") -> pd.DataFrame:
    """The tables (or ``failed`` tables) of a system's series one under the other, with a
    ``series`` column (the seed)."""
    frames = [
        getattr(s, part).assign(series=s.seed)[["series", *getattr(s, part).columns]]
        for s in series.values()
    ]
    # An empty table (a series without force volumes) would make every column an object
    # column in the concatenation, and NumPy's ufuncs refuse those.
    frames = [f for f in frames if len(f)]
    if not frames:
        columns = ["series", *getattr(next(iter(series.values())), part).columns]
        return pd.DataFrame({c: pd.Series(dtype=object if c == "note" else float) for c in columns})
    return pd.concat(frames, ignore_index=True)


def load_systems(
    rigidity: Iterable[str | Path],
    forcevolume: Iterable[str | Path],
    angoricity: Iterable[str | Path] = (),
    estimator: str | None = None,
) -> list[SystemData]:
    """Read the series files and group them by the (d, N, seed) their attributes record.

    Every rigidity series needs the force-volume series of the same (d, N, seed) and the
    other way round; an angoricity curve (of ``estimator``, required with curves) needs
    series of its (d, N). Files are pooled in the order given.
    """
    ladders = _group([read_ladder(p) for p in rigidity], "rigidity")
    fvs = _group([read_forcevolume(p) for p in forcevolume], "forcevolume")
    _check_pairs(ladders, fvs, "rigidity", "forcevolume")
    _check_pairs(fvs, ladders, "forcevolume", "rigidity")
    curves: dict[tuple[int, int], AngoricityData] = {}
    for path in angoricity:
        if estimator is None:
            raise ValueError("angoricity curves given without the estimator whose fit to use")
        one = read_angoricity(path, estimator)
        key = (one.d, one.N)
        if key in curves:
            raise ValueError(
                f"{path}: a second angoricity curve of d={one.d}, N={one.N}"
                f" (also {curves[key].path})"
            )
        if key not in ladders:
            raise ValueError(
                f"{path}: angoricity curve of d={one.d}, N={one.N}, but no rigidity and"
                " forcevolume series of that (d, N) among the inputs"
            )
        curves[key] = one
    out = []
    for key in sorted(ladders):
        ang = curves.get(key)
        out.append(
            SystemData(
                d=key[0],
                N=key[1],
                ladder=_pooled(ladders[key]),
                forcevolume=_pooled(fvs[key]),
                curve=None if ang is None else ang.curve,
                angoricity_fit=None if ang is None else ang.fit,
                fv_failed=_pooled(fvs[key], "failed"),
                fv_empty=tuple(sorted(s for s, one in fvs[key].items() if one.table.empty)),
            )
        )
    return out
