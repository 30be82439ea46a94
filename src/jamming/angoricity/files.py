"""The files of the angoricity stage, their writers and their readers.

- ``angoricity_curve`` (CSV): one row per (estimator, ladder step); header lines carry
  the system (``d``, ``N``, ``m``), the ``estimators``, ``main_estimator``,
  ``n_series``, ``reference_k`` and the provenance. Written by :func:`write_curve`,
  read by :func:`load_curve` (a :class:`CurveFile` with ``.path``, ``.attrs``,
  ``.table``).
- ``angoricity_fit`` (JSON): ``estimators: {name: fit}``, the main estimator's fit also
  at the top level, and ``d``, ``N``, ``m``, ``main_estimator``, ``n_series``,
  ``reference_k``, ``steps_dropped``, ``diagnostics``. Written by :func:`write_fit`
  (NaN and infinities become null), read by :func:`load_fit`.

Uncertainties are ``<quantity>_err`` in both files (``alpha_err``, ``alpha_scaled_err``,
``step_value_err``, ``step_value_boot_err``, ``A_err``, ``P_c_err``, ``A_over_dm_err``,
``offset_err``); :func:`fit_constant` gives one fitted constant as an
:class:`jamming.estimate.Estimate` (``.stderr``). The curve's ``alpha_err`` is the error
of alpha - offset (the offset refitted in every bootstrap replicate), ``alpha_scaled`` =
(alpha - offset) / A the points of Fig. 3 and ``in_fit`` whether a step is inside the fit
range found from the data; the fit's ``fit_range``, ``branches``, ``collapse``,
``warnings`` and ``curve_draws`` are described in :mod:`jamming.angoricity.refit`.
Layouts: docs/contracts.md.

Everything a file is about is read from the file itself, never from its path. This
module must not compute anything.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from jamming import io
from jamming.estimate import Estimate

__all__ = [
    "CURVE_ATTRS",
    "CURVE_KIND",
    "FIT_KIND",
    "CurveFile",
    "fit_constant",
    "fit_path_for",
    "load_curve",
    "load_fit",
    "write_curve",
    "write_fit",
]

CURVE_KIND = "angoricity_curve"
FIT_KIND = "angoricity_fit"
# Header lines of the curve CSV that describe what it is about (the rest is provenance).
CURVE_ATTRS = ("d", "N", "m", "estimators", "main_estimator", "n_series", "reference_k")
_INT_ATTRS = ("d", "N", "m", "n_series", "reference_k")
_FIT_REQUIRED = ("d", "N", "m", "main_estimator", "estimators")


def fit_path_for(curve_path: str | Path) -> Path:
    """results/angoricity/d{d}/N{N}.csv -> results/angoricity/d{d}/N{N}_fit.json."""
    p = Path(curve_path)
    return p.with_name(p.stem + "_fit.json")


def _finite_or_none(value):
    """NaN and infinities become null, so the JSON stays strict."""
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _check_fit_doc(doc: Mapping[str, Any], where: str) -> None:
    missing = [k for k in _FIT_REQUIRED if k not in doc]
    if missing:
        raise ValueError(
            f"{where}: the angoricity fit document lacks {missing}"
            f" (expected {list(_FIT_REQUIRED)}, as analyze() returns)"
        )
    if not isinstance(doc["estimators"], Mapping):
        raise ValueError(f"{where}: 'estimators' must map each estimator to its fit")


def write_curve(
    path: str | Path, frame: pd.DataFrame, doc: Mapping[str, Any], record: Mapping[str, str]
) -> Path:
    """Write the curve table; its header attributes come from the fit document ``doc``."""
    _check_fit_doc(doc, str(path))
    attrs = {key: str(int(doc[key])) for key in _INT_ATTRS if doc.get(key) is not None}
    attrs["estimators"] = io.canonical_json(list(doc["estimators"]))
    attrs["main_estimator"] = str(doc["main_estimator"])
    ordered = {key: attrs[key] for key in CURVE_ATTRS if key in attrs}
    clash = sorted(set(ordered) & set(record))
    if clash:
        raise ValueError(f"{path}: provenance keys {clash} would shadow the curve's attributes")
    return io.write_csv(path, frame, CURVE_KIND, {**ordered, **record})


def write_fit(path: str | Path, doc: Mapping[str, Any], record: Mapping[str, str]) -> Path:
    """Write the fit document (strict JSON: NaN and infinities become null)."""
    _check_fit_doc(doc, str(path))
    return io.write_json(path, _finite_or_none(dict(doc)), FIT_KIND, record)


@dataclass
class CurveFile:
    """An angoricity_curve file: ``.attrs`` (d, N, m, estimators, main_estimator, n_series,
    reference_k, provenance) and ``.table`` (every row, as written)."""

    path: Path
    attrs: dict
    table: pd.DataFrame

    def for_estimator(self, estimator: str) -> pd.DataFrame:
        """The rows of one estimator, sorted by P; ValueError with fewer than 2 points."""
        rows = self.table[self.table["estimator"] == estimator]
        rows = rows.sort_values("P", ignore_index=True)
        if len(rows) < 2:
            raise ValueError(
                f"{self.path}: fewer than 2 points of estimator {estimator!r}"
                f" (has {self.attrs['estimators']})"
            )
        return rows


def load_curve(path: str | Path) -> CurveFile:
    """Read an angoricity_curve CSV; FileFormatError for a foreign file or missing attributes."""
    path = Path(path)
    table, record = io.read_csv(path, CURVE_KIND)
    missing = [key for key in ("d", "N", "m", "estimators", "main_estimator") if key not in record]
    if missing:
        raise io.FileFormatError(
            f"{path}: no header attributes {missing} (expected an"
            " angoricity_curve written by jamming.angoricity.write_curve)"
        )
    attrs: dict[str, Any] = {}
    try:
        for key in _INT_ATTRS:
            if key in record:
                attrs[key] = int(record.pop(key))
        attrs["estimators"] = list(json.loads(record.pop("estimators")))
    except (ValueError, TypeError) as exc:
        raise io.FileFormatError(f"{path}: unreadable header attribute ({exc})") from None
    attrs["main_estimator"] = record.pop("main_estimator")
    attrs["provenance"] = record
    return CurveFile(path, attrs, table)


def load_fit(path: str | Path, estimator: str | None = None) -> dict:
    """The angoricity_fit document, or (``estimator`` given) that estimator's fit.

    One estimator's fit is the dict ``A, A_err, A_ci, P_c, P_c_err, ..., note`` (the
    ``estimators`` entry) plus ``estimator`` and the system keys ``d``, ``N``, ``m``,
    ``main_estimator``, ``reference_k``. A document holding only a top-level fit (no
    ``estimators``) gives that fit for its ``main_estimator``. ValueError, naming what
    the file has, for an estimator it does not hold.
    """
    doc = io.read_json(path, FIT_KIND)
    if estimator is None:
        return doc
    system = {k: doc[k] for k in ("d", "N", "m", "main_estimator", "reference_k") if k in doc}
    fits = doc.get("estimators")
    if isinstance(fits, Mapping):
        if isinstance(fits.get(estimator), Mapping):
            return {**fits[estimator], **system, "estimator": estimator}
        have = sorted(fits)
    else:
        main = doc.get("main_estimator")
        if "A" in doc and main in (None, estimator):
            top = {k: v for k, v in doc.items() if k not in ("provenance", "jamming_kind")}
            return {**top, "estimator": estimator}
        have = [main] if main and "A" in doc else []
    raise ValueError(f"{path}: no angoricity fit for estimator {estimator!r} (has {have})")


def fit_constant(fit: Mapping[str, Any], name: str) -> Estimate:
    """One fitted constant (``"A"``, ``"P_c"``, ``"A_over_dm"``) of a fit as an Estimate.

    ``stderr`` is the file's ``<name>_err`` (NaN where null: one series); ``converged`` is
    False where the fit gave no value (``note`` says why); ``diagnostics`` holds the 95 %
    interval ``ci`` and the ``note``.
    """
    value, err = fit.get(name), fit.get(f"{name}_err")
    return Estimate(
        value=math.nan if value is None else float(value),
        stderr=math.nan if err is None else float(err),
        converged=value is not None,
        diagnostics={"ci": fit.get(f"{name}_ci"), "note": fit.get("note", "")},
    )
