"""The force volume of every ladder step of a rigidity series, and its file.

``forcevolume_series`` applies ``jamming.forcevolume.force_volume`` to the steps that
``select_steps`` picks: every step with 0 <= Delta Z <= ``max_delta_z``, or, with a cap
``max_per_delta_z`` = c > 0, at most c steps of each Delta Z, spread evenly over the
ladder (evenly in ln P). The figures need the distribution of V_f at each Delta Z over
series, not every rung of one series (docs/stages/forcevolume.md). It writes the
``forcevolume_series`` CSV (docs/contracts.md), one row per selected step; a selected
step that fails is a row with NaN values and the reason in ``note``, a step left out by
the cap is no row (it is no failure) and is named in the header line ``selection``
(JSON: ``n_in_range``, ``n_selected``, ``skipped_by_cap``, the k of the left-out steps).
``load_forcevolume`` reads it back. Finished steps are saved at once in the one step store
of the package (``jamming.io.store.StepStore``), so a killed job resumes where it stopped;
a rerun with other settings, or on another input file, is refused with the keys that
differ (``resume=False``, ``--no-resume``, starts afresh). Every step draws from its own
random stream (series seed, k), so a resumed series equals an uninterrupted one.

The file: columns ``COLUMNS`` (one row per selected step, sorted by P), header lines
``d``, ``N``, ``seed`` (of the rigidity series), ``settings`` (the :class:`SeriesSettings`,
JSON), ``selection`` (JSON, above) and the provenance. This module computes no solid angle itself and knows nothing of packings
beyond an orthonormal SSS basis per step.
"""

from __future__ import annotations

import hashlib
import json
import time
import warnings
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from jamming.forcevolume.result import SolidAngleError
from jamming.forcevolume.solid_angle import METHODS, force_volume

KIND = "forcevolume_series"
COLUMNS = [
    "k",
    "P",
    "delta_z",
    "V_f",
    "log_V_f",
    "V_f_err",
    "log_V_f_err",
    "method",
    "seconds",
    "converged",
    "note",
]
# Header lines that say what the file is about; every other header line is provenance.
ATTR_KEYS = ("d", "N", "seed")


