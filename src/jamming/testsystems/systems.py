"""Synthetic systems for the scaling fits: series that follow the paper's model exactly.

:func:`synthetic_system` builds one (d, N) as the scaling stage reads it
(:class:`jamming.scaling.SystemData`): ladders with Delta Z = B N sqrt(P), force volumes
ln V_f = ln C + Delta Z ln gamma, and an angoricity curve
alpha = A (1/P + 1/sqrt(P_c P)) + offset whose P_c gives h_f back through
P_c = [(B N / 2) ln(gamma / h_f)]^-2, all with the constants of a :class:`ScalingModel`
(optionally with Gaussian noise per series). :func:`write_synthetic_files` writes them
with the force-volume and angoricity stages' own writers, so that readers, the
``jamming scaling`` command and the figures can be run on files with known answers.

This module must not fit anything: it only makes data whose fits are known.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd

__all__ = [
    "SCALING_MODEL",
    "ScalingModel",
    "SyntheticFiles",
    "synthetic_system",
    "write_synthetic_files",
]


@dataclasses.dataclass(frozen=True)
class ScalingModel:
    """The constants of the paper's model that a synthetic system follows."""

    B: float = 2.1
    gamma: float = 0.03
    C: float = 0.8
    A: float = 70.0
    offset: float = -12.5
    h_f: float = 1e-3

    def P_c(self, N: int) -> float:
        """P_c = [(B N / 2) ln(gamma / h_f)]^-2, the crossover pressure that gives h_f."""
        return ((self.B * N / 2) * math.log(self.gamma / self.h_f)) ** -2


#: The model of the tests: B of d = 2, h_f an order of magnitude below gamma.
SCALING_MODEL = ScalingModel()


def synthetic_system(
    d: int = 2,
    N: int = 128,
    n_series: int = 4,
    per_decade: int = 20,
    noise_dz: float = 0.0,
    noise_lv: float = 0.0,
    curve_per_decade: int | None = None,
    rng: np.random.Generator | None = None,
    integer_dz: bool = False,
    model: ScalingModel = SCALING_MODEL,
    m: int = 50,
):
    """One (d, N) of ``n_series`` series on a ladder P = 1e-2 10^(k / per_decade), k in [-3 per_decade, per_decade].

    ``noise_dz``, ``noise_lv``: standard deviations of Gaussian noise on Delta Z and on
    ln V_f per step; ``integer_dz`` rounds Delta Z to whole non-negative numbers; force
    volumes only where Delta Z <= 40 (as the stage). The angoricity curve has
    ``curve_per_decade`` points per decade (default ``per_decade``) and no error; its fit
    dict holds the model's A, P_c, offset and A / (d m).
    """
    from jamming.scaling import SystemData

    rng = rng or np.random.default_rng(0)
    k = np.arange(-3 * per_decade, per_decade + 1)
    P = 1e-2 * 10.0 ** (k / per_decade)
    P_c = model.P_c(N)
    ladders, fvs = [], []
    for s in range(n_series):
        dz = model.B * N * np.sqrt(P) + noise_dz * rng.standard_normal(P.size)
        if integer_dz:
            dz = np.maximum(np.round(dz), 0)
        ladders.append(pd.DataFrame({"series": s, "k": k, "P": P, "delta_z": dz}))
        lv = math.log(model.C) + dz * math.log(model.gamma)
        lv = lv + noise_lv * rng.standard_normal(P.size)
        keep = dz <= 40
        fvs.append(
            pd.DataFrame(
                {"series": s, "k": k[keep], "P": P[keep], "delta_z": dz[keep], "log_V_f": lv[keep]}
            )
        )
    cpd = curve_per_decade or per_decade
    kc = np.arange(-3 * cpd, cpd + 1)
    P_grid = 1e-2 * 10.0 ** (kc / cpd)
    alpha = model.A * (1 / P_grid + 1 / np.sqrt(P_c * P_grid)) + model.offset
    curve = pd.DataFrame({"P": P_grid, "alpha": alpha, "alpha_err": np.zeros_like(alpha)})
    fit = {
        "A": model.A,
        "A_err": 0.0,
        "P_c": P_c,
        "P_c_err": 0.0,
        "offset": model.offset,
        "A_over_dm": model.A / (d * m),
    }
    return SystemData(
        d, N, pd.concat(ladders, ignore_index=True), pd.concat(fvs, ignore_index=True), curve, fit
    )


