"""Work-precision of the angoricity estimators on synthetic gamma ladders of known answer.

Ladder (:mod:`jamming.testsystems.ladders`): alpha_k = A (1/P_k + 1/sqrt(P_c P_k)),
A = 70, P_c = 1e-3, P in [1e-4, 1e-2] at ``per_decade`` steps per decade; local
pressures of step k ~ Gamma(70, rate alpha_k) (independent samples). For each estimator
and each number of samples per step, over ``replicates`` ladders: CPU time of one curve
(chain + fit), RMS relative error, bias and SD of A and P_c. Seeds are fixed
((0, samples per step, replicate)), so every number but the CPU time is reproducible.

:func:`work_precision` writes ``angoricity.csv`` (one row per estimator x samples per
step) and the chart ``work_precision_angoricity.{pdf,png}`` (top: RMS error of A and P_c
against CPU time; bottom: signed bias against samples per step, where the histogram
method's flattening shows). The workflow's ``work_precision`` rule calls it through
``jamming work-precision angoricity``; ``benchmarks/bench_angoricity.py`` is a thin
wrapper.

This module must not be imported by the stage itself: it is a benchmark.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from jamming.angoricity.chain import chain
from jamming.angoricity.fit import fit_angoricity
from jamming.testsystems.ladders import (
    LADDER_A,
    LADDER_P_C,
    LADDER_SHAPE,
    ladder_alpha,
    ladder_pressures,
)

__all__ = ["ESTIMATORS", "work_precision", "measure", "chart"]

NAME = "angoricity"
ESTIMATORS = {
    "logistic": ("logistic", {}),
    "variance": ("variance", {}),
    "histogram (10 bins)": ("histogram", {"bins": 10}),
    "histogram (30 bins)": ("histogram", {"bins": 30}),
}
# Benchmark sizes (not scene settings): quick for the workflow and CI, full by hand.
QUICK = {"sizes": [200, 1000], "replicates": 4}
FULL = {"sizes": [200, 500, 1000, 3000, 10000], "replicates": 30}
PER_DECADE = 20


def _one_curve(states, P, method, options):
    t0 = time.process_time()
    lad = chain(states, P, method, shape_test=False, **options)
    fit = fit_angoricity(lad.P, lad.alpha, lad.step_stderr)
    return fit.A, fit.P_c, time.process_time() - t0


def measure(sizes, replicates: int, per_decade: int, seed: int = 0) -> pd.DataFrame:
    """One row per estimator x samples per step: CPU time, bias, SD, RMS of A and P_c."""
    P = ladder_pressures(per_decade)
    alpha = ladder_alpha(P)
    # Warm the Numba kernel so its compile time is not counted.
    warm = [np.random.default_rng(0).gamma(LADDER_SHAPE, 1 / a, 200) for a in alpha[:3]]
    chain(warm, P[:3], "logistic")
    rows = []
    for n in sizes:
        results = {name: [] for name in ESTIMATORS}
        for r in range(replicates):
            rng = np.random.default_rng([seed, n, r])
            states = [rng.gamma(LADDER_SHAPE, 1 / a, n) for a in alpha]
            for name, (method, options) in ESTIMATORS.items():
                try:
                    results[name].append(_one_curve(states, P, method, options))
                except ValueError:  # no overlap (histogram at tiny n): counted as failure
                    results[name].append((np.nan, np.nan, np.nan))
        for name, values in results.items():
            v = np.array(values, dtype=float)
            ok = np.isfinite(v[:, 0]) & np.isfinite(v[:, 1])
            a_rel = v[ok, 0] / LADDER_A - 1
            p_rel = v[ok, 1] / LADDER_P_C - 1
            rows.append(
                {
                    "estimator": name,
                    "samples_per_step": n,
                    "steps": P.size,
                    "replicates": int(ok.sum()),
                    "failed": int((~ok).sum()),
                    "cpu_s_median": float(np.nanmedian(v[:, 2])),
                    "A_bias": float(a_rel.mean()),
                    "A_sd": float(a_rel.std(ddof=1)),
                    "A_rms": float(np.sqrt(np.mean(a_rel**2))),
                    "P_c_bias": float(p_rel.mean()),
                    "P_c_sd": float(p_rel.std(ddof=1)),
                    "P_c_rms": float(np.sqrt(np.mean(p_rel**2))),
                }
            )
            print(
                f"{name:22s} n={n:6d}: cpu {rows[-1]['cpu_s_median']:.4f} s/curve,"
                f" A bias {rows[-1]['A_bias']:+.3f} sd {rows[-1]['A_sd']:.3f},"
                f" P_c bias {rows[-1]['P_c_bias']:+.3f} sd {rows[-1]['P_c_sd']:.3f}",
                flush=True,
            )
    return pd.DataFrame(rows)


def chart(frame: pd.DataFrame, paths, title: str) -> None:
    """Precision against cost (top) and bias against samples per step (bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), constrained_layout=True)
    markers = dict(zip(ESTIMATORS, "osv^"))
    for name, grp in frame.groupby("estimator", sort=False):
        grp = grp.sort_values("samples_per_step")
        for col, (key, label) in enumerate((("A", "A"), ("P_c", "P_c"))):
            ax = axes[0, col]
            ax.loglog(grp["cpu_s_median"], grp[f"{key}_rms"], marker=markers[name], label=name)
            for _, row in grp.iterrows():
                ax.annotate(
                    f"{row['samples_per_step']:d}",
                    (row["cpu_s_median"], row[f"{key}_rms"]),
                    textcoords="offset points",
                    xytext=(3, 3),
                    fontsize=7,
                )
            ax.set_xlabel("CPU time per alpha(P) curve + fit (s)")
            ax.set_ylabel(f"RMS relative error of {label}")
            ax = axes[1, col]
            se = grp[f"{key}_sd"] / np.sqrt(grp["replicates"])
            ax.errorbar(
                grp["samples_per_step"],
                grp[f"{key}_bias"],
                yerr=se,
                marker=markers[name],
                capsize=2,
                label=name,
            )
            ax.set_xscale("log")
            ax.axhline(0, color="k", lw=0.8)
            ax.set_xlabel("samples per ladder step")
            ax.set_ylabel(f"relative bias of {label}")
    for ax in axes.ravel():
        ax.xaxis.set_minor_formatter(NullFormatter())
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title("precision against cost (labels: samples per step)", fontsize=9)
    axes[1, 0].set_title("bias: histograms flatten every step, the chain adds it up", fontsize=9)
    fig.suptitle(title, fontsize=10)
    from jamming.io import atomic_path

    for path in map(Path, paths):
        path.parent.mkdir(parents=True, exist_ok=True)
        # atomic: a killed job leaves the old chart or none, never half a file
        with atomic_path(path, suffix=path.suffix) as tmp:
            fig.savefig(tmp, dpi=150, format=path.suffix.lstrip("."))
    plt.close(fig)


