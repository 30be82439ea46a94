"""Work-precision of the angoricity estimators on synthetic gamma ladders of known answer.

Ladder: alpha_k = A (1/P_k + 1/sqrt(P_c P_k)), A = 70, P_c = 1e-3, P in [1e-4, 1e-2] at
``--per-decade`` steps per decade; local pressures of step k ~ Gamma(70, rate alpha_k)
(independent samples). For each estimator and each number of samples per step, over
``--replicates`` ladders: CPU time of one curve (chain + fit), RMS relative error, bias
and SD of A and P_c. Writes

- results/benchmarks/angoricity.csv (one row per estimator x samples per step),
- results/figures/work_precision_angoricity.pdf/.png and results/benchmarks/angoricity.png
  (top: RMS error of A and P_c against CPU time; bottom: signed bias against samples per
  step, where the histogram method's flattening shows).

``--quick`` runs a small version (seconds) for CI.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

from jamming.angoricity import chain, fit_angoricity

A_TRUE, PC_TRUE, K = 70.0, 1e-3, 70
ESTIMATORS = {
    "logistic": ("logistic", {}),
    "variance": ("variance", {}),
    "histogram (10 bins)": ("histogram", {"bins": 10}),
    "histogram (30 bins)": ("histogram", {"bins": 30}),
}


def ladder(per_decade: int) -> np.ndarray:
    return np.logspace(-4, -2, 2 * per_decade + 1)


def alpha_true(P):
    return A_TRUE * (1 / P + 1 / np.sqrt(PC_TRUE * P))


def one_curve(states, P, method, options):
    t0 = time.process_time()
    lad = chain(states, P, method, shape_test=False, **options)
    fit = fit_angoricity(lad.P, lad.alpha, lad.step_stderr)
    return fit.A, fit.P_c, time.process_time() - t0


def run(sizes, replicates, per_decade, seed=0) -> pd.DataFrame:
    P = ladder(per_decade)
    alpha = alpha_true(P)
    # Warm the Numba kernel so its compile time is not counted.
    warm = [np.random.default_rng(0).gamma(K, 1 / a, 200) for a in alpha[:3]]
    chain(warm, P[:3], "logistic")
    rows = []
    for n in sizes:
        results = {name: [] for name in ESTIMATORS}
        for r in range(replicates):
            rng = np.random.default_rng([seed, n, r])
            states = [rng.gamma(K, 1 / a, n) for a in alpha]
            for name, (method, options) in ESTIMATORS.items():
                try:
                    results[name].append(one_curve(states, P, method, options))
                except ValueError:  # no overlap (histogram at tiny n): counted as failure
                    results[name].append((np.nan, np.nan, np.nan))
        for name, values in results.items():
            v = np.array(values, dtype=float)
            ok = np.isfinite(v[:, 0]) & np.isfinite(v[:, 1])
            a_rel = v[ok, 0] / A_TRUE - 1
            p_rel = v[ok, 1] / PC_TRUE - 1
            rows.append({
                "estimator": name, "samples_per_step": n, "steps": P.size,
                "replicates": int(ok.sum()), "failed": int((~ok).sum()),
                "cpu_s_median": float(np.nanmedian(v[:, 2])),
                "A_bias": float(a_rel.mean()), "A_sd": float(a_rel.std(ddof=1)),
                "A_rms": float(np.sqrt(np.mean(a_rel**2))),
                "P_c_bias": float(p_rel.mean()), "P_c_sd": float(p_rel.std(ddof=1)),
                "P_c_rms": float(np.sqrt(np.mean(p_rel**2))),
            })
            print(f"{name:22s} n={n:6d}: cpu {rows[-1]['cpu_s_median']:.4f} s/curve,"
                  f" A bias {rows[-1]['A_bias']:+.3f} sd {rows[-1]['A_sd']:.3f},"
                  f" P_c bias {rows[-1]['P_c_bias']:+.3f} sd {rows[-1]['P_c_sd']:.3f}", flush=True)
    return pd.DataFrame(rows)


def chart(frame: pd.DataFrame, paths, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), constrained_layout=True)
    markers = dict(zip(ESTIMATORS, "osv^"))
    for name, grp in frame.groupby("estimator", sort=False):
        grp = grp.sort_values("samples_per_step")
        for col, (key, label) in enumerate((("A", "A"), ("P_c", "P_c"))):
            ax = axes[0, col]
            ax.loglog(grp["cpu_s_median"], grp[f"{key}_rms"], marker=markers[name], label=name)
            for _, row in grp.iterrows():
                ax.annotate(f"{row['samples_per_step']:d}", (row["cpu_s_median"], row[f"{key}_rms"]),
                            textcoords="offset points", xytext=(3, 3), fontsize=7)
            ax.set_xlabel("CPU time per alpha(P) curve + fit (s)")
            ax.set_ylabel(f"RMS relative error of {label}")
            ax = axes[1, col]
            se = grp[f"{key}_sd"] / np.sqrt(grp["replicates"])
            ax.errorbar(grp["samples_per_step"], grp[f"{key}_bias"], yerr=se,
                        marker=markers[name], capsize=2, label=name)
            ax.set_xscale("log")
            ax.axhline(0, color="k", lw=0.8)
            ax.set_xlabel("samples per ladder step")
            ax.set_ylabel(f"relative bias of {label}")
    from matplotlib.ticker import NullFormatter

    for ax in axes.ravel():
        ax.xaxis.set_minor_formatter(NullFormatter())
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title("precision against cost (labels: samples per step)", fontsize=9)
    axes[1, 0].set_title("bias: histograms flatten every step, the chain adds it up", fontsize=9)
    fig.suptitle(title, fontsize=10)
    for path in paths:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=150)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes, few replicates")
    parser.add_argument("--replicates", type=int, default=None)
    parser.add_argument("--per-decade", type=int, default=20)
    parser.add_argument("--out", default="results", help="results folder")
    args = parser.parse_args(argv)
    sizes = [200, 1000] if args.quick else [200, 500, 1000, 3000, 10000]
    replicates = args.replicates or (4 if args.quick else 30)
    frame = run(sizes, replicates, args.per_decade)
    out = Path(args.out)
    from jamming import io

    record = io.provenance(None, 0, benchmark="angoricity", quick=args.quick,
                           replicates=replicates, per_decade=args.per_decade)
    io.write_csv(out / "benchmarks" / "angoricity.csv", frame, "benchmark", record)
    title = (f"Angoricity estimators on gamma ladders (k = {K}, A = {A_TRUE:g}, P_c = {PC_TRUE:g},"
             f" {ladder(args.per_decade).size} steps at {args.per_decade}/decade,"
             f" {replicates} replicates{', quick' if args.quick else ''})")
    chart(frame, [out / "figures" / "work_precision_angoricity.pdf",
                  out / "figures" / "work_precision_angoricity.png",
                  out / "benchmarks" / "angoricity.png"], title)
    print(f"wrote {out / 'benchmarks' / 'angoricity.csv'} and the work-precision chart")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
