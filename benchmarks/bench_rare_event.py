"""Benchmark of jamming.forcevolume.rare_event on physics-like force cones and closed-form cones.

Physics-like cones (``jamming.testsystems.force_cone``): a random k-dim subspace of R^n
that contains a positive force vector v0, v0 ~ Exp(1) ("exp", pinched cones) or
U(0.5, 1.5) ("unif"); A = normalised rows of F = QR([v0, G]) (docs/science.md section 8).
There is no closed form, so accuracy is judged by agreement between a default run and a
check run with 2x the particles; closed-form cones give the bias.

Writes DIR/rare_event.csv (with provenance; rewritten after every cone, so partial
results survive) and DIR/rare_event.png/pdf; DIR is ``--out`` (default results/benchmarks).
Usage: python benchmarks/bench_rare_event.py [--quick] [--out DIR]
Set NUMBA_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 for one-core numbers.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

from jamming.forcevolume.rare_event import log_cone_probability
from jamming.io import provenance, write_csv
from jamming.testsystems import force_cone, orthant, weyl_a

REPO = Path(__file__).resolve().parents[1]


def run(name, A, truth, settings, seed, rows):
    for label, kw in settings:
        t = time.perf_counter()
        r = log_cone_probability(A, seed, **kw)
        rows.append(
            dict(
                cone=name,
                m=A.shape[0],
                k=A.shape[1],
                setting=label,
                n_particles=kw["n_particles"],
                ess_target=kw.get("ess_target", 0.8),
                sweeps=(
                    float(np.mean([sum(d["sweeps_per_step"]) for d in r.diagnostics["runs"]]))
                    if "runs" in r.diagnostics
                    else 0.0
                ),
                log_p=r.log_p,
                log_p_err=r.log_stderr,
                std_run_log_p=r.diagnostics.get("std_run_log_p", 0.0),
                truth=truth,
                error=(r.log_p - truth) if truth is not None else np.nan,
                levels=float(np.mean(r.n_levels)),
                converged=r.converged,
                seconds=time.perf_counter() - t,
                cpu_seconds=r.diagnostics.get("cpu_seconds", np.nan),
            )
        )
        print(pd.DataFrame(rows[-1:]).to_string(header=len(rows) == 1, index=False), flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes only (about a minute)")
    ap.add_argument(
        "--out", type=Path, default=REPO / "results" / "benchmarks", help="output folder"
    )
    args = ap.parse_args(argv)
    small = ("N500", dict(n_particles=500, n_runs=4))
    default = ("N1000", dict(n_particles=1000, n_runs=4))
    rows = []
    big = []
    settings = [small, default]
    if args.quick:
        cases = [("exp", 10, 100), ("unif", 10, 100), ("exp", 20, 200)]
        closed = [("weyl_A20", *weyl_a(20))]
    else:
        cases = [
            ("exp", 10, 100),
            ("unif", 10, 100),
            ("exp", 20, 200),
            ("unif", 20, 200),
            ("exp", 50, 500),
            ("unif", 50, 500),
            ("exp", 101, 1000),
            ("unif", 101, 1000),
        ]
        # Delta Z = 100 with 3000 contacts: N = 500 only, to keep the run short
        big = [("exp", 101, 3000), ("unif", 101, 3000)]
        closed = [("orthant100", *orthant(100)), ("weyl_A50", *weyl_a(50))]
    out = Path(args.out)
    record = provenance(None, 1, benchmark="rare_event", quick=bool(args.quick))

    def save():
        write_csv(out / "rare_event.csv", pd.DataFrame(rows), "benchmark", record)

    def physics(model, k, n, todo):
        # one seed per cone, so that each cone can be rebuilt on its own
        A = force_cone(n, k, np.random.default_rng([k, n, model == "exp"]), model)
        run(f"{model}_k{k}_n{n}", A, None, todo, 1, rows)
        save()

    for model, k, n in cases:
        physics(model, k, n, settings)
    for name, A, truth in closed:
        run(name, A, truth, settings, 1, rows)
        save()
    for model, k, n in big:
        physics(model, k, n, [small])
    save()
    df = pd.DataFrame(rows)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4), tight_layout=True)
    ax = fig.subplots()
    for setting, marker in [("N500", "o"), ("N1000", "s")]:
        d = df[df.setting == setting]
        ax.scatter(d.cpu_seconds, d.log_p_err, marker=marker, label=setting)
        for _, r in d.iterrows():
            ax.annotate(r.cone, (r.cpu_seconds, r.log_p_err), fontsize=6)
    ax.set(xscale="log", yscale="log", xlabel="CPU seconds (4 runs)", ylabel="stated SE of ln P")
    ax.legend()
    fig.savefig(out / "rare_event.png", dpi=120)
    fig.savefig(out / "rare_event.pdf")
    print(f"wrote {out / 'rare_event.csv'} and {out / 'rare_event.png'}")


if __name__ == "__main__":
    main()