def work_precision(
    out_dir: Path,
    quick: bool = True,
    record: Mapping[str, str] | None = None,
    *,
    replicates: int | None = None,
    per_decade: int = PER_DECADE,
) -> pd.DataFrame:
    """Run the benchmark; write ``out_dir/angoricity.csv`` and the chart
    ``out_dir/work_precision_angoricity.{pdf,png}``; return the table.

    ``record``: the caller's provenance record (e.g. with ``config_hash``), completed by
    :func:`jamming.io.provenance`; the benchmark's own ``benchmark``, ``quick``,
    ``replicates``, ``per_decade`` and ``seed`` are recorded over it. ``replicates``
    None: 4 quick, 30 full.
    """
    from jamming import io

    out_dir = Path(out_dir)
    sizes = (QUICK if quick else FULL)["sizes"]
    replicates = replicates or (QUICK if quick else FULL)["replicates"]
    frame = measure(sizes, replicates, per_decade)
    # The caller's record (config hash, stage) first, this run's own facts over it: the
    # draws are seeded with 0 whatever seed the caller records.
    meta = {**io.provenance(None, 0), **(record or {})}
    meta.update(
        seed="0",
        benchmark=NAME,
        quick=io.canonical_json(quick),
        replicates=str(replicates),
        per_decade=str(per_decade),
    )
    io.write_csv(out_dir / f"{NAME}.csv", frame, "benchmark", meta)
    title = (
        f"Angoricity estimators on gamma ladders (k = {LADDER_SHAPE}, A = {LADDER_A:g},"
        f" P_c = {LADDER_P_C:g}, {ladder_pressures(per_decade).size} steps at"
        f" {per_decade}/decade, {replicates} replicates{', quick' if quick else ''})"
    )
    chart(
        frame,
        [out_dir / f"work_precision_{NAME}.pdf", out_dir / f"work_precision_{NAME}.png"],
        title,
    )
    return frame