@dataclass(frozen=True)
class SeriesSettings:
    """What the force volume of a series depends on (the step store's settings, with the
    identity of the input file).

    The fields are the config keys ``forcevolume.*`` plus the series seed; their defaults
    live only in the schema: use :meth:`from_config`.
    """

    max_delta_z: int
    method: str
    exact_max_delta_z: int
    n_runs: int
    n_particles: int
    exact_time_budget: float
    max_per_delta_z: int  # 0 (or None): every step in range
    seed: int

    def __post_init__(self):
        if self.max_per_delta_z is None:
            object.__setattr__(self, "max_per_delta_z", 0)
        if int(self.max_per_delta_z) != self.max_per_delta_z or self.max_per_delta_z < 0:
            raise ValueError(
                f"max_per_delta_z must be an integer >= 0 (0: every step), got"
                f" {self.max_per_delta_z!r}"
            )
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        for name in ("max_delta_z", "exact_max_delta_z"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.n_runs < 2:
            raise ValueError(
                f"n_runs must be >= 2 (the error bar needs repeats), got {self.n_runs}"
            )
        if self.n_particles < 100:
            raise ValueError(f"n_particles must be >= 100, got {self.n_particles}")
        if not self.exact_time_budget > 0:
            raise ValueError(f"exact_time_budget must be positive, got {self.exact_time_budget}")
        for name, kind in (
            ("max_delta_z", int),
            ("exact_max_delta_z", int),
            ("n_runs", int),
            ("n_particles", int),
            ("exact_time_budget", float),
            ("seed", int),
            ("max_per_delta_z", int),
        ):
            object.__setattr__(self, name, kind(getattr(self, name)))

    @classmethod
    def from_config(
        cls, section: Mapping[str, Any] | None = None, *, seed: int = 0, **overrides: Any
    ) -> SeriesSettings:
        """Settings from a ``forcevolume`` config section (missing keys: the schema's
        defaults), with keyword overrides; ``seed`` is the series seed."""
        from jamming.config import section_defaults

        names = {f.name for f in fields(cls)} - {"seed"}
        given = {**dict(section or {}), **overrides}
        unknown = sorted(set(given) - names)
        if unknown:
            raise ValueError(
                f"unknown force-volume settings {unknown} (expected some of {sorted(names)})"
            )
        defaults = {
            key: value for key, value in section_defaults("forcevolume").items() if key in names
        }
        return cls(**{**defaults, **given, "seed": seed})

    def options(self) -> dict[str, Any]:
        # The Qhull child is capped below the rule's 4 GB so a blow-up is refused, not killed.
        opts: dict[str, Any] = {
            "time_budget": float(self.exact_time_budget),
            "memory_budget_mb": 3000,
        }
        if self.method in ("auto", "rare_event"):
            opts.update(n_particles=int(self.n_particles), n_runs=int(self.n_runs))
        if self.method == "auto":
            opts["auto_exact_max_dim"] = int(self.exact_max_delta_z) + 1
        return opts


def select_steps(delta_z, P, max_delta_z: int, max_per_delta_z: int = 0) -> np.ndarray:
    """Boolean mask of the steps whose force volume a series computes.

    A step is in range when 0 <= Delta Z <= ``max_delta_z``. With ``max_per_delta_z`` =
    c > 0, of the n steps in range with one Delta Z (sorted by P) those at ranks
    floor((i + 1/2) n / c), i = 0 .. c - 1, are kept when n > c: the middles of c equal
    blocks, evenly spread in ln P along a logarithmic ladder (c = 1: the middle step).
    The choice depends on the table of steps alone, so a resumed or repeated run picks
    the same steps.
    """
    delta_z = np.asarray(delta_z)
    P = np.asarray(P, dtype=float)
    if delta_z.shape != P.shape or delta_z.ndim != 1:
        raise ValueError(
            f"delta_z and P must be 1-D of one length, got {delta_z.shape} and {P.shape}"
        )
    if int(max_per_delta_z) != max_per_delta_z or max_per_delta_z < 0:
        raise ValueError(f"max_per_delta_z must be an integer >= 0, got {max_per_delta_z!r}")
    keep = (delta_z >= 0) & (delta_z <= max_delta_z)
    cap = int(max_per_delta_z)
    if cap == 0:
        return keep
    for value in np.unique(delta_z[keep]):
        where = np.flatnonzero(keep & (delta_z == value))
        n = where.size
        if n <= cap:
            continue
        ranked = where[np.argsort(P[where], kind="stable")]
        chosen = ranked[((np.arange(cap) + 0.5) * n / cap).astype(int)]
        keep[where] = False
        keep[chosen] = True
    return keep


def step_rng(seed: int, k: int) -> np.random.Generator:
    """Independent, order-free random stream of ladder step k of series `seed`."""
    return np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, int(k) + 2**31]))


def force_volume_row(
    k: int, P: float, delta_z: int, F, settings: SeriesSettings, flag: str = ""
) -> dict:
    """One CSV row: V_f of one ladder step, or NaN with the reason in ``note``."""
    row = {
        "k": int(k),
        "P": float(P),
        "delta_z": int(delta_z),
        "V_f": np.nan,
        "log_V_f": np.nan,
        "V_f_err": np.nan,
        "log_V_f_err": np.nan,
        "method": "none",
        "seconds": 0.0,
        "converged": False,
        "note": "",
    }
    if F is None:
        row["note"] = "no SSS basis stored for this step" + (
            f" (rigidity flag: {flag})" if flag else ""
        )
        return row
    F = np.asarray(F, dtype=float)
    if F.shape[1] != delta_z + 1:
        row["note"] = f"SSS basis has {F.shape[1]} columns, expected Delta Z + 1 = {delta_z + 1}"
        return row
    start = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = force_volume(
                F, method=settings.method, rng=step_rng(settings.seed, k), **settings.options()
            )
    except (SolidAngleError, ValueError) as exc:
        row.update(seconds=time.perf_counter() - start, note=f"failed: {exc}")
        return row
    notes = [str(w.message) for w in caught]
    if "exact_refused" in res.diagnostics:
        notes.insert(0, f"exact refused, used rare_event: {res.diagnostics['exact_refused']}")
    if flag:
        notes.insert(0, f"rigidity flag: {flag}")
    row.update(
        V_f=res.value,
        log_V_f=res.log_value,
        V_f_err=res.stderr,
        log_V_f_err=res.log_stderr,
        method=res.method,
        seconds=res.seconds,
        converged=res.converged,
        note="; ".join(notes).replace("\n", " "),
    )
    return row