@dataclasses.dataclass
class SyntheticFiles:
    """Paths written by :func:`write_synthetic_files`.

    ``rigidity``: the paths a rigidity series of each (d, N, seed) would have, and
    ``rigidity_series``: for each of them what ``jamming.rigidity.load_rigidity`` would
    return (``.path``, ``.attrs`` d, N, seed, ``.table`` with k, P, delta_z, flag). The
    rigidity stage writes its files only from real packings, so a test puts these in
    place of ``load_rigidity``.
    """

    forcevolume: list[Path]
    angoricity: list[Path]
    rigidity: list[Path]
    rigidity_series: dict[str, SimpleNamespace]

    def load_rigidity(self, path) -> SimpleNamespace:
        """A stand-in for ``jamming.rigidity.load_rigidity`` on these files."""
        return self.rigidity_series[str(path)]


def write_synthetic_files(
    root: str | Path,
    systems: Sequence,
    estimator: str = "logistic",
    fit_extra: dict | None = None,
    m: int = 50,
) -> SyntheticFiles:
    """Write the force volumes and angoricity of ``systems`` under ``root`` in the stages' layouts.

    ``root/forcevolume/d{d}/N{N}/seed{s}.csv`` through ``jamming.forcevolume.write_forcevolume``
    (V_f_err = 0, method "exact", converged where ln V_f is finite),
    ``root/angoricity/d{d}/N{N}.csv`` and its ``_fit.json`` through
    ``jamming.angoricity.write_curve`` / ``write_fit`` (``estimator`` only; ``fit_extra``
    is added to the fit, e.g. a fit range; ``m`` is the cluster size the files record).
    """
    from jamming import io
    from jamming.angoricity import fit_path_for, write_curve, write_fit
    from jamming.forcevolume import write_forcevolume

    root = Path(root)
    out = SyntheticFiles([], [], [], {})
    for sd in systems:
        for s in sd.series:
            fv = sd.forcevolume[sd.forcevolume["series"] == s]
            finite = np.isfinite(fv["log_V_f"].to_numpy(dtype=float))
            table = fv.drop(columns="series").assign(
                V_f=np.exp(fv["log_V_f"]), V_f_err=0.0, log_V_f_err=0.0, method="exact",
                seconds=0.0, converged=finite, note="",
            )  # fmt: skip
            path = root / f"forcevolume/d{sd.d}/N{sd.N}/seed{s}.csv"
            attrs = {"d": sd.d, "N": sd.N, "seed": int(s)}
            write_forcevolume(path, table, attrs, None, io.provenance(None, int(s)))
            out.forcevolume.append(path)
            rig = root / f"rigidity/d{sd.d}/N{sd.N}/seed{s}.h5"
            ladder = sd.ladder[sd.ladder["series"] == s].drop(columns="series").assign(flag="")
            out.rigidity.append(rig)
            out.rigidity_series[str(rig)] = SimpleNamespace(
                path=rig, attrs=attrs, table=ladder.reset_index(drop=True)
            )
        if sd.curve is None:
            continue
        curve_path = root / f"angoricity/d{sd.d}/N{sd.N}.csv"
        fit = {**sd.angoricity_fit, **(fit_extra or {})}
        doc = {
            "d": sd.d, "N": sd.N, "m": m, "main_estimator": estimator,
            "n_series": len(sd.series), "estimators": {estimator: fit}, **fit,
        }  # fmt: skip
        frame = sd.curve.assign(estimator=estimator, n_series=len(sd.series))
        write_curve(curve_path, frame, doc, io.provenance(None))
        write_fit(fit_path_for(curve_path), doc, io.provenance(None))
        out.angoricity.append(curve_path)
    return out
