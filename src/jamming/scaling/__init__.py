"""Fitted constants of the paper: B, C, gamma, P_c, A, h_f, delta z_c, and h_f from entropy.

One row of ``results/tables/summary.csv`` per (d, N), from the results files of the
earlier stages (SCIENCE.md section 6):

- ``B``: Delta Z = B N sqrt(P), least squares through the origin over the ladder steps with
  P N^2 >= ``min_pn2`` (the scaling regime P N^2 >> 1; below it Delta Z is O(1) and set by
  finite-size effects), all series pooled. ``B_d`` is the same fit pooled over every N of
  the dimension (the paper's B(d)).
- ``C``, ``gamma``: ln V_f = ln C + Delta Z ln gamma, ordinary least squares on the median
  ln V_f at each Delta Z (series pooled), Delta Z in [``dz_min``, ``dz_max``]. Fitting in
  log space keeps every Delta Z at equal weight although V_f spans hundreds of decades.
- ``P_c``, ``A``: taken from the angoricity stage's fit (``angoricity_fit`` JSON).
- ``h_f = gamma exp(-2 / (B N sqrt(P_c)))`` and ``dz_c = 2 B sqrt(P_c)``.
- ``h_f_entropy``: the second estimate, matching the force-volume entropy
  S_fv = ln P + ln V_f - Delta Z ln h_f to the integral of the measured angoricity
  (see :func:`angoricity_entropy` and :func:`fit_entropy_h_f`).

Errors are bootstrap standard deviations over whole series (seeds): the series are the
independent samples; ladder steps of one series are not. P_c, A and the angoricity curve
come with the angoricity stage's own bootstrap errors only, so they enter the bootstrap of
h_f and dz_c as independent Gaussian draws of that size (an approximation: the two
bootstraps resample the same seeds, so the true errors may be somewhat correlated).

This module does not compute packings, SSS, force volumes or angoricities; it only fits
what those stages wrote.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import pandas as pd

SUMMARY_KIND = "summary_table"
FITS_KIND = "summary_fits"
ENTROPY_KIND = "entropy_comparison"

SUMMARY_COLUMNS = [
    "d", "N", "n_series", "B", "B_err", "gamma", "gamma_err", "C", "C_err",
    "P_c", "P_c_err", "A", "A_err", "A_over_dm", "h_f", "h_f_err", "dz_c", "dz_c_err",
    "h_f_entropy", "h_f_entropy_err", "B_d", "B_d_err",
]

_PATH_RE = re.compile(r"d(?P<d>\d+)[/\\]N(?P<N>\d+)(?:[/\\]seed(?P<seed>\d+))?")


# --------------------------------------------------------------------------- results


@dataclasses.dataclass(frozen=True)
class LinearFit:
    """A least-squares fit y = slope x + intercept, with its diagnostics."""

    slope: float
    intercept: float
    n_points: int
    rms_residual: float
    x_range: tuple[float, float]


@dataclasses.dataclass(frozen=True)
class Estimate:
    """A value, its bootstrap standard deviation and 95% percentile interval."""

    value: float
    err: float
    ci_low: float
    ci_high: float
    n_bootstrap: int

    @classmethod
    def from_replicates(cls, value: float, replicates: np.ndarray) -> "Estimate":
        rep = np.asarray(replicates, dtype=float)
        rep = rep[np.isfinite(rep)]
        if rep.size < 2:
            return cls(float(value), math.nan, math.nan, math.nan, int(rep.size))
        lo, hi = np.percentile(rep, [2.5, 97.5])
        return cls(float(value), float(np.std(rep, ddof=1)), float(lo), float(hi), int(rep.size))

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


# --------------------------------------------------------------------------- pure fits


def fit_B(delta_z: np.ndarray, N: np.ndarray | int, P: np.ndarray, min_pn2: float) -> LinearFit:
    """B from Delta Z = B N sqrt(P), least squares through the origin, over P N^2 >= min_pn2.

    ``N`` may be one number or one per point (pooling several N of one dimension).
    """
    delta_z = np.asarray(delta_z, dtype=float)
    P = np.asarray(P, dtype=float)
    N = np.broadcast_to(np.asarray(N, dtype=float), P.shape)
    if delta_z.shape != P.shape:
        raise ValueError(f"delta_z and P must have the same shape, got {delta_z.shape} and {P.shape}")
    if np.any(P <= 0) or not np.all(np.isfinite(P)):
        raise ValueError("pressures must be finite and positive")
    keep = P * N**2 >= min_pn2
    if np.count_nonzero(keep) < 2:
        raise ValueError(
            f"fewer than 2 ladder steps with P N^2 >= {min_pn2:g} (scaling.B_min_PN2) to fit"
            f" Delta Z = B N sqrt(P); the largest P N^2 is {float(np.max(P * N**2)):.3g}"
        )
    x = N[keep] * np.sqrt(P[keep])
    y = delta_z[keep]
    slope = float(np.dot(x, y) / np.dot(x, x))
    resid = y - slope * x
    return LinearFit(
        slope=slope,
        intercept=0.0,
        n_points=int(keep.sum()),
        rms_residual=float(np.sqrt(np.mean(resid**2))),
        x_range=(float(P[keep].min()), float(P[keep].max())),
    )


def median_log_vf(delta_z: np.ndarray, log_vf: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(distinct Delta Z, median ln V_f at each, number of samples at each)."""
    delta_z = np.asarray(delta_z)
    log_vf = np.asarray(log_vf, dtype=float)
    order = np.argsort(delta_z, kind="stable")
    dz_sorted = delta_z[order]
    values, starts, counts = np.unique(dz_sorted, return_index=True, return_counts=True)
    groups = np.split(log_vf[order], starts[1:])
    medians = np.array([np.median(g) for g in groups])
    return values.astype(float), medians, counts


