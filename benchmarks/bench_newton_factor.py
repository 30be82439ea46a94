"""Benchmark of the Newton matrix's two factorisations: SuperLU against the multifrontal
Cholesky, alone and inside ladder steps.

    python benchmarks/bench_newton_factor.py [--systems 3:1024 4:1024 5:1024 ...]
        [--steps 6] [--repeats 5] [--quick] [--out results/benchmarks]

For each system (d:N) a packing at P = 1e-2 (the ladder's first step, seed 0; cached in
``DIR/newton_factor_packings/``) and its Newton matrix (:func:`network_hessian`):

- ``newton_factor.csv``: per system and factorisation the median seconds of the factor
  (SuperLU with its inertia count, which the ladder needs, against the multifrontal
  Cholesky over a nested dissection, :mod:`jamming.linalg`), of one solve, the factor's
  nonzeros and the largest difference of the two solves relative to the solution;
- ``newton_factor_steps.csv``: ``--steps`` ladder steps down from that packing at 20 per
  decade, once with SuperLU only and once with the switch of
  :class:`jamming.packings.newton.Factor` (``MULTIFRONTAL_MIN_DOFS``): CPU seconds,
  factorisations, Newton and FIRE iterations per step, and the P and Delta Z reached
  (the same targets, so the same Delta Z up to a rearrangement that the two factors'
  round-off sends to different minima);
- ``newton_factor_summary.csv``: per system the ratio of the medians (SuperLU over the
  switch), factor alone and per ladder step;
- a chart ``newton_factor.png`` (+ ``.pdf``).

CPU is ``time.process_time``; BLAS runs single-threaded (set before numpy loads).
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

import jamming.packings.newton as newton  # noqa: E402
from jamming.io import provenance, write_csv  # noqa: E402
from jamming.packings.ladder import LadderSettings, initial_step, next_step  # noqa: E402
from jamming.packings.neighbors import build_pairs  # noqa: E402

SYSTEMS = ["2:1024", "3:256", "4:256", "5:144", "3:1024", "4:1024", "5:1024"]
QUICK = ["3:256", "4:256", "3:1024"]
STEP_FIELDS = ["P", "delta_z", "factorizations", "newton_iterations", "fire_iterations"]
SUPERLU_ONLY = 10**12  # a threshold no system reaches


def packing(d: int, n: int, cache: Path) -> tuple[LadderSettings, dict]:
    settings = LadderSettings.from_config(d, n, 0, P_start=1e-2, P_max=1e-2, n_per_decade=20)
    path = cache / f"d{d}_N{n}_seed0.npz"
    if path.exists():
        z = np.load(path)
        step = {k: z[k] for k in z.files}
        step.update({k: float(step[k]) for k in ("box_length", "P", "phi", "dP_dphi")})
        return settings, step
    step = initial_step(settings)
    keep = ("positions", "positions_lo", "diameters", "box_length", "P", "phi", "dP_dphi")
    cache.mkdir(parents=True, exist_ok=True)
    np.savez(path.with_suffix(".tmp.npz"), **{k: step[k] for k in keep})
    path.with_suffix(".tmp.npz").replace(path)
    return settings, {k: step[k] for k in keep}


def _median_seconds(fn, repeats: int):
    times, value = [], None
    for _ in range(repeats):
        t = time.process_time()
        value = fn()
        times.append(time.process_time() - t)
    return float(np.median(times)), value


def factor_rows(d, n, step, repeats) -> list[dict]:
    hi, lo, diameters, box = (
        step["positions"],
        step["positions_lo"],
        step["diameters"],
        step["box_length"],
    )
    state = newton.network_state(
        hi, lo, diameters, box, build_pairs(hi, diameters, box, 0.05 * diameters.min())
    )
    a, dofs = newton.network_hessian(hi, diameters, box, state)
    rhs = np.random.default_rng(0).normal(size=len(dofs))

    def superlu():
        lu = spla.splu(
            a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True)
        )
        return lu, int(np.count_nonzero(lu.U.diagonal() <= 0))

    def multifrontal():
        return (f := newton._network_ldl(a, dofs, state.pairs, hi, box)), f.negative

    rows, reference = [], None
    for name, make in (("superlu", superlu), ("multifrontal", multifrontal)):
        seconds, (solver, negative) = _median_seconds(make, repeats)
        solve_s, x = _median_seconds(lambda s=solver: s.solve(rhs), repeats)
        reference = x if reference is None else reference
        nnz = solver.L.nnz + solver.U.nnz if name == "superlu" else solver.nnz
        rows.append(
            dict(
                d=d,
                N=n,
                dofs=len(dofs),
                factorization=name,
                factor_s=seconds,
                solve_s=solve_s,
                nnz=int(nnz),
                negative=negative,
                solve_difference=float(np.abs(x - reference).max() / np.abs(reference).max()),
            )
        )
    return rows


def step_rows(settings, start, n_steps) -> list[dict]:
    rows = []
    for name, threshold in (("superlu", SUPERLU_ONLY), ("switch", newton.MULTIFRONTAL_MIN_DOFS)):
        default, newton.MULTIFRONTAL_MIN_DOFS = newton.MULTIFRONTAL_MIN_DOFS, threshold
        try:
            previous, before, response = dict(start), None, None
            for k in range(-1, -n_steps - 1, -1):
                t = time.process_time()
                step = next_step(settings, previous, before, k, response)
                cpu = time.process_time() - t
                response = step.pop("response")
                row = dict(d=settings.d, N=settings.N, factorization=name, k=k, cpu_s=cpu)
                rows.append({**row, **{f: step[f] for f in STEP_FIELDS}})
                print(f"d={settings.d} N={settings.N} {name} k={k}: {cpu:.2f} s", flush=True)
                previous, before = step, previous
        finally:
            newton.MULTIFRONTAL_MIN_DOFS = default
    return rows


def summary_of(factors: pd.DataFrame, steps: pd.DataFrame) -> pd.DataFrame:
    out = []
    for (d, n), group in factors.groupby(["d", "N"], sort=False):
        f = group.set_index("factorization")["factor_s"]
        row = dict(
            d=d, N=n, dofs=int(group["dofs"].iloc[0]), factor_ratio=f["superlu"] / f["multifrontal"]
        )
        s = steps[(steps["d"] == d) & (steps["N"] == n)] if len(steps) else steps
        if len(s):
            med = s.groupby("factorization")["cpu_s"].median()
            row.update(
                step_cpu_s_superlu=med["superlu"],
                step_cpu_s_switch=med["switch"],
                step_ratio=med["superlu"] / med["switch"],
                same_delta_z=bool(
                    (
                        s[s.factorization == "superlu"]["delta_z"].to_numpy()
                        == s[s.factorization == "switch"]["delta_z"].to_numpy()
                    ).all()
                ),
            )
        out.append(row)
    return pd.DataFrame(out)


def chart(factors: pd.DataFrame, steps: pd.DataFrame, stem: Path) -> None:
    import matplotlib.pyplot as plt

    from jamming.figures.style import save

    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2), constrained_layout=True)
    for name, group in factors.groupby("factorization"):
        axes[0].loglog(
            group["dofs"], group["factor_s"], "o" if name == "superlu" else "s", label=name
        )
        for _, r in group.iterrows():
            axes[0].annotate(f"d={r.d}", (r.dofs, r.factor_s), fontsize=6)
    axes[0].axvline(newton.MULTIFRONTAL_MIN_DOFS, color="0.6", lw=0.8, ls=":")
    axes[0].set(xlabel="dofs of the Newton matrix", ylabel="CPU s per factorisation")
    axes[0].legend(fontsize=7)
    if len(steps):
        labels = []
        for i, ((d, n), group) in enumerate(steps.groupby(["d", "N"], sort=False)):
            med = group.groupby("factorization")["cpu_s"].median()
            axes[1].bar(i - 0.2, med.get("superlu", np.nan), 0.4, color="C0")
            axes[1].bar(i + 0.2, med.get("switch", np.nan), 0.4, color="C1")
            labels.append(f"d={d}\nN={n}")
        axes[1].set_xticks(range(len(labels)), labels, fontsize=7)
        axes[1].set(ylabel="median CPU s per ladder step", yscale="log")
        axes[1].legend(["SuperLU only", "switch (default)"], fontsize=7)
    save(fig, stem)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--systems", nargs="+", default=SYSTEMS, help="d:N pairs")
    parser.add_argument("--steps", type=int, default=6, help="ladder steps per system")
    parser.add_argument("--step-systems", nargs="+", default=["4:1024", "5:1024"])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help=f"{' '.join(QUICK)}, 2 steps")
    parser.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    args = parser.parse_args(argv)
    if args.quick:
        args.systems, args.step_systems, args.steps, args.repeats = QUICK, ["3:1024"], 2, 3
    args.out.mkdir(parents=True, exist_ok=True)
    cache = args.out / "newton_factor_packings"
    factors, steps = [], []
    for spec in args.systems:
        d, n = (int(v) for v in spec.split(":"))
        settings, start = packing(d, n, cache)
        factors += factor_rows(d, n, start, args.repeats)
        print(pd.DataFrame(factors[-2:]).to_string(), flush=True)
        if spec in args.step_systems and args.steps > 0:
            steps += step_rows(settings, start, args.steps)
    factors, steps = pd.DataFrame(factors), pd.DataFrame(steps)
    summary = summary_of(factors, steps)
    record = provenance(None, 0, machine=platform.processor() or platform.machine())
    write_csv(args.out / "newton_factor.csv", factors, "benchmark", record)
    if len(steps):
        write_csv(args.out / "newton_factor_steps.csv", steps, "benchmark", record)
    write_csv(args.out / "newton_factor_summary.csv", summary, "benchmark", record)
    chart(factors, steps, args.out / "newton_factor")
    print(summary.to_string())
    return 0


if __name__ == "__main__":
    sys.exit(main())
