"""The scaling stage's three files, their writer and their readers, and the one call that fills them.

- ``results/tables/summary.csv`` (kind ``summary_table``): one row per (d, N), columns
  :data:`SUMMARY_COLUMNS`; errors are ``<quantity>_err``; ``n_fv_series`` counts the
  series with force volumes, ``n_fv_failed`` the force-volume steps left out as failed,
  ``notes`` says in words what a fit left out or could not give;
- ``results/tables/summary_fits.json`` (kind ``summary_fits``): the fit options, per
  system the fit ranges, bootstrap estimates (value, err, 95 % interval) and notes;
- ``results/tables/entropy_comparison.csv`` (kind ``entropy_comparison``): the curves of
  the entropy comparison figure.

The readers (:func:`load_summary`, :func:`load_fits`, :func:`load_entropy_curves`) are
what the figures and the docs read these files with. This module must not fit anything
itself (:mod:`jamming.scaling.system`) nor read another stage's files
(:mod:`jamming.scaling.inputs`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from jamming.scaling.system import (
    ENTROPY_COLUMNS,
    FitOptions,
    SystemData,
    entropy_curves,
    fit_B_dimension,
    fit_system,
)

__all__ = [
    "ENTROPY_KIND",
    "FITS_KIND",
    "SUMMARY_COLUMNS",
    "SUMMARY_KIND",
    "ScalingFile",
    "load_entropy_curves",
    "load_fits",
    "load_summary",
    "summarize",
    "write_summary",
]

SUMMARY_KIND = "summary_table"
FITS_KIND = "summary_fits"
ENTROPY_KIND = "entropy_comparison"

SUMMARY_COLUMNS = [
    "d", "N", "n_series", "n_fv_series", "n_fv_failed", "B", "B_err", "gamma", "gamma_err",
    "C", "C_err", "P_c", "P_c_err", "A", "A_err", "A_over_dm", "h_f", "h_f_err", "dz_c",
    "dz_c_err", "h_f_entropy", "h_f_entropy_err", "B_d", "B_d_err", "notes",
]  # fmt: skip
#: The columns of the summary that hold text; every other one is a number.
TEXT_COLUMNS = ("notes",)


def summarize(systems: Sequence[SystemData], opts: FitOptions):
    """(summary DataFrame, diagnostics dict, entropy curves DataFrame) for all systems."""
    rows, diags, curves = [], [], []
    for sd in sorted(systems, key=lambda s: (s.d, s.N)):
        row, diag = fit_system(sd, opts)
        rows.append(row)
        diags.append(diag)
        curves.append(entropy_curves(sd, row, diag["entropy_constant_c"]))
    b_d = fit_B_dimension(systems, opts)
    for row in rows:
        row["B_d"], row["B_d_err"] = b_d[row["d"]].value, b_d[row["d"]].stderr
    table = pd.DataFrame(rows, columns=SUMMARY_COLUMNS)
    record = {
        "options": dataclasses.asdict(opts),
        "systems": diags,
        "B_d": {str(d): e.as_dict() for d, e in b_d.items()},
    }
    curves = [c for c in curves if not c.empty]
    ent = pd.concat(curves, ignore_index=True) if curves else pd.DataFrame(columns=ENTROPY_COLUMNS)
    return table, record, ent


def write_summary(
    table: pd.DataFrame,
    record: Mapping,
    curves: pd.DataFrame,
    summary_path,
    fits_path,
    entropy_path,
    provenance,
):
    """Write summary.csv, its diagnostics JSON and the entropy-comparison curves."""
    from jamming.io import write_csv, write_json

    write_csv(summary_path, table, SUMMARY_KIND, provenance)
    write_json(fits_path, record, FITS_KIND, provenance)
    write_csv(entropy_path, curves, ENTROPY_KIND, provenance)


@dataclasses.dataclass(frozen=True)
class ScalingFile:
    """A file of the scaling stage as read back.

    ``attrs``: the provenance record (header lines of a CSV, ``provenance`` of the JSON);
    ``table``: the rows of a CSV (None for the fits JSON); ``record``: the fits JSON's
    content (``options``, ``systems``, ``B_d``; empty for a CSV).
    """

    path: Path
    attrs: dict[str, Any]
    table: pd.DataFrame | None = None
    record: dict[str, Any] = dataclasses.field(default_factory=dict)


def load_summary(path: str | Path) -> ScalingFile:
    """The summary table (``.table``, one row per (d, N)), checked for its columns."""
    from jamming.io import FileFormatError, read_csv

    numeric = [c for c in SUMMARY_COLUMNS if c not in TEXT_COLUMNS]
    table, attrs = read_csv(path, SUMMARY_KIND, numeric=numeric)
    missing = set(SUMMARY_COLUMNS) - set(table.columns)
    if missing:
        raise FileFormatError(f"{path}: summary table lacks columns {sorted(missing)}")
    # an empty note reads back as NaN
    table["notes"] = ["" if isinstance(v, float) and v != v else str(v) for v in table["notes"]]
    return ScalingFile(Path(path), attrs, table)


def load_fits(path: str | Path) -> ScalingFile:
    """The fit diagnostics (``.record``: options, systems, B_d) written by :func:`write_summary`."""
    from jamming.io import FileFormatError, read_json

    doc = read_json(path, FITS_KIND)
    missing = {"options", "systems", "B_d"} - set(doc)
    if missing:
        raise FileFormatError(f"{path}: summary_fits document lacks keys {sorted(missing)}")
    record = {k: v for k, v in doc.items() if k not in ("jamming_kind", "provenance")}
    return ScalingFile(Path(path), dict(doc.get("provenance", {})), None, record)


def load_entropy_curves(path: str | Path) -> ScalingFile:
    """The entropy-comparison curves (``.table``) written by :func:`write_summary`."""
    from jamming.io import FileFormatError, read_csv

    numeric = [c for c in ENTROPY_COLUMNS if c != "source"]
    table, attrs = read_csv(path, ENTROPY_KIND, numeric=numeric)
    missing = set(ENTROPY_COLUMNS) - set(table.columns)
    if missing:
        raise FileFormatError(f"{path}: entropy_comparison table lacks columns {sorted(missing)}")
    return ScalingFile(Path(path), attrs, table)