def fit_force_volume(
    delta_z: np.ndarray, log_vf: np.ndarray, dz_min: int = 1, dz_max: int | None = None
) -> LinearFit:
    """ln V_f = ln C + Delta Z ln gamma on the medians per Delta Z; slope = ln gamma, intercept = ln C."""
    delta_z = np.asarray(delta_z)
    log_vf = np.asarray(log_vf, dtype=float)
    if delta_z.shape != log_vf.shape:
        raise ValueError(f"delta_z and log_V_f must have the same shape, got {delta_z.shape} and {log_vf.shape}")
    keep = np.isfinite(log_vf) & (delta_z >= dz_min)
    if dz_max is not None:
        keep &= delta_z <= dz_max
    dz, med, _ = median_log_vf(delta_z[keep], log_vf[keep])
    if dz.size < 2:
        raise ValueError(
            f"V_f is known at {dz.size} distinct Delta Z in [{dz_min}, {dz_max}], expected at"
            " least 2 to fit V_f = C gamma^(Delta Z)"
        )
    slope, intercept = np.polyfit(dz, med, 1)
    resid = med - (slope * dz + intercept)
    return LinearFit(
        slope=float(slope),
        intercept=float(intercept),
        n_points=int(dz.size),
        rms_residual=float(np.sqrt(np.mean(resid**2))),
        x_range=(float(dz.min()), float(dz.max())),
    )


def h_f_from_pc(gamma: float, B: float, N: float, P_c: float) -> float:
    """h_f = gamma exp(-2 / (B N sqrt(P_c))), the inverse of P_c = [(B N / 2) ln(gamma / h_f)]^-2."""
    return float(gamma * np.exp(-2.0 / (B * N * np.sqrt(P_c))))


def dz_c_from_pc(B: float, P_c: float) -> float:
    """delta z_c = 2 B sqrt(P_c)."""
    return float(2.0 * B * np.sqrt(P_c))


