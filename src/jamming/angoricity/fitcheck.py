"""How honest the angoricity fit is: repeats of the whole stage on scene-like ladders.

Every repeat draws the series of :func:`jamming.testsystems.ladders.scene_ladder_series`
(the default scene's shape: 4 series, N = 256, m = 20, 1000 clusters per step, 20 steps
per decade, noise correlated along each series' ladder) over nine decades of P with a
known angoricity, and runs :func:`jamming.angoricity.analyze` on them (logistic, the
scene's bootstrap). Two cases:

- ``model``: alpha = A (1/P + 1/sqrt(P_c P)) with A = 42, P_c = 1e-3. Measured: how often
  the 95 % intervals of A and P_c and the 95 % error bars of the points alpha - offset
  cover the truth, the mean relative error of A and P_c (bias), the mean chi^2/dof, the
  median collapse deviation, and how often a warning is raised (false alarms);
- ``one_series``: the model case with a single series (no error bars): the bias of A and
  P_c from a sample of small effective size, which pooling four series mostly removes;
- ``onsets``: every series follows the model up to an onset of its own (log-uniform in
  [0.03, 1]) and leaves it above (steps 70 % smaller), so the range the data find moves
  with the series drawn. Measured: coverage of A and P_c with the range re-found in every
  replicate (the stage's errors) and with it kept (``*_fixed``), over all repeats and
  over those whose range stops below the top (``*_detected``: the departure found);
- ``crossover``: a density of states whose width triples around P = 1e-4
  (:func:`~jamming.testsystems.ladders.crossover_alpha`), which the model does not
  describe. Measured: how often a warning is raised (it should be always), chi^2/dof and
  the collapse deviation.

Every row also holds the median ratio of the stage's P_c_err to the fixed-range one
(``err_ratio_P_c``) and how often a replicate chose another top (``other_top_mean``);
``reselect_cpu_ms``: CPU time of re-finding the range in 1000 replicates of a 150-step
ladder (:func:`reselect_cost`, the model row), against one fixed-range refit
(``fixed_cpu_ms``).

:func:`fit_check` writes ``angoricity_fit.csv`` (one row per case) and the chart
``angoricity_fit.{pdf,png}`` (the z-scores of A and P_c against the Student t with
n_series - 1 degrees of freedom they should follow). ``benchmarks/bench_angoricity.py
--fit`` calls it. Seeds are fixed, so every number but the CPU time is reproducible.

This module must not be imported by the stage itself: it is a benchmark.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from jamming import io
from jamming.angoricity.analysis import analyze
from jamming.testsystems.ladders import (
    crossover_alpha,
    ladder_alpha,
    ladder_pressures,
    scene_ladder_series,
)

__all__ = ["A_TRUE", "P_C_TRUE", "fit_check", "one_repeat"]

A_TRUE, P_C_TRUE = 42.0, 1e-3
SCENE = {"n_series": 4, "N": 256, "m": 20, "n_clusters": 1000}
P_NINE = ladder_pressures(20, -8.5, 0.5)


def one_repeat(seed: int, case: str, n_bootstrap: int = 200) -> dict:
    """One scene-like ladder of ``case`` ("model", "one_series", "crossover") through the stage."""
    if case == "one_series":
        series = scene_ladder_series(
            np.random.default_rng(seed), P_NINE, ladder_alpha(P_NINE, A_TRUE, P_C_TRUE),
            shape=A_TRUE, **{**SCENE, "n_series": 1},
        )  # fmt: skip
        _, doc = analyze(series, estimators=["logistic"], main_estimator="logistic")
        return {
            "warned": bool(doc["warnings"]),
            "chi2_dof": doc["chi2_dof"],
            "rel_err_A": doc["A"] / A_TRUE - 1,
            "rel_err_P_c": (doc["P_c"] / P_C_TRUE - 1) if doc["P_c"] else math.nan,
        }
    rng = np.random.default_rng(seed)
    if case == "model":
        alpha = ladder_alpha(P_NINE, A_TRUE, P_C_TRUE)
    elif case == "crossover":
        alpha = crossover_alpha(P_NINE, A_TRUE, P_x=1e-4)
    elif case != "onsets":
        raise ValueError(f"case {case!r}: expected 'model', 'onsets' or 'crossover'")
    if case == "onsets":
        series = onset_series(rng)
    else:
        series = scene_ladder_series(rng, P_NINE, alpha, shape=A_TRUE, **SCENE)
    t0 = time.process_time()
    frame, doc = analyze(
        series,
        estimators=["logistic"],
        main_estimator="logistic",
        n_bootstrap=n_bootstrap,
        collapse_P_max=1.0,
    )
    cpu = time.process_time() - t0
    n = SCENE["n_series"]
    t975 = stats.t.ppf(0.975, n - 1)
    out = {"cpu_s": cpu, "warned": bool(doc["warnings"]), "chi2_dof": doc["chi2_dof"]}
    col = doc.get("collapse") or {}
    out["collapse_median"] = col.get("median_deviation", math.nan)
    out["collapse_p90"] = col.get("p90_deviation", math.nan)
    fixed = doc.get("errors_fixed_range") or {}
    if doc.get("P_c_err") and fixed.get("P_c_err"):
        out["err_ratio_P_c"] = doc["P_c_err"] / fixed["P_c_err"]
    out["other_top"] = doc["fit_range"].get("replicate_other_top", math.nan)
    if case == "onsets":
        t = stats.t.ppf(0.975, SCENE["n_series"] - 1)
        ok = bool(doc["P_c"]) and bool(doc["P_c_err"])
        lz = abs(math.log(doc["P_c"] / P_C_TRUE)) if ok else math.inf
        out.update(
            detected=doc["fit_P_max"] < P_NINE[-1] * (1 - 1e-9),
            covers_A=abs(doc["A"] - A_TRUE) < t * doc["A_err"],
            covers_A_fixed=abs(doc["A"] - A_TRUE) < t * fixed["A_err"],
            covers_P_c=ok and lz < t * doc["P_c_err"] / doc["P_c"],
            covers_P_c_fixed=ok and lz < t * fixed["P_c_err"] / doc["P_c"],
        )
    if case == "model":
        rows = frame[frame.estimator == "logistic"]
        truth = ladder_alpha(rows["P"].to_numpy(), A_TRUE, P_C_TRUE)
        z = (rows["alpha"].to_numpy() - doc["offset"] - truth) / rows["alpha_err"].to_numpy()
        ok_pc = doc["P_c"] is not None and doc["P_c_err"]
        out.update(
            z_A=(doc["A"] - A_TRUE) / doc["A_err"],
            z_P_c=(math.log(doc["P_c"] / P_C_TRUE) / (doc["P_c_err"] / doc["P_c"]))
            if ok_pc
            else math.nan,
            covers_A=doc["A_ci"][0] < A_TRUE < doc["A_ci"][1],
            covers_P_c=bool(doc["P_c_ci"]) and doc["P_c_ci"][0] < P_C_TRUE < doc["P_c_ci"][1],
            points_covered=float(np.mean(np.abs(z) < t975)),
            rel_err_A=doc["A"] / A_TRUE - 1,
            rel_err_P_c=(doc["P_c"] / P_C_TRUE - 1) if ok_pc else math.nan,
        )
    return out


def _summarise(case: str, reps: list[dict]) -> dict:
    df = pd.DataFrame(reps)
    row = {
        "case": case,
        "repeats": len(df),
        "n_series": 1 if case == "one_series" else SCENE["n_series"],
        "warned_fraction": float(df["warned"].mean()),
        "chi2_dof_mean": float(df["chi2_dof"].mean()),
    }
    if case == "one_series":
        n = len(df)
        return {
            **row,
            "bias_A": float(df["rel_err_A"].mean()),
            "bias_A_err": float(df["rel_err_A"].std(ddof=1) / math.sqrt(n)),
            "bias_P_c": float(df["rel_err_P_c"].mean()),
            "bias_P_c_err": float(df["rel_err_P_c"].std(ddof=1) / math.sqrt(n)),
        }
    row.update(
        collapse_median=float(df["collapse_median"].median()),
        collapse_p90=float(df["collapse_p90"].median()),
        cpu_s_median=float(df["cpu_s"].median()),
        err_ratio_P_c=float(df["err_ratio_P_c"].median()) if "err_ratio_P_c" in df else math.nan,
        other_top_mean=float(df["other_top"].mean()),
    )
    if case == "onsets":
        det = df[df["detected"]]
        row.update(
            detected_fraction=float(df["detected"].mean()),
            coverage_A=float(df["covers_A"].mean()),
            coverage_A_fixed=float(df["covers_A_fixed"].mean()),
            coverage_P_c=float(df["covers_P_c"].mean()),
            coverage_P_c_fixed=float(df["covers_P_c_fixed"].mean()),
            coverage_P_c_detected=float(det["covers_P_c"].mean()) if len(det) else math.nan,
            coverage_P_c_fixed_detected=(
                float(det["covers_P_c_fixed"].mean()) if len(det) else math.nan
            ),
        )
    if case == "model":
        sem = df["rel_err_A"].std(ddof=1) / math.sqrt(len(df))
        row.update(
            coverage_A=float(df["covers_A"].mean()),
            coverage_P_c=float(df["covers_P_c"].mean()),
            coverage_points=float(df["points_covered"].mean()),
            bias_A=float(df["rel_err_A"].mean()),
            bias_A_err=float(sem),
            bias_P_c=float(df["rel_err_P_c"].mean()),
            bias_P_c_err=float(df["rel_err_P_c"].std(ddof=1) / math.sqrt(len(df))),
            sd_A=float(df["rel_err_A"].std(ddof=1)),
        )
    return row


def onset_series(rng: np.random.Generator, lo: float = 3e-2, hi: float = 1.0, delta=0.7):
    """Scene-like series, each on the model up to its own onset (log-uniform in [lo, hi])
    and with steps ``1 - delta`` times the model's above it."""
    truth = ladder_alpha(P_NINE, A_TRUE, P_C_TRUE)
    out = []
    for s, P_on in enumerate(10 ** rng.uniform(math.log10(lo), math.log10(hi), SCENE["n_series"])):
        k = int(np.searchsorted(P_NINE, P_on))
        alpha = truth.copy()
        alpha[k:] = truth[k - 1] + (1 - delta) * (truth[k:] - truth[k - 1])
        one = scene_ladder_series(
            rng, P_NINE, alpha, shape=A_TRUE, **{**SCENE, "n_series": 1}
        )[0]  # fmt: skip
        one.attrs["seed"] = s
        out.append(one)
    return out


