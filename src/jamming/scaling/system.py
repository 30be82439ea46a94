"""The constants of one (d, N) with bootstrap errors over whole series, and B(d) over N.

Errors are bootstrap standard deviations over whole series (seeds): the series are the
independent samples; ladder steps of one series are not. P_c and A come with the
angoricity stage's own bootstrap errors only, so they enter the bootstrap of h_f and dz_c
as Gaussian draws of that size (an approximation: the two bootstraps resample the same
seeds, so the true errors may be somewhat correlated). The scaled angoricity curve of the
entropy match is drawn whole, from the per-series influence the angoricity fit records
(:mod:`jamming.angoricity.draws`), so that the chain's cumulative errors stay correlated
along it; with a fit file without them (one series) the curve is taken as exact.

Failed force-volume steps (``SystemData.fv_failed``) are not in the fits; they are
counted and named in the notes. The force-volume constants are bootstrapped over the
series that have force volumes only: a series without any (``fv_empty``, or none usable)
cannot stand in for a measured one, so it never makes an error bar smaller. When every
series has force volumes, one resample of seeds serves both fits (B and gamma stay
correlated as measured); otherwise the force-volume series are resampled on their own.
With fewer than two such series the force-volume errors are NaN, with a note. A resample
whose force-volume fit fails loses gamma and C only, not B.

This module works on tables already read (:class:`SystemData`); it must not read or
write files (:mod:`jamming.scaling.inputs` and :mod:`jamming.scaling.summary` do).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from jamming.estimate import Estimate
from jamming.scaling.fits import (
    angoricity_entropy,
    dz_c_from_pc,
    fit_B,
    fit_entropy_h_f,
    fit_force_volume,
    h_f_from_pc,
)

__all__ = [
    "BootstrapEstimate",
    "FitOptions",
    "SystemData",
    "entropy_curves",
    "fit_B_dimension",
    "fit_system",
]

ENTROPY_COLUMNS = ["d", "N", "source", "P", "S_minus_lnP", "S_err", "n"]


@dataclasses.dataclass
class SystemData:
    """What the fits of one (d, N) need, already read from the results files.

    ``ladder``: columns series, k, P, delta_z (every good ladder step of every series).
    ``forcevolume``: columns series, k, P, delta_z, log_V_f (converged steps only).
    ``curve``: columns P, alpha, alpha_err (the main estimator, sorted by P), or None.
    ``angoricity_fit``: the main estimator's fit dict (A, A_err, P_c, P_c_err, offset,
    A_over_dm, ...), or None.
    ``fv_failed``: columns series, k, P, delta_z, note: force-volume steps without a usable
    value (left out of ``forcevolume``). ``fv_empty``: the series whose force-volume file
    has no step at all (the ladder ended above the force-volume range).
    """

    d: int
    N: int
    ladder: pd.DataFrame
    forcevolume: pd.DataFrame
    curve: pd.DataFrame | None = None
    angoricity_fit: Mapping[str, Any] | None = None
    fv_failed: pd.DataFrame | None = None
    fv_empty: tuple = ()

    @property
    def series(self) -> list:
        return sorted(set(self.ladder["series"]) | set(self.forcevolume["series"]))

    @property
    def fv_series(self) -> list:
        """The series with at least one usable force volume."""
        return sorted(set(self.forcevolume["series"]))


@dataclasses.dataclass(frozen=True)
class FitOptions:
    """Fit ranges and bootstrap size (config section ``scaling``, and ``localpressure.m``).

    ``min_pn2`` is ``scaling.B_min_PN2``, ``max_P`` is ``scaling.B_max_P`` (the B fit
    uses the steps with P N^2 >= min_pn2 and P <= max_P; ``inf``: no upper bound),
    ``dz_min``/``dz_max`` are
    ``scaling.fv_delta_z_min``/``fv_delta_z_max`` (``None``: no upper bound),
    ``n_bootstrap`` is ``scaling.n_bootstrap``, ``m`` is ``localpressure.m`` (used for
    A/(d m) only where the angoricity fit lacks it; ``None``: not computed). Defaults
    live in the schema only: use :meth:`from_config`.
    """

    min_pn2: float
    max_P: float
    dz_min: int
    dz_max: int | None
    n_bootstrap: int
    m: int | None
    seed: int = 0  # seed of the bootstrap's random numbers, not a config key

    def __post_init__(self):
        if not (math.isfinite(self.min_pn2) and self.min_pn2 > 0):
            raise ValueError(f"min_pn2 (scaling.B_min_PN2) must be positive, got {self.min_pn2}")
        if not self.max_P > 0:  # also refuses NaN; inf is no upper bound
            raise ValueError(f"max_P (scaling.B_max_P) must be positive, got {self.max_P}")
        if self.n_bootstrap < 0:
            raise ValueError(
                f"n_bootstrap (scaling.n_bootstrap) must be >= 0, got {self.n_bootstrap}"
            )
        if self.dz_max is not None and self.dz_max < self.dz_min:
            raise ValueError(
                f"dz_max={self.dz_max} must be >= dz_min={self.dz_min}"
                " (scaling.fv_delta_z_max, scaling.fv_delta_z_min)"
            )

    @classmethod
    def from_config(cls, config: Mapping[str, Any] | None = None, **overrides) -> FitOptions:
        """Options from a validated scene config (``None``: the schema's defaults).

        ``overrides`` replace single fields, e.g. ``FitOptions.from_config(n_bootstrap=20)``.
        """
        from jamming.config import section_defaults

        if config is None:
            scaling = section_defaults("scaling")
            m = section_defaults("localpressure")["m"]
        else:
            scaling, m = config["scaling"], config["localpressure"]["m"]
        fields = {
            "min_pn2": scaling["B_min_PN2"],
            "max_P": scaling["B_max_P"],
            "dz_min": scaling["fv_delta_z_min"],
            "dz_max": scaling["fv_delta_z_max"],
            "n_bootstrap": scaling["n_bootstrap"],
            "m": m,
        }
        return cls(**{**fields, **overrides})


@dataclasses.dataclass
class BootstrapEstimate(Estimate):
    """An :class:`~jamming.estimate.Estimate` with its bootstrap's 95 % percentile interval.

    ``stderr`` is the standard deviation of the finite replicates; ``n_bootstrap`` counts
    them. In files (:meth:`as_dict`) the error is ``err``, beside the quantity's name.
    """

    ci_low: float = math.nan
    ci_high: float = math.nan
    n_bootstrap: int = 0

    @classmethod
    def from_replicates(cls, value: float, replicates: np.ndarray) -> BootstrapEstimate:
        rep = np.asarray(replicates, dtype=float)
        rep = rep[np.isfinite(rep)]
        converged = bool(np.isfinite(value))
        if rep.size < 2:
            note = f"{rep.size} finite bootstrap replicates: no error"
            return cls(
                float(value), math.nan, converged, {"note": note}, math.nan, math.nan, int(rep.size)
            )
        lo, hi = np.percentile(rep, [2.5, 97.5])
        return cls(
            float(value),
            float(np.std(rep, ddof=1)),
            converged,
            {},
            float(lo),
            float(hi),
            int(rep.size),
        )

    def as_dict(self) -> dict[str, float]:
        """The form written to ``summary_fits.json``."""
        return {
            "value": self.value,
            "err": self.stderr,
            "ci_low": self.ci_low,
            "ci_high": self.ci_high,
            "n_bootstrap": self.n_bootstrap,
        }


class _Columns:
    """A frame's numeric columns as arrays, resampled by whole series without pandas."""

    def __init__(self, frame: pd.DataFrame, names: Sequence[str]):
        self.cols = {n: frame[n].to_numpy(dtype=float) for n in names}
        labels = frame["series"].to_numpy()
        self.index = {s: np.flatnonzero(labels == s) for s in pd.unique(labels)}

    def take(self, picks: Sequence) -> dict[str, np.ndarray]:
        parts = [self.index[s] for s in picks if s in self.index]
        idx = np.concatenate(parts) if parts else np.zeros(0, dtype=int)
        return {n: c[idx] for n, c in self.cols.items()}


def _fits_once(
    N: int,
    ladder: Mapping[str, np.ndarray],
    fv: Mapping[str, np.ndarray],
    opts: FitOptions,
    P_c: float,
    A: float,
    offset: float,
    curve_P: np.ndarray | None,
    curve_alpha: np.ndarray | None,
) -> dict[str, float]:
    """Every fitted number from one (possibly resampled) set of series."""
    out = {k: math.nan for k in ("B", "gamma", "C", "h_f", "dz_c", "h_f_entropy", "entropy_c")}
    # B and the force-volume fit fail on their own: one failing must not take the other along.
    try:
        out["B"] = b = fit_B(ladder["delta_z"], N, ladder["P"], opts.min_pn2, opts.max_P).slope
    except ValueError:
        return out
    try:
        fvfit = fit_force_volume(fv["delta_z"], fv["log_V_f"], opts.dz_min, opts.dz_max)
        out["gamma"] = math.exp(fvfit.slope)
        out["C"] = math.exp(fvfit.intercept)
    except ValueError:
        pass
    if np.isfinite(P_c) and P_c > 0:
        if np.isfinite(out["gamma"]):
            out["h_f"] = h_f_from_pc(out["gamma"], b, N, P_c)
        out["dz_c"] = dz_c_from_pc(b, P_c)
    if curve_alpha is not None and np.isfinite(A) and A > 0:
        try:
            s_ang = angoricity_entropy(curve_P, curve_alpha, A, offset)
            ent = fit_entropy_h_f(fv["P"], fv["delta_z"], fv["log_V_f"], curve_P, s_ang)
            out["h_f_entropy"] = math.exp(ent.slope)
            out["entropy_c"] = ent.intercept
        except ValueError:
            pass
    return out


def _num(value) -> float:
    return math.nan if value is None else float(value)


def _bootstrap(
    sd, opts, point, lad, fvc, P_c, P_c_err, A, A_err, offset, curve_P, alpha, alpha_err
):
    """Replicates of every fitted number over series resampled with replacement; notes."""
    series = sd.series
    fv_series = sd.fv_series
    joint = fv_series == series
    rng = np.random.default_rng(opts.seed)
    reps: dict[str, list[float]] = {k: [] for k in point}
    notes: list[str] = []
    if len(series) < 2 or opts.n_bootstrap < 2:
        notes.append("one series: no bootstrap errors (errors are NaN)")
        return reps, notes
    if len(fv_series) < 2:
        notes.append(
            f"{len(fv_series)} series with force volumes: no bootstrap errors for gamma, C,"
            " h_f, h_f_entropy (errors are NaN)"
        )
    pc_known = np.isfinite(P_c_err)
    a_known = np.isfinite(A_err)
    if np.isfinite(P_c) and not pc_known:
        notes.append("P_c_err unknown: h_f and dz_c errors carry only the series bootstrap")
    for _ in range(opts.n_bootstrap):
        picks = [series[i] for i in rng.integers(0, len(series), len(series))]
        if joint:
            fv_picks = picks
        elif len(fv_series) >= 2:
            fv_picks = [fv_series[i] for i in rng.integers(0, len(fv_series), len(fv_series))]
        else:
            fv_picks = []  # no resample of the force volumes: their errors stay NaN
        pc_b = P_c
        if pc_known:
            pc_b = P_c + P_c_err * rng.standard_normal()
            while pc_b <= 0:  # a positive crossover pressure is a constraint of the model
                pc_b = P_c + P_c_err * rng.standard_normal()
        a_b = A + A_err * rng.standard_normal() if a_known else A
        # a draw of the whole scaled curve: cumulative errors correlated along the chain
        alpha_b = alpha if alpha is None or alpha_err is None else alpha_err.draw(rng)
        one = _fits_once(
            sd.N, lad.take(picks), fvc.take(fv_picks), opts, pc_b, a_b, offset, curve_P, alpha_b
        )
        for key, value in one.items():
            reps[key].append(value)
    return reps, notes


def fit_system(sd: SystemData, opts: FitOptions) -> tuple[dict[str, float], dict[str, Any]]:
    """All constants of one (d, N): the summary row and a diagnostics record."""
    if sd.ladder.empty:
        raise ValueError(f"d={sd.d}, N={sd.N}: no ladder steps (rigidity series) to fit B")
    fit = dict(sd.angoricity_fit or {})
    P_c, P_c_err = _num(fit.get("P_c")), _num(fit.get("P_c_err"))
    A, A_err = _num(fit.get("A")), _num(fit.get("A_err"))
    # The entropy match integrates (alpha - offset) / A. Its bootstrap draws the whole
    # scaled curve with A, c1 and the offset refitted (jamming.angoricity.draws): the
    # chain's cumulative errors stay correlated, and A's error is not counted twice.
    from jamming.angoricity.draws import ScaledCurveDraws, has_curve_draws

    alpha = alpha_err = None
    if sd.curve is not None and fit and np.isfinite(A) and A > 0:
        alpha = (sd.curve["alpha"].to_numpy(dtype=float) - _num(fit.get("offset"))) / A
        if has_curve_draws(fit):
            alpha_err = ScaledCurveDraws(fit, sd.curve["P"].to_numpy(dtype=float))

    b_fit = fit_B(
        sd.ladder["delta_z"].to_numpy(),
        sd.N,
        sd.ladder["P"].to_numpy(),
        opts.min_pn2,
        opts.max_P,
    )
    fv_notes = _force_volume_notes(sd)
    try:
        fv_fit = fit_force_volume(
            sd.forcevolume["delta_z"].to_numpy(dtype=float),
            sd.forcevolume["log_V_f"].to_numpy(dtype=float),
            opts.dz_min,
            opts.dz_max,
        )
    except ValueError as exc:
        fv_fit = None
        fv_notes.append(f"no force-volume fit: {exc}; gamma, C, h_f are NaN")
    curve_P = None if sd.curve is None else sd.curve["P"].to_numpy(dtype=float)
    lad = _Columns(sd.ladder, ["delta_z", "P"])
    fvc = _Columns(sd.forcevolume, ["delta_z", "P", "log_V_f"])
    # alpha is already (alpha - offset) / A: A = 1, offset = 0 for the entropy integral
    point = _fits_once(sd.N, lad.cols, fvc.cols, opts, P_c, 1.0, 0.0, curve_P, alpha)
    reps, notes = _bootstrap(
        sd, opts, point, lad, fvc, P_c, P_c_err, 1.0, math.nan, 0.0, curve_P, alpha, alpha_err
    )

    notes = fv_notes + notes
    est = {key: BootstrapEstimate.from_replicates(point[key], np.array(reps[key])) for key in point}
    failures = (
        {k: int(opts.n_bootstrap - v.n_bootstrap) for k, v in est.items()} if reps["B"] else {}
    )
    for key in ("B", "gamma", "C"):
        lost = failures.get(key, 0)
        if lost and np.isfinite(est[key].stderr):
            notes.append(
                f"{key}: {lost} of {opts.n_bootstrap} bootstrap resamples could not be fitted"
                " and are left out of its error"
            )
    A_over_dm = _num(fit.get("A_over_dm"))
    if not np.isfinite(A_over_dm) and opts.m and np.isfinite(A):
        A_over_dm = A / (sd.d * opts.m)
    n_failed = 0 if sd.fv_failed is None else len(sd.fv_failed)
    row = {
        "d": sd.d,
        "N": sd.N,
        "n_series": len(sd.series),
        "n_fv_series": len(sd.fv_series),
        "n_fv_failed": n_failed,
    }
    for key in ("B", "gamma", "C"):
        row[key], row[f"{key}_err"] = est[key].value, est[key].stderr
    row.update({"P_c": P_c, "P_c_err": P_c_err, "A": A, "A_err": A_err, "A_over_dm": A_over_dm})
    for key in ("h_f", "dz_c", "h_f_entropy"):
        row[key], row[f"{key}_err"] = est[key].value, est[key].stderr
    angoricity_keys = (
        "estimator",
        "fit_P_min",
        "fit_P_max",
        "chi2_dof",
        "offset",
        "n_points",
        "note",
    )
    diagnostics = {
        "d": sd.d,
        "N": sd.N,
        "series": [str(s) for s in sd.series],
        "B_fit": {
            **dataclasses.asdict(b_fit),
            "range": f"P N^2 >= {opts.min_pn2:g}, P <= {opts.max_P:g}",
            "P_range": list(b_fit.x_range),
        },
        "force_volume_fit": {
            **({} if fv_fit is None else dataclasses.asdict(fv_fit)),
            "range": f"Delta Z in [{opts.dz_min}, {opts.dz_max}]",
            "delta_z_range": None if fv_fit is None else list(fv_fit.x_range),
            "series": [str(s) for s in sd.fv_series],
            "failed_steps": _failed_records(sd),
        },
        "angoricity_fit": {k: fit.get(k) for k in angoricity_keys if k in fit},
        "entropy_constant_c": point["entropy_c"],
        "estimates": {k: v.as_dict() for k, v in est.items()},
        "bootstrap_failures": failures,
        "notes": notes,
    }
    row["notes"] = "; ".join(notes)
    return row, diagnostics


def _failed_records(sd: SystemData) -> list[dict[str, Any]]:
    if sd.fv_failed is None or sd.fv_failed.empty:
        return []
    return [
        {"series": str(r.series), "k": int(r.k), "delta_z": int(r.delta_z), "note": str(r.note)}
        for r in sd.fv_failed.itertuples()
    ]


def _force_volume_notes(sd: SystemData, shown: int = 5) -> list[str]:
    """What the force-volume fit leaves out: failed steps, series without force volumes."""
    notes = []
    failed = sd.fv_failed
    if failed is not None and not failed.empty:
        named = [
            f"seed {r.series} k={int(r.k)} ({r.note})" for r in failed.head(shown).itertuples()
        ]
        more = f" and {len(failed) - shown} more" if len(failed) > shown else ""
        notes.append(
            f"{len(failed)} force-volume steps failed or did not converge and are left out of"
            f" the V_f fit: {', '.join(named)}{more}"
        )
    empty = [s for s in sd.series if s in set(sd.fv_empty)]
    if empty:
        notes.append(
            f"{len(empty)} series without any force-volume step (the ladder ended above the"
            f" force-volume range; used for B only): seeds {empty}"
        )
    lacking = [s for s in sd.series if s not in set(sd.fv_series) and s not in set(empty)]
    if lacking:
        notes.append(f"series without a usable force volume (used for B only): seeds {lacking}")
    return notes


def fit_B_dimension(
    systems: Sequence[SystemData], opts: FitOptions
) -> dict[int, BootstrapEstimate]:
    """B(d) pooled over every N of each dimension, bootstrapped over series within each N."""
    rng = np.random.default_rng(opts.seed + 1)
    out: dict[int, BootstrapEstimate] = {}

    def pooled(frames):
        dz = np.concatenate([f["delta_z"] for f, _ in frames])
        P = np.concatenate([f["P"] for f, _ in frames])
        N = np.concatenate([np.full(f["P"].size, n, dtype=float) for f, n in frames])
        return fit_B(dz, N, P, opts.min_pn2, opts.max_P).slope

    for d in sorted({s.d for s in systems}):
        mine = [s for s in systems if s.d == d]
        cols = [(_Columns(s.ladder, ["delta_z", "P"]), s) for s in mine]
        value = pooled([(c.cols, s.N) for c, s in cols])
        reps = []
        if all(len(s.series) >= 2 for s in mine) and opts.n_bootstrap >= 2:
            for _ in range(opts.n_bootstrap):
                frames = []
                for c, s in cols:
                    ser = s.series
                    picks = [ser[i] for i in rng.integers(0, len(ser), len(ser))]
                    frames.append((c.take(picks), s.N))
                try:
                    reps.append(pooled(frames))
                except ValueError:
                    reps.append(math.nan)
        out[d] = BootstrapEstimate.from_replicates(value, np.array(reps))
    return out


def entropy_curves(sd: SystemData, row: Mapping[str, float], c: float) -> pd.DataFrame:
    """The curves of the entropy comparison figure, all minus ln P (common to both).

    source = "angoricity": S_ang(P) + c - ln P (c from the h_f_entropy fit);
    source = "force_volume": mean over series of S_fv - ln P = ln V_f - Delta Z ln h_f_entropy,
    per ladder step; source = "force_volume_pc": the same with h_f from P_c and its own
    additive constant (mean residual).
    """
    rows = []
    fit = sd.angoricity_fit or {}
    if sd.curve is None or not fit or not np.isfinite(row["h_f_entropy"]):
        return pd.DataFrame(columns=ENTROPY_COLUMNS)
    P_ang = sd.curve["P"].to_numpy(dtype=float)
    s_ang = angoricity_entropy(
        P_ang, sd.curve["alpha"].to_numpy(dtype=float), fit["A"], fit["offset"]
    )
    # S_ang's error from draws of the scaled curve (jamming.angoricity.draws): the chain's
    # errors are cumulative and correlated along it, not independent per step
    from jamming.angoricity.draws import draw_scaled_curves, has_curve_draws

    s_err = np.full(P_ang.size, np.nan)
    if has_curve_draws(fit):
        draws = draw_scaled_curves(fit, np.random.default_rng(0), 200, P_ang)
        s_err = np.std([angoricity_entropy(P_ang, a, 1.0, 0.0) for a in draws], axis=0, ddof=1)
    for p, s, e in zip(P_ang, s_ang, s_err):
        rows.append(("angoricity", p, s + c - math.log(p), e, 0))
    fv = sd.forcevolume
    fv = fv[(fv["P"] >= P_ang.min() * (1 - 1e-9)) & (fv["P"] <= P_ang.max() * (1 + 1e-9))]
    ln_h = math.log(row["h_f_entropy"])
    variants = [("force_volume", ln_h, 0.0)]
    if np.isfinite(row["h_f"]) and row["h_f"] > 0:
        ln_h_pc = math.log(row["h_f"])
        s_at = np.interp(np.log(fv["P"]), np.log(P_ang), s_ang)
        resid = np.log(fv["P"]) + fv["log_V_f"] - fv["delta_z"] * ln_h_pc - s_at
        variants.append(("force_volume_pc", ln_h_pc, float(np.mean(resid)) - c))
    for source, lnh, shift in variants:
        vals = fv["log_V_f"] - fv["delta_z"] * lnh - shift
        for _, group in vals.groupby(fv["k"]):
            p = float(fv.loc[group.index, "P"].mean())
            n = len(group)
            err = float(group.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan
            rows.append((source, p, float(group.mean()), err, n))
    out = pd.DataFrame(rows, columns=ENTROPY_COLUMNS[2:])
    out.insert(0, "N", sd.N)
    out.insert(0, "d", sd.d)
    return out.sort_values(["source", "P"], ignore_index=True)