def angoricity_entropy(P: np.ndarray, alpha: np.ndarray, A: float, offset: float) -> np.ndarray:
    """S_ang(P) = integral from P_min to P of alpha_scaled dP', alpha_scaled = (alpha - offset) / A.

    The trapezoid rule is applied in ln P to P alpha_scaled, which is exact for the 1/P
    part (the ladder is logarithmic). Zero at the lowest pressure; P must be increasing.
    """
    P = np.asarray(P, dtype=float)
    alpha = np.asarray(alpha, dtype=float)
    if P.ndim != 1 or P.size < 2 or np.any(np.diff(P) <= 0) or np.any(P <= 0):
        raise ValueError("angoricity pressures must be positive and strictly increasing (at least 2)")
    if not A > 0:
        raise ValueError(f"angoricity prefactor A must be positive, got {A!r}")
    g = P * (alpha - offset) / A
    x = np.log(P)
    steps = 0.5 * (g[1:] + g[:-1]) * np.diff(x)
    return np.concatenate([[0.0], np.cumsum(steps)])


def fit_entropy_h_f(
    P: np.ndarray,
    delta_z: np.ndarray,
    log_vf: np.ndarray,
    P_ang: np.ndarray,
    S_ang: np.ndarray,
) -> LinearFit:
    """ln h_f from S_fv(P) = S_ang(P) + c.

    With S_fv = ln P + ln V_f - Delta Z ln h_f, the points y = ln P + ln V_f - S_ang(P)
    lie on y = Delta Z ln h_f + c: slope = ln h_f, intercept = c. Only force-volume points
    inside the angoricity curve's pressure range are used (S_ang interpolated linearly in
    ln P).
    """
    P = np.asarray(P, dtype=float)
    delta_z = np.asarray(delta_z, dtype=float)
    log_vf = np.asarray(log_vf, dtype=float)
    P_ang = np.asarray(P_ang, dtype=float)
    keep = np.isfinite(log_vf) & (P >= P_ang.min() * (1 - 1e-9)) & (P <= P_ang.max() * (1 + 1e-9))
    if np.unique(delta_z[keep]).size < 2:
        raise ValueError(
            "the force volume is known at fewer than 2 distinct Delta Z inside the angoricity"
            f" pressure range [{P_ang.min():.3g}, {P_ang.max():.3g}]; cannot fit h_f from the entropy"
        )
    s_at = np.interp(np.log(P[keep]), np.log(P_ang), S_ang)
    y = np.log(P[keep]) + log_vf[keep] - s_at
    x = delta_z[keep]
    slope, intercept = np.polyfit(x, y, 1)
    resid = y - (slope * x + intercept)
    return LinearFit(
        slope=float(slope),
        intercept=float(intercept),
        n_points=int(keep.sum()),
        rms_residual=float(np.sqrt(np.mean(resid**2))),
        x_range=(float(P[keep].min()), float(P[keep].max())),
    )


# --------------------------------------------------------------------------- one system


@dataclasses.dataclass
class SystemData:
    """What the fits of one (d, N) need, already read from the results files.

    ``ladder``: columns series, k, P, delta_z (every good ladder step of every series).
    ``forcevolume``: columns series, k, P, delta_z, log_V_f (converged steps only).
    ``curve``: columns P, alpha, alpha_err (the main estimator, sorted by P), or None.
    ``angoricity_fit``: the main estimator's fit dict (A, A_err, P_c, P_c_err, offset,
    A_over_dm, ...), or None.
    """

    d: int
    N: int
    ladder: pd.DataFrame
    forcevolume: pd.DataFrame
    curve: pd.DataFrame | None = None
    angoricity_fit: Mapping[str, Any] | None = None

    @property
    def series(self) -> list:
        return sorted(set(self.ladder["series"]) | set(self.forcevolume["series"]))