def reselect_cost(n_steps: int = 150, n_boot: int = 1000, runs: int = 5) -> dict:
    """Median CPU ms of re-finding the range in ``n_boot`` replicates (building the
    candidates' maps and noise models, then selecting), and of one fixed-range refit."""
    from jamming.angoricity.fit import StepCovariance, find_fit_range, linear_fit_operator
    from jamming.angoricity.reselect import RangeSelector

    rng = np.random.default_rng(7)
    P = np.logspace(-6, 1.45, n_steps)
    d_true = np.diff(ladder_alpha(P, A_TRUE, P_C_TRUE))
    sigma = 0.02 * np.abs(d_true)
    alpha = np.concatenate([[0.0], np.cumsum(d_true + sigma * rng.normal(size=d_true.size))])
    noise = np.cumsum(sigma * rng.normal(size=(n_boot, d_true.size)), axis=1)
    boot = alpha + np.concatenate([np.zeros((n_boot, 1)), noise], axis=1)
    cov = StepCovariance(sigma)
    args = (P, alpha, cov, None, None, 0.5, 3.0, 2.0, boot, 4, 2.0)
    found = find_fit_range(*args)
    inside = (P >= found.P_min) & (P <= found.P_max * (1 + 1e-12))
    times, fixed = [], []
    for _ in range(runs):
        t0 = time.process_time()
        RangeSelector(*args).select(boot, replicates=True)
        times.append(time.process_time() - t0)
        t0 = time.process_time()
        M, o = linear_fit_operator(P, cov, inside)
        _ = boot @ M.T, boot @ o
        fixed.append(time.process_time() - t0)
    return {"reselect_cpu_ms": 1e3 * float(np.median(times)),
            "fixed_cpu_ms": 1e3 * float(np.median(fixed))}  # fmt: skip


