"""Benchmark of the ladder's two protocols side by side, and the cost of ladders at scale.

    python benchmarks/bench_ladder.py protocols [--d 3 --N 1024 --n-per-decade 100
        --seeds 0] [--quick] [--out results/benchmarks]
    python benchmarks/bench_ladder.py scale SERIES.h5[:TIME_LOG] ... [--out DIR]

``protocols``: for each seed, the same targets P_k = 1e-2 10^(k / n) down to the first
step with Delta Z = 0 by ``protocol="secant"`` (every secant trial a FIRE + Newton
minimisation: the protocol before continuation) and by ``protocol="continuation"``,
which then goes on one decade below Delta Z = 0 on the isostatic network. Writes
``DIR/ladder_protocols.csv`` (one row per step: CPU seconds, FIRE and Newton
iterations, factorisations, fallbacks; kind ``benchmark``, with provenance),
``DIR/ladder_protocols_summary.csv`` (one row per protocol and seed: CPU per series
down to Delta Z = 0, steps, median Newton iterations, fallbacks, the ratio to the
secant; and the isostatic branch's median Newton iterations) and a chart
``DIR/ladder_protocols.png`` (+ ``.pdf``). CPU is ``time.process_time`` per step
(the compile of the first step is excluded: each protocol runs a warm-up first).

``scale``: per-step costs of finished (or partial: ``<out>.partial/``) series, by leg
(down above the first Delta Z = 0, isostatic below it, up) and decade of P, with the
wall time and peak memory from a ``/usr/bin/time -v`` log where given, and each
series extrapolated to a whole one (:mod:`jamming.packings.scale` has the rule):
``DIR/ladder_scale.csv``, the numbers the cluster cost model is calibrated from.
Set NUMBA_NUM_THREADS=1 (the kernels are serial anyway).
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from jamming.io import provenance, write_csv
from jamming.packings.ladder import LadderSettings, run_ladder
from jamming.packings.scale import scale_table
from jamming.packings.series import load_series

STEP_COLUMNS = [
    "k",
    "P",
    "delta_z",
    "cpu_seconds",
    "fire_iterations",
    "newton_iterations",
    "factorizations",
    "fire_fallback",
    "adjustments",
    "rejams",
]


def _settings(args, seed, protocol):
    common = dict(P_start=1e-2, P_max=1e-2, n_per_decade=args.n_per_decade, protocol=protocol)
    if protocol == "secant":
        return LadderSettings.from_config(args.d, args.N, seed, stop_delta_z=0, **common)
    # down to the first Delta Z = 0 and one decade below it (P_min above that)
    return LadderSettings.from_config(
        args.d, args.N, seed, P_min=1e-2, isostatic_decades=1.0, **common
    )


def run_protocols(args) -> tuple[pd.DataFrame, pd.DataFrame]:
    work = args.out / "ladder_protocols_work"
    work.mkdir(parents=True, exist_ok=True)
    warm = LadderSettings.from_config(2, 32, 0, P_start=1e-2, P_max=1e-2, P_min=1e-3)
    for protocol in ("secant", "continuation"):  # compile every kernel before timing
        run_ladder(
            LadderSettings.from_config(**{**warm.as_dict(), "protocol": protocol}),
            work / f"warm_{protocol}.h5",
            resume=False,
            log=lambda _: None,
        )
    rows = []
    for seed in args.seeds:
        for protocol in ("secant", "continuation"):
            settings = _settings(args, seed, protocol)
            out = work / f"d{args.d}_N{args.N}_seed{seed}_{protocol}.h5"
            done = out.exists() and load_series(out).attrs["settings"] == settings.as_dict()
            if args.fresh or not done:  # a finished series of these settings is kept
                t0 = time.process_time()
                run_ladder(settings, out, resume=not args.fresh, log=lambda s: print(s, flush=True))
                print(f"{protocol} seed {seed}: {time.process_time() - t0:.1f} s CPU", flush=True)
            series = load_series(out)
            table = series.table[STEP_COLUMNS].copy()
            k_iso = series.attrs.get("k_isostatic")
            table["isostatic"] = table["k"] < k_iso if k_iso is not None else False
            table["initial"] = table["k"] == 0
            table.insert(0, "protocol", protocol)
            table.insert(1, "seed", seed)
            rows.append(table)
    steps = pd.concat(rows, ignore_index=True)
    steps.insert(2, "d", args.d)
    steps.insert(3, "N", args.N)
    steps.insert(4, "n_per_decade", args.n_per_decade)
    summary = []
    for (protocol, seed), group in steps.groupby(["protocol", "seed"], sort=False):
        down = group[~group["isostatic"] & ~group["initial"]]
        iso = group[group["isostatic"]]
        summary.append(
            {
                "protocol": protocol,
                "seed": seed,
                "d": args.d,
                "N": args.N,
                "n_per_decade": args.n_per_decade,
                "steps_to_delta_z_0": len(down),
                "cpu_s_per_series": float(down["cpu_seconds"].sum()),
                "cpu_s_per_step_median": float(down["cpu_seconds"].median()),
                "newton_per_step_median": float(down["newton_iterations"].median()),
                "fire_per_step_median": float(down["fire_iterations"].median()),
                "factorizations_per_step_mean": float(down["factorizations"].mean()),
                "fallback_steps": int((down["fire_fallback"] > 0).sum()),
                "isostatic_steps": len(iso),
                "isostatic_newton_median": float(iso["newton_iterations"].median())
                if len(iso)
                else np.nan,
                "isostatic_cpu_s_per_step_median": float(iso["cpu_seconds"].median())
                if len(iso)
                else np.nan,
            }
        )
    summary = pd.DataFrame(summary)
    secant = summary[summary["protocol"] == "secant"].set_index("seed")["cpu_s_per_series"]
    summary["speedup_vs_secant"] = [
        secant[s] / c for s, c in zip(summary["seed"], summary["cpu_s_per_series"])
    ]
    return steps, summary


def protocols_chart(steps: pd.DataFrame, stem: Path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2), constrained_layout=True)
    for protocol, group in steps[~steps["initial"]].groupby("protocol"):
        axes[0].loglog(group["P"], group["cpu_seconds"], ".", ms=3, label=protocol)
        axes[1].semilogx(group["P"], group["newton_iterations"], ".", ms=3, label=protocol)
    axes[0].set(xlabel="P", ylabel="CPU s per step")
    axes[1].set(xlabel="P", ylabel="Newton iterations per step")
    for ax in axes:
        ax.legend(fontsize=7)
    d, n = int(steps["d"].iloc[0]), int(steps["N"].iloc[0])
    fig.suptitle(f"ladder steps, d={d}, N={n}, {int(steps['n_per_decade'].iloc[0])} per decade")
    fig.savefig(stem.with_suffix(".png"), dpi=120)
    fig.savefig(stem.with_suffix(".pdf"))
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("protocols", help="secant against continuation, same seeds and targets")
    p.add_argument("--d", type=int, default=3)
    p.add_argument("--N", type=int, default=1024)
    p.add_argument("--n-per-decade", type=int, default=100)
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--quick", action="store_true", help="d=3, N=256, 20 per decade")
    p.add_argument("--fresh", action="store_true", help="do not resume earlier series")
    s = sub.add_parser("scale", help="per-step costs of big series, by kind of step")
    s.add_argument("series", nargs="+", help="SERIES.h5 or SERIES.h5:TIME_V_LOG")
    for q in (p, s):
        q.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    record = provenance(None, None, machine=platform.processor() or platform.machine())
    if args.what == "protocols":
        if args.quick:
            args.N, args.n_per_decade = 256, 20
        steps, summary = run_protocols(args)
        write_csv(args.out / "ladder_protocols.csv", steps, "benchmark", record)
        write_csv(args.out / "ladder_protocols_summary.csv", summary, "benchmark", record)
        protocols_chart(steps, args.out / "ladder_protocols")
        print(summary.to_string())
    else:
        specs = [(path, log or None) for path, _, log in (s.partition(":") for s in args.series)]
        frame = scale_table(specs)
        write_csv(args.out / "ladder_scale.csv", frame, "benchmark", record)
        print(frame.to_string())
    return 0


if __name__ == "__main__":
    sys.exit(main())
