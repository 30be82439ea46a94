"""Benchmark of jamming.forcevolume.rare_event on physics-like force cones and closed-form cones.

Physics-like cones (make_problem_F, as in the force-volume methods study summarised in README.md (Force volume)):
a random k-dim subspace of R^n that contains a positive force vector v0, v0 ~ Exp(1)
("exp", pinched cones) or U(0.5, 1.5) ("unif"); A = normalised rows of F = QR([v0, G]).
There is no closed form, so accuracy is judged by agreement between a default run and
a check run with 2x the particles and finer tempering; closed-form cones give the bias.

Writes results/benchmarks/rare_event.csv and results/benchmarks/rare_event.png.
Usage: python benchmarks/bench_rare_event.py [--quick]
Set NUMBA_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 for one-core numbers.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from jamming.forcevolume.rare_event import log_cone_probability


def make_problem_F(n, k, rng, model="exp"):
    v0 = rng.exponential(size=n) if model == "exp" else rng.uniform(0.5, 1.5, size=n)
    F, _ = np.linalg.qr(np.column_stack([v0, rng.standard_normal((n, k - 1))]))
    if F[:, 0].sum() < 0:
        F = -F
    return F / np.linalg.norm(F, axis=1)[:, None]


def weyl_a(m):
    G = np.eye(m) - 0.5 * (np.eye(m, k=1) + np.eye(m, k=-1))
    return np.linalg.cholesky(G)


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
                log_p_stderr=r.log_p_stderr,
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


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes only (about a minute)")
    ap.add_argument("--out", default="results/benchmarks")
    args = ap.parse_args()
    small = ("N500", dict(n_particles=500, n_runs=4))
    default = ("N1000", dict(n_particles=1000, n_runs=4))
    rows = []
    big = []
    if args.quick:
        settings = [small, default]
        cases = [("exp", 10, 100), ("unif", 10, 100), ("exp", 20, 200)]
        closed = [("weyl_A20", weyl_a(20), -math.lgamma(22))]
    else:
        settings = [small, default]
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
        closed = [
            ("orthant100", np.eye(100), -100 * math.log(2)),
            ("weyl_A50", weyl_a(50), -math.lgamma(52)),
        ]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    def save():
        pd.DataFrame(rows).to_csv(out / "rare_event.csv", index=False)  # partial results survive

    def physics(model, k, n, todo):
        # one seed per cone, so that each cone can be rebuilt on its own
        A = make_problem_F(n, k, np.random.default_rng([k, n, model == "exp"]), model)
        run(f"{model}_k{k}_n{n}", A, None, todo, 1, rows)
        save()

    for model, k, n in cases:
        physics(model, k, n, settings)
    for name, A, truth in closed:
        run(name, A, truth, settings, 1, rows)
        save()
    for model, k, n in big:
        physics(model, k, n, [small])
    df = pd.DataFrame(rows)
    df.to_csv(out / "rare_event.csv", index=False)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for setting, marker in [("N500", "o"), ("N1000", "s")]:
        d = df[df.setting == setting]
        ax.scatter(d.cpu_seconds, d.log_p_stderr, marker=marker, label=setting)
        for _, r in d.iterrows():
            ax.annotate(r.cone, (r.cpu_seconds, r.log_p_stderr), fontsize=6)
    ax.set(xscale="log", yscale="log", xlabel="CPU seconds (4 runs)", ylabel="stated SE of ln P")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "rare_event.png", dpi=120)


if __name__ == "__main__":
    main()