@dataclasses.dataclass(frozen=True)
class FitOptions:
    """Fit ranges and bootstrap size (config section ``scaling``)."""

    min_pn2: float = 10.0
    dz_min: int = 1
    dz_max: int | None = None
    n_bootstrap: int = 200
    seed: int = 0
    m: int | None = None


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
    N: int, ladder: Mapping[str, np.ndarray], fv: Mapping[str, np.ndarray], opts: FitOptions,
    P_c: float, A: float, offset: float, curve_P: np.ndarray | None, curve_alpha: np.ndarray | None,
) -> dict[str, float]:
    """Every fitted number from one (possibly resampled) set of series."""
    out = {k: math.nan for k in ("B", "gamma", "C", "h_f", "dz_c", "h_f_entropy", "entropy_c")}
    try:
        b = fit_B(ladder["delta_z"], N, ladder["P"], opts.min_pn2).slope
        fvfit = fit_force_volume(fv["delta_z"], fv["log_V_f"], opts.dz_min, opts.dz_max)
    except ValueError:
        return out
    out["B"] = b
    out["gamma"] = math.exp(fvfit.slope)
    out["C"] = math.exp(fvfit.intercept)
    if np.isfinite(P_c) and P_c > 0:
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


def fit_system(sd: SystemData, opts: FitOptions = FitOptions()) -> tuple[dict[str, float], dict[str, Any]]:
    """All constants of one (d, N): the summary row and a diagnostics record."""
    if sd.ladder.empty:
        raise ValueError(f"d={sd.d}, N={sd.N}: no ladder steps (rigidity series) to fit B")
    if sd.forcevolume.empty:
        raise ValueError(f"d={sd.d}, N={sd.N}: no force volumes to fit V_f = C gamma^(Delta Z)")
    fit = dict(sd.angoricity_fit or {})
    P_c, P_c_err = _num(fit.get("P_c")), _num(fit.get("P_c_err"))
    A, A_err = _num(fit.get("A")), _num(fit.get("A_err"))
    alpha = alpha_err = None
    if sd.curve is not None and fit:
        alpha = sd.curve["alpha"].to_numpy(dtype=float)
        alpha_err = np.nan_to_num(sd.curve["alpha_err"].to_numpy(dtype=float), nan=0.0)

    b_fit = fit_B(sd.ladder["delta_z"].to_numpy(), sd.N, sd.ladder["P"].to_numpy(), opts.min_pn2)
    fv_fit = fit_force_volume(
        sd.forcevolume["delta_z"].to_numpy(), sd.forcevolume["log_V_f"].to_numpy(), opts.dz_min, opts.dz_max
    )
    offset = _num(fit.get("offset"))
    curve_P = None if sd.curve is None else sd.curve["P"].to_numpy(dtype=float)
    lad = _Columns(sd.ladder, ["delta_z", "P"])
    fvc = _Columns(sd.forcevolume, ["delta_z", "P", "log_V_f"])
    point = _fits_once(sd.N, lad.cols, fvc.cols, opts, P_c, A, offset, curve_P, alpha)

    series = sd.series
    rng = np.random.default_rng(opts.seed)
    reps: dict[str, list[float]] = {k: [] for k in point}
    notes: list[str] = []
    if len(series) >= 2 and opts.n_bootstrap >= 2:
        pc_known = np.isfinite(P_c_err)
        a_known = np.isfinite(A_err)
        if np.isfinite(P_c) and not pc_known:
            notes.append("P_c_err unknown: h_f and dz_c errors carry only the series bootstrap")
        for _ in range(opts.n_bootstrap):
            picks = [series[i] for i in rng.integers(0, len(series), len(series))]
            pc_b = P_c
            if pc_known:
                pc_b = P_c + P_c_err * rng.standard_normal()
                while pc_b <= 0:  # a positive crossover pressure is a constraint of the model
                    pc_b = P_c + P_c_err * rng.standard_normal()
            a_b = A + A_err * rng.standard_normal() if a_known else A
            alpha_b = None if alpha is None else alpha + alpha_err * rng.standard_normal(alpha.size)
            one = _fits_once(sd.N, lad.take(picks), fvc.take(picks), opts, pc_b, a_b, offset, curve_P, alpha_b)
            for key, value in one.items():
                reps[key].append(value)
    else:
        notes.append("one series: no bootstrap errors (errors are NaN)")

    est = {key: Estimate.from_replicates(point[key], np.array(reps[key])) for key in point}
    A_over_dm = _num(fit.get("A_over_dm"))
    if not np.isfinite(A_over_dm) and opts.m and np.isfinite(A):
        A_over_dm = A / (sd.d * opts.m)
    row = {
        "d": sd.d, "N": sd.N, "n_series": len(series),
        "B": est["B"].value, "B_err": est["B"].err,
        "gamma": est["gamma"].value, "gamma_err": est["gamma"].err,
        "C": est["C"].value, "C_err": est["C"].err,
        "P_c": P_c, "P_c_err": P_c_err, "A": A, "A_err": A_err, "A_over_dm": A_over_dm,
        "h_f": est["h_f"].value, "h_f_err": est["h_f"].err,
        "dz_c": est["dz_c"].value, "dz_c_err": est["dz_c"].err,
        "h_f_entropy": est["h_f_entropy"].value, "h_f_entropy_err": est["h_f_entropy"].err,
    }
    diagnostics = {
        "d": sd.d, "N": sd.N, "series": [str(s) for s in series],
        "B_fit": {**dataclasses.asdict(b_fit), "range": f"P N^2 >= {opts.min_pn2:g}",
                  "P_range": list(b_fit.x_range)},
        "force_volume_fit": {**dataclasses.asdict(fv_fit), "range": f"Delta Z in [{opts.dz_min}, {opts.dz_max}]",
                             "delta_z_range": list(fv_fit.x_range)},
        "angoricity_fit": {k: fit.get(k) for k in ("estimator", "fit_P_min", "fit_P_max", "chi2_dof", "offset", "n_points", "note") if k in fit},
        "entropy_constant_c": point["entropy_c"],
        "estimates": {k: v.as_dict() for k, v in est.items()},
        "bootstrap_failures": {k: int(opts.n_bootstrap - v.n_bootstrap) for k, v in est.items()} if reps["B"] else {},
        "notes": notes,
    }
    return row, diagnostics