def fit_check(out: str | Path, repeats: int = 40, crossover_repeats: int = 10) -> Path:
    """Run every case, write the table and the chart; returns the table's path."""
    out = Path(out)
    model = [one_repeat(1000 + r, "model") for r in range(repeats)]
    onsets = [one_repeat(5000 + r, "onsets") for r in range(repeats)]
    single = [one_repeat(3000 + r, "one_series") for r in range(crossover_repeats)]
    cross = [one_repeat(2000 + r, "crossover") for r in range(crossover_repeats)]
    table = pd.DataFrame(
        [
            {**_summarise("model", model), **reselect_cost()},
            _summarise("onsets", onsets),
            _summarise("one_series", single),
            _summarise("crossover", cross),
        ]
    )
    path = io.write_csv(
        out / "angoricity_fit.csv",
        table,
        "benchmark",
        io.provenance(None, 0, benchmark="angoricity_fit", repeats=repeats),
    )
    _chart(out / "angoricity_fit", pd.DataFrame(model))
    return path


def _chart(stem: Path, model: pd.DataFrame) -> None:
    from jamming.figures import style

    fig = style.figure(style.COLUMN, 2.2)
    ax = fig.add_subplot(111)
    grid = np.linspace(-6, 6, 400)
    dof = SCENE["n_series"] - 1
    # err includes sqrt(n/(n-1)): (estimate - truth) / err is Student t with n-1 dof
    ax.plot(grid, stats.t.pdf(grid, dof), color="black", lw=1, label=f"Student t, {dof} dof")
    for name, colour in (("z_A", style.color(2)), ("z_P_c", style.color(3))):
        z = model[name].to_numpy(dtype=float)
        z = z[np.isfinite(z)]
        ax.hist(z, bins=np.linspace(-6, 6, 25), density=True, histtype="step", color=colour,
                label=name.replace("z_", "z of ").replace("P_c", "ln P_c"))  # fmt: skip
    ax.set_xlabel("(estimate - truth) / error")
    ax.set_ylabel("density")
    ax.legend(frameon=False)
    style.save(fig, stem)