def source_identity(path) -> dict[str, str]:
    """What identifies an input file for resuming: the SHA-256 of its bytes."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return {"source_sha256": digest.hexdigest()}


def forcevolume_series(
    steps,
    out_path,
    record: Mapping[str, str],
    settings: SeriesSettings,
    attrs: Mapping[str, Any],
    source: Mapping[str, Any] | None = None,
    resume: bool = True,
    log=None,
) -> ForceVolumeSeries:
    """V_f of the steps ``select_steps`` picks (settings.max_delta_z, max_per_delta_z);
    writes the CSV with one row per picked step.

    ``steps`` yields (k, P, delta_z, flag, get_F) with ``get_F()`` returning the SSS basis
    or None (``rigidity_steps`` adapts a rigidity series). ``attrs`` holds d, N and seed of
    the series (the rigidity file's attributes); its seed must be ``settings.seed``.
    ``source`` identifies the input (``source_identity``): saved steps of another input
    are refused like those of other settings. Returns what ``load_forcevolume`` returns.
    """
    import pandas as pd

    from jamming.io import StepStore

    system = _system_attrs(attrs, "attrs")
    if system["seed"] != settings.seed:
        raise ValueError(
            f"the series seed is {system['seed']} but the random streams would use seed"
            f" {settings.seed}: pass the seed of the rigidity series"
        )
    out_path = Path(out_path)
    store_settings = {**asdict(settings), **dict(source or {})}
    rows = []
    with StepStore(out_path, KIND, store_settings, record, resume=resume) as store:
        done = store.load()
        steps = list(steps)
        chosen = select_steps(
            np.array([int(s[2]) for s in steps], dtype=int),
            np.array([float(s[1]) for s in steps]),
            settings.max_delta_z,
            settings.max_per_delta_z,
        )
        in_range = [0 <= int(s[2]) <= settings.max_delta_z for s in steps]
        n_range = sum(in_range)
        selection = {
            "n_in_range": int(n_range),
            "n_selected": int(chosen.sum()),
            "skipped_by_cap": sorted(
                int(s[0]) for s, r, c in zip(steps, in_range, chosen) if r and not c
            ),
        }
        if log is not None and settings.max_per_delta_z:
            log(
                f"{int(chosen.sum())} of the {n_range} steps with Delta Z <="
                f" {settings.max_delta_z} (at most {settings.max_per_delta_z} per Delta Z)"
            )
        for (k, P, delta_z, flag, get_F), take in zip(steps, chosen):
            if not take:
                continue
            if int(k) in done:
                rows.append(done[int(k)])
                continue
            row = force_volume_row(k, P, int(delta_z), get_F(), settings, flag)
            store.save(int(k), row)
            rows.append(row)
            if log is not None:
                log(
                    f"step k={int(k):+d} P={float(P):.4g} Delta Z={int(delta_z)}: log V_f = "
                    f"{row['log_V_f']:.4f} +- {row['log_V_f_err']:.2g} ({row['method']}, "
                    f"{row['seconds']:.2f} s){' NOTE: ' + row['note'] if row['note'] else ''}"
                )
        write_forcevolume(
            out_path, pd.DataFrame(rows, columns=COLUMNS), system, settings, record, selection
        )
        store.discard()
    return load_forcevolume(out_path)


def rigidity_steps(series):
    """Adapt a ``jamming.rigidity.RigiditySeries`` to the steps of forcevolume_series."""
    table = series.table
    for _, row in table.iterrows():
        k = int(row["k"])
        flag = str(row["flag"]) if "flag" in table and isinstance(row["flag"], str) else ""
        yield k, float(row["P"]), int(row["delta_z"]), flag, (lambda k=k: series.sss(k))


# ----------------------------------------------------------------------------- the file


@dataclass(frozen=True)
class ForceVolumeSeries:
    """A ``forcevolume_series`` file.

    ``attrs``: ``d``, ``N``, ``seed`` (ints, of the rigidity series), ``settings`` (dict:
    the :class:`SeriesSettings` fields), ``selection`` (dict: ``n_in_range``,
    ``n_selected``, ``skipped_by_cap``; None in a file written without it) and
    ``provenance`` (dict of strings: every other header line). ``table``: the ``COLUMNS``, sorted by P; use only rows with
    ``converged`` True and finite ``log_V_f`` (``V_f`` may underflow to 0).
    """

    path: Path
    attrs: dict[str, Any]
    table: Any  # pandas.DataFrame


def write_forcevolume(
    path,
    table,
    attrs: Mapping[str, Any],
    settings: SeriesSettings | Mapping | None,
    record: Mapping[str, str],
    selection: Mapping[str, Any] | None = None,
) -> Path:
    """Write a ``forcevolume_series`` CSV: ``table`` with the ``COLUMNS`` (sorted by P here),
    ``attrs`` d, N, seed, ``settings`` and ``selection`` (which steps the cap left out;
    omitted when None) as header lines, then the provenance ``record``."""
    from jamming.io import canonical_json, write_csv

    missing = [c for c in COLUMNS if c not in table.columns]
    if missing:
        raise ValueError(f"forcevolume table without columns {missing}")
    system = _system_attrs(attrs, "attrs")
    if isinstance(settings, SeriesSettings):
        settings = asdict(settings)
    header = {key: str(value) for key, value in system.items()}
    header["settings"] = canonical_json(dict(settings or {}))
    if selection is not None:
        header["selection"] = canonical_json(dict(selection))
    header.update({key: value for key, value in record.items() if key not in header})
    frame = table[COLUMNS]
    if len(frame):
        frame = frame.sort_values("P", kind="stable").reset_index(drop=True)
    return write_csv(path, frame, KIND, header)


def load_forcevolume(path) -> ForceVolumeSeries:
    """Read a ``forcevolume_series`` CSV (FileFormatError for a foreign or old one)."""
    from jamming.io import FileFormatError, read_csv

    path = Path(path)
    frame, header = read_csv(path, KIND)
    missing = [c for c in COLUMNS if c not in frame.columns]
    if missing:
        raise FileFormatError(
            f"{path}: forcevolume_series without columns {missing} (a file of an older"
            " version? rerun the forcevolume stage)"
        )
    lacking = [key for key in ATTR_KEYS if key not in header]
    if lacking:
        raise FileFormatError(f"{path}: forcevolume_series without the header lines {lacking}")
    try:
        system = {key: int(header[key]) for key in ATTR_KEYS}
        settings = json.loads(header.get("settings", "{}"))
        selection = json.loads(header["selection"]) if "selection" in header else None
    except ValueError as exc:
        raise FileFormatError(f"{path}: unreadable header line ({exc})") from None
    provenance = {
        key: value
        for key, value in header.items()
        if key not in (*ATTR_KEYS, "settings", "selection")
    }
    # a column of empty notes reads back as NaN floats
    frame["note"] = ["" if isinstance(v, float) and v != v else str(v) for v in frame["note"]]
    frame = frame.sort_values("P", kind="stable").reset_index(drop=True)
    return ForceVolumeSeries(
        path,
        {**system, "settings": settings, "selection": selection, "provenance": provenance},
        frame,
    )


def _system_attrs(attrs: Mapping[str, Any], what: str) -> dict[str, int]:
    lacking = [key for key in ATTR_KEYS if key not in attrs]
    if lacking:
        raise ValueError(
            f"{what} lacks {lacking}: the force-volume file records d, N and seed of its series"
        )
    out = {}
    for key in ATTR_KEYS:
        value = attrs[key]
        try:
            out[key] = int(value)
        except (TypeError, ValueError, OverflowError):
            out[key] = None
        if out[key] is None or out[key] != value:
            raise ValueError(f"{what}[{key!r}] must be an integer, got {value!r}")
    return out
