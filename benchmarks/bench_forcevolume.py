"""Benchmarks of the force-volume stage.

Default: the work-precision benchmark of the methods (a wrapper of
``jamming.forcevolume.workprecision``, which the workflow's work-precision rule runs too).
Writes ``DIR/forcevolume.csv`` (one row per cone x method x setting, with provenance),
the chart ``DIR/work_precision_forcevolume.pdf/png`` and, by the benchmarks' naming,
the same chart as ``DIR/forcevolume.pdf/png``. Run ``NUMBA_NUM_THREADS=1 python
benchmarks/bench_forcevolume.py --quick`` (a few minutes) or without ``--quick`` (larger k
and more settings; about half an hour).

``--cost RIGIDITY...``: the stage's share of the cost model (``jamming.cluster``). For one
ladder step per Delta Z of each rigidity series given (the stage's own code path,
``force_volume`` with the settings of ``--n-particles``, ``--n-runs``,
``--exact-max-delta-z``, whose defaults are the schema's), the CPU seconds
(``time.process_time``) by Delta Z, method and contact count. Writes
``DIR/forcevolume_cost.csv`` and the chart ``DIR/forcevolume_cost.png``; and
``DIR/forcevolume_steps.csv``: how many steps each series has in range and how many the
cap ``max_per_delta_z`` leaves (``--caps``), for the scenes' step counts.

``--cap-proof RESULTS``: that the cap keeps what the figures need. For each ``--caps``
value, the force volume of every rigidity series under ``RESULTS/rigidity`` with the
scene's settings (``--config``, default ``config.yaml``; the cap replaced), into
``--work`` (default ``DIR/cap_proof``; series already there are reused, so the run
resumes), then ``jamming scaling`` on it with the scene's scaling settings and the
angoricity curves of ``--angoricity`` (default ``RESULTS/angoricity``). Writes
``DIR/forcevolume_cap.csv``: per cap and (d, N), the steps computed, gamma and C with
their bootstrap errors, and their shifts from cap 0 in units of the cap-0 errors.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def work_precision(args) -> int:
    from jamming.forcevolume.workprecision import CHART, work_precision
    from jamming.io import provenance

    record = provenance(None, 0, benchmark="forcevolume", quick=bool(args.quick))
    work_precision(args.out, args.references, quick=args.quick, record=record, repeats=args.repeats)
    for suffix in (".pdf", ".png"):
        shutil.copyfile(args.out / f"{CHART}{suffix}", args.out / f"forcevolume{suffix}")
    return 0


def cost(args) -> int:
    import pandas as pd

    from jamming.forcevolume import force_volume
    from jamming.forcevolume.series import SeriesSettings, select_steps, step_rng
    from jamming.io import provenance, write_csv
    from jamming.rigidity import load_rigidity

    settings = SeriesSettings.from_config(
        max_delta_z=args.max_delta_z,
        max_per_delta_z=1,
        n_particles=args.n_particles,
        n_runs=args.n_runs,
        exact_max_delta_z=args.exact_max_delta_z,
    )
    record = provenance(
        None,
        0,
        benchmark="forcevolume_cost",
        n_particles=settings.n_particles,
        n_runs=settings.n_runs,
        exact_max_delta_z=settings.exact_max_delta_z,
    )
    rows, counts = [], []
    for i, path in enumerate(args.cost):
        series = load_rigidity(path)
        table = series.table
        d, N, seed = (int(series.attrs[key]) for key in ("d", "N", "seed"))
        dz, P = table["delta_z"].to_numpy(), table["P"].to_numpy()
        for cap in args.caps:
            keep = select_steps(dz, P, args.max_delta_z, cap)
            counts.append(dict(d=d, N=N, seed=seed, max_per_delta_z=cap, steps=int(keep.sum())))
        if args.time_first is not None and i >= args.time_first:
            continue  # counted only
        one = select_steps(dz, P, args.max_delta_z, 1) & table["has_sss"].to_numpy()
        for r in table[one].itertuples():
            F = series.sss(int(r.k))
            start = time.process_time()
            res = force_volume(
                F, method=settings.method, rng=step_rng(seed, int(r.k)), **settings.options()
            )
            cpu = time.process_time() - start
            diag = res.diagnostics
            rows.append(
                dict(
                    d=d,
                    N=N,
                    seed=seed,
                    k=int(r.k),
                    delta_z=int(r.delta_z),
                    n_contacts=F.shape[0],
                    method=res.method,
                    route=diag.get("route", ""),
                    n_rows_used=diag.get("rare_event", {}).get(
                        "rows_used", diag.get("n_irredundant")
                    ),
                    cpu_seconds=cpu,
                    cpu_seconds_reduce=diag.get("seconds_reduce", 0.0),
                    log_V_f=res.log_value,
                    log_V_f_err=res.log_stderr,
                    converged=res.converged,
                )
            )
            print(pd.DataFrame(rows[-1:]).to_string(header=len(rows) == 1, index=False), flush=True)
            write_csv(args.out / "forcevolume_cost.csv", pd.DataFrame(rows), "benchmark", record)
    write_csv(args.out / "forcevolume_steps.csv", pd.DataFrame(counts), "benchmark", record)
    df = pd.DataFrame(rows)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4), tight_layout=True)
    ax = fig.subplots()
    for (d, N, method), g in df.groupby(["d", "N", "method"]):
        ax.scatter(g.delta_z, g.cpu_seconds, s=10, label=f"d={d} N={N} {method}")
    ax.set(yscale="log", xlabel="Delta Z", ylabel="CPU seconds per step")
    ax.legend(fontsize=6)
    fig.savefig(args.out / "forcevolume_cost.png", dpi=120)
    fig.savefig(args.out / "forcevolume_cost.pdf")
    summary = df.groupby(["d", "N", "method"]).agg(
        steps=("cpu_seconds", "size"), cpu_median=("cpu_seconds", "median")
    )
    print(summary.to_string())
    print(f"wrote {args.out / 'forcevolume_cost.csv'} and {args.out / 'forcevolume_steps.csv'}")
    return 0


def cap_proof(args) -> int:
    import time as _time

    import pandas as pd

    from jamming import cli
    from jamming.config import load_scene
    from jamming.forcevolume import forcevolume_series, load_forcevolume
    from jamming.forcevolume.series import SeriesSettings, rigidity_steps, source_identity
    from jamming.io import provenance, write_csv
    from jamming.rigidity import load_rigidity
    from jamming.scaling import load_summary

    scene = load_scene(args.config)
    results = Path(args.cap_proof)
    angoricity = Path(args.angoricity or results / "angoricity")
    work = Path(args.work or args.out / "cap_proof")
    rigidity = sorted((results / "rigidity").glob("d*/N*/seed*.h5"))
    curves = sorted(p for p in angoricity.glob("d*/N*.csv") if not p.stem.endswith("_fit"))
    if not rigidity or not curves:
        raise SystemExit(f"{results}: needs rigidity/d*/N*/seed*.h5 and {angoricity}/d*/N*.csv")
    record = provenance(None, 0, benchmark="forcevolume_cap", scene=str(args.config))
    rows = []
    for cap in args.caps:
        folder = work / f"cap{cap}"
        outputs = []
        cpu = 0.0
        for path in rigidity:
            rel = path.relative_to(results / "rigidity").with_suffix(".csv")
            out = folder / "forcevolume" / rel
            outputs.append(out)
            if out.exists():
                continue
            series = load_rigidity(path)
            seed = int(series.attrs["seed"])
            settings = SeriesSettings.from_config(
                {**scene["forcevolume"], "max_per_delta_z": cap}, seed=seed
            )
            source = source_identity(path)
            start = _time.process_time()
            forcevolume_series(
                rigidity_steps(series),
                out,
                provenance(None, seed, source=str(path), **source),
                settings,
                series.attrs,
                source=source,
            )
            cpu += _time.process_time() - start
        sc = scene["scaling"]
        argv = ["scaling", "--rigidity", *map(str, rigidity), "--forcevolume"]
        argv += [*map(str, outputs), "--angoricity", *map(str, curves)]
        argv += ["--estimator", scene["angoricity"]["main_estimator"]]
        argv += ["--min-pn2", str(sc["B_min_PN2"]), "--B-max-P", str(sc["B_max_P"])]
        argv += ["--dz-min", str(sc["fv_delta_z_min"])]
        if sc["fv_delta_z_max"] is not None:
            argv += ["--dz-max", str(sc["fv_delta_z_max"])]
        argv += ["--n-bootstrap", str(sc["n_bootstrap"]), "--m", str(scene["localpressure"]["m"])]
        argv += ["--seed", "0", "--out", str(folder / "summary.csv")]
        argv += ["--fits-out", str(folder / "fits.json")]
        argv += ["--entropy-out", str(folder / "entropy.csv")]
        if cli.main(argv) != 0:
            raise SystemExit(f"jamming scaling failed on {folder}")
        summary = load_summary(folder / "summary.csv").table
        for _, s in summary.iterrows():
            files = [o for o in outputs if o.parts[-3:-1] == (f"d{int(s.d)}", f"N{int(s.N)}")]
            tables = [load_forcevolume(o).table for o in files]
            rows.append(
                dict(
                    max_per_delta_z=cap,
                    d=int(s.d),
                    N=int(s.N),
                    steps=int(sum(len(x) for x in tables)),
                    step_seconds=float(sum(x["seconds"].sum() for x in tables)),
                    gamma=s.gamma,
                    gamma_err=s.gamma_err,
                    C=s.C,
                    C_err=s.C_err,
                    h_f_entropy=s.get("h_f_entropy"),
                    h_f_entropy_err=s.get("h_f_entropy_err"),
                    n_fv_failed=s.get("n_fv_failed", 0),
                    cpu_seconds_computed=cpu,
                )
            )
    df = pd.DataFrame(rows)
    base = df[df.max_per_delta_z == args.caps[0]].set_index(["d", "N"])
    for q in ("gamma", "C", "h_f_entropy"):
        ref = base.loc[list(zip(df.d, df.N))]
        df[f"{q}_shift_in_err"] = (df[q].to_numpy() - ref[q].to_numpy()) / ref[
            f"{q}_err"
        ].to_numpy()
    write_csv(args.out / "forcevolume_cap.csv", df, "benchmark", record)
    print(df.to_string(index=False))
    print(f"wrote {args.out / 'forcevolume_cap.csv'}")
    return 0


def main(argv=None) -> int:
    from jamming.config import default

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small grid (a few minutes)")
    parser.add_argument(
        "--repeats", type=int, default=None, help="timing repeats (default 1 quick, 3 full)"
    )
    parser.add_argument(
        "--out", type=Path, default=REPO / "results" / "benchmarks", help="output folder"
    )
    parser.add_argument(
        "--references",
        type=Path,
        default=REPO / "data" / "goodrich_packings",
        help="folder of the Goodrich reference packings",
    )
    parser.add_argument(
        "--cost", type=Path, nargs="+", default=None, help="rigidity series: measure the cost"
    )
    parser.add_argument("--max-delta-z", type=int, default=120, help="cost: largest Delta Z")
    parser.add_argument(
        "--n-particles", type=int, default=default("forcevolume.n_particles"), help="cost"
    )
    parser.add_argument("--n-runs", type=int, default=default("forcevolume.n_runs"), help="cost")
    parser.add_argument(
        "--exact-max-delta-z",
        type=int,
        default=default("forcevolume.exact_max_delta_z"),
        help="cost",
    )
    parser.add_argument(
        "--cap-proof", type=Path, default=None, help="a scene's results folder: the cap proof"
    )
    parser.add_argument("--config", type=Path, default=REPO / "config.yaml", help="cap proof")
    parser.add_argument("--angoricity", type=Path, default=None, help="cap proof")
    parser.add_argument("--work", type=Path, default=None, help="cap proof: working folder")
    parser.add_argument(
        "--time-first",
        type=int,
        default=None,
        help="cost: time only the first this many series (the others are counted)",
    )
    parser.add_argument(
        "--caps", type=int, nargs="+", default=[0, 1, 2, 3], help="cost: caps to count steps for"
    )
    args = parser.parse_args(argv)
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    args.out.mkdir(parents=True, exist_ok=True)
    if args.cap_proof:
        return cap_proof(args)
    return cost(args) if args.cost else work_precision(args)


if __name__ == "__main__":
    sys.exit(main())