def fit_B_dimension(systems: Sequence[SystemData], opts: FitOptions = FitOptions()) -> dict[int, Estimate]:
    """B(d) pooled over every N of each dimension, bootstrapped over series within each N."""
    rng = np.random.default_rng(opts.seed + 1)
    out: dict[int, Estimate] = {}
    for d in sorted({s.d for s in systems}):
        mine = [s for s in systems if s.d == d]

        def pooled(frames):
            dz = np.concatenate([f["delta_z"] for f, _ in frames])
            P = np.concatenate([f["P"] for f, _ in frames])
            N = np.concatenate([np.full(f["P"].size, n, dtype=float) for f, n in frames])
            return fit_B(dz, N, P, opts.min_pn2).slope

        cols = [(_Columns(s.ladder, ["delta_z", "P"]), s) for s in mine]
        value = pooled([(c.cols, s.N) for c, s in cols])
        reps = []
        if all(len(s.series) >= 2 for s in mine) and opts.n_bootstrap >= 2:
            for _ in range(opts.n_bootstrap):
                frames = []
                for c, s in cols:
                    ser = s.series
                    frames.append((c.take([ser[i] for i in rng.integers(0, len(ser), len(ser))]), s.N))
                try:
                    reps.append(pooled(frames))
                except ValueError:
                    reps.append(math.nan)
        out[d] = Estimate.from_replicates(value, np.array(reps))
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
        return pd.DataFrame(columns=["d", "N", "source", "P", "S_minus_lnP", "S_err", "n"])
    P_ang = sd.curve["P"].to_numpy(dtype=float)
    s_ang = angoricity_entropy(P_ang, sd.curve["alpha"].to_numpy(dtype=float), fit["A"], fit["offset"])
    s_err = np.concatenate(
        [[0.0], np.cumsum(0.5 * np.diff(np.log(P_ang)) * (P_ang[1:] * np.nan_to_num(sd.curve["alpha_err"].to_numpy(dtype=float))[1:]) / fit["A"])]
    )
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
        for k, group in vals.groupby(fv["k"]):
            p = float(fv.loc[group.index, "P"].mean())
            n = len(group)
            err = float(group.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan
            rows.append((source, p, float(group.mean()), err, n))
    out = pd.DataFrame(rows, columns=["source", "P", "S_minus_lnP", "S_err", "n"])
    out.insert(0, "N", sd.N)
    out.insert(0, "d", sd.d)
    return out.sort_values(["source", "P"], ignore_index=True)


def summarize(systems: Sequence[SystemData], opts: FitOptions = FitOptions()):
    """(summary DataFrame, diagnostics dict, entropy curves DataFrame) for all systems."""
    rows, diags, curves = [], [], []
    for sd in sorted(systems, key=lambda s: (s.d, s.N)):
        row, diag = fit_system(sd, opts)
        rows.append(row)
        diags.append(diag)
        curves.append(entropy_curves(sd, row, diag["entropy_constant_c"]))
    b_d = fit_B_dimension(systems, opts)
    for row in rows:
        row["B_d"], row["B_d_err"] = b_d[row["d"]].value, b_d[row["d"]].err
    table = pd.DataFrame(rows, columns=SUMMARY_COLUMNS)
    record = {
        "options": dataclasses.asdict(opts),
        "systems": diags,
        "B_d": {str(d): e.as_dict() for d, e in b_d.items()},
    }
    curves = [c for c in curves if not c.empty]
    ent = pd.concat(curves, ignore_index=True) if curves else pd.DataFrame(
        columns=["d", "N", "source", "P", "S_minus_lnP", "S_err", "n"]
    )
    return table, record, ent


# --------------------------------------------------------------------------- files


def parse_system_path(path: str | Path) -> tuple[int, int, int | None]:
    """(d, N, seed or None) from a results path like .../d3/N256/seed0.h5 or .../d3/N256.csv."""
    m = _PATH_RE.search(str(path))
    if not m:
        raise ValueError(f"{path}: expected a results path containing d<d>/N<N>[/seed<seed>]")
    seed = m.group("seed")
    return int(m.group("d")), int(m.group("N")), None if seed is None else int(seed)


def _good_flag(flags: pd.Series) -> np.ndarray:
    def ok(value) -> bool:
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return True
        if isinstance(value, bytes):
            value = value.decode()
        return str(value).strip() == ""

    return np.array([ok(v) for v in flags], dtype=bool)


def read_ladder(path: str | Path) -> pd.DataFrame:
    """Columns k, P, delta_z of the good steps (empty ``flag``) of one rigidity series."""
    from jamming.rigidity import load_rigidity

    table = pd.DataFrame(load_rigidity(path).table)
    missing = {"k", "P", "delta_z"} - set(table.columns)
    if missing:
        raise ValueError(f"{path}: rigidity table lacks columns {sorted(missing)}")
    if "flag" in table.columns:
        table = table[_good_flag(table["flag"])]
    return table[["k", "P", "delta_z"]].reset_index(drop=True)


def read_forcevolume(path: str | Path) -> pd.DataFrame:
    """Columns k, P, delta_z, log_V_f of the converged, finite steps of one series."""
    from jamming.io import read_csv

    frame, _ = read_csv(path, "forcevolume_series")
    missing = {"k", "P", "delta_z", "log_V_f"} - set(frame.columns)
    if missing:
        raise ValueError(f"{path}: forcevolume table lacks columns {sorted(missing)}")
    keep = np.isfinite(frame["log_V_f"].to_numpy(dtype=float))
    if "converged" in frame.columns:
        conv = frame["converged"].astype(str).str.lower().isin(["true", "1", "1.0"])
        keep &= conv.to_numpy()
    return frame.loc[keep, ["k", "P", "delta_z", "log_V_f"]].reset_index(drop=True)


def fit_path_for(curve_path: str | Path) -> Path:
    """results/angoricity/d{d}/N{N}.csv -> results/angoricity/d{d}/N{N}_fit.json."""
    p = Path(curve_path)
    return p.with_name(p.stem + "_fit.json")


def select_angoricity_fit(doc: Mapping[str, Any], estimator: str, where: Any = "angoricity fit") -> dict:
    """The fit of ``estimator`` from an angoricity_fit document.

    The angoricity stage writes its main estimator's fit at the top level (with
    ``main_estimator``); a fit per estimator may also sit under the estimator's name.
    """
    nested = doc.get(estimator)
    if isinstance(nested, Mapping) and "A" in nested:
        return dict(nested, estimator=estimator)
    main = doc.get("main_estimator")
    if "A" in doc and main in (None, estimator):
        return {k: v for k, v in doc.items() if k not in ("provenance", "jamming_kind")} | {"estimator": estimator}
    have = [k for k, v in doc.items() if isinstance(v, Mapping) and "A" in v] + ([main] if main and "A" in doc else [])
    raise ValueError(f"{where}: no fit for estimator {estimator!r} (has {sorted(have)})")


def read_angoricity(curve_path: str | Path, fit_path: str | Path | None, estimator: str):
    """(curve DataFrame P, alpha, alpha_err of ``estimator``; its fit dict)."""
    from jamming.io import read_csv, read_json

    curve, _ = read_csv(curve_path, "angoricity_curve")
    fit_path = Path(fit_path or fit_path_for(curve_path))
    doc = read_json(fit_path, "angoricity_fit")
    fit = select_angoricity_fit(doc, estimator, fit_path)
    curve = curve[curve["estimator"] == estimator].sort_values("P", ignore_index=True)
    if len(curve) < 2:
        raise ValueError(f"{curve_path}: fewer than 2 points of estimator {estimator!r}")
    return curve[["P", "alpha", "alpha_err"]], fit


def load_systems(
    rigidity: Iterable[str | Path],
    forcevolume: Iterable[str | Path],
    angoricity: Iterable[str | Path] = (),
    estimator: str = "logistic",
) -> list[SystemData]:
    """Group the per-series files by (d, N) (from their paths) and read them."""
    ladders: dict[tuple[int, int], list[pd.DataFrame]] = {}
    fvs: dict[tuple[int, int], list[pd.DataFrame]] = {}
    for store, paths, reader in ((ladders, rigidity, read_ladder), (fvs, forcevolume, read_forcevolume)):
        for path in paths:
            d, n, seed = parse_system_path(path)
            if seed is None:
                raise ValueError(f"{path}: expected a per-series path .../d<d>/N<N>/seed<seed>.*")
            frame = reader(path)
            frame.insert(0, "series", seed)
            store.setdefault((d, n), []).append(frame)
    curves = {}
    for path in angoricity:
        d, n, _ = parse_system_path(path)
        curves[(d, n)] = read_angoricity(path, None, estimator)
    keys = sorted(set(ladders) | set(fvs))
    out = []
    for key in keys:
        if key not in ladders or key not in fvs:
            raise ValueError(f"d={key[0]}, N={key[1]}: need both rigidity and forcevolume series files")
        curve, fit = curves.get(key, (None, None))
        out.append(SystemData(
            d=key[0], N=key[1],
            ladder=pd.concat(ladders[key], ignore_index=True),
            forcevolume=pd.concat(fvs[key], ignore_index=True),
            curve=curve, angoricity_fit=fit,
        ))
    return out


def write_summary(table: pd.DataFrame, record: Mapping, curves: pd.DataFrame, summary_path, fits_path, entropy_path, provenance):
    """Write summary.csv, its diagnostics JSON and the entropy-comparison curves."""
    from jamming.io import write_csv, write_json

    write_csv(summary_path, table, SUMMARY_KIND, provenance)
    write_json(fits_path, record, FITS_KIND, provenance)
    write_csv(entropy_path, curves, ENTROPY_KIND, provenance)


def load_summary(path: str | Path) -> pd.DataFrame:
    """The summary table, checked for its columns."""
    from jamming.io import read_csv

    table, _ = read_csv(path, SUMMARY_KIND)
    missing = set(SUMMARY_COLUMNS) - set(table.columns)
    if missing:
        raise ValueError(f"{path}: summary table lacks columns {sorted(missing)}")
    return table


def load_entropy_curves(path: str | Path) -> pd.DataFrame:
    """The entropy-comparison curves written by :func:`write_summary`."""
    from jamming.io import read_csv

    table, _ = read_csv(path, ENTROPY_KIND)
    return table
