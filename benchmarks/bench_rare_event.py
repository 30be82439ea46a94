"""Benchmarks of the rare-event estimator (jamming.forcevolume.rare_event), in three parts.

``--part cones`` (``DIR/rare_event.csv``, ``rare_event.png``): physics-like cones
(``jamming.testsystems.force_cone``, "exp" pinched and "unif" bounded forces, no closed
form: accuracy from a 2x-particles check run) and closed-form cones (the bias).

``--part speed`` (``DIR/rare_event_speed.csv``, ``rare_event_speed.png``): real packings
at Delta Z ~ 75-110 (N = 1024, d = 3; the SSS bases of a rigidity series, ``--rigidity``),
the way the stage runs them (``force_volume`` with the settings of each row: the stage's
old defaults as the baseline, measured in the same run, and the candidates). CPU seconds
(``time.process_time``) per packing, the medians of ``--repeats`` seeds, and the error of
ln V_f against a reference of many pooled runs.

``--part offset`` (``DIR/rare_event_offset.csv`` per variant, ``rare_event_offset_cones.csv``
per cone and variant, ``rare_event_offset.png``): the systematic offset of rare_event
against the exact method on real packings at Delta Z = 2..7 (the steps of the rigidity
series under ``--rigidity``), with many independent runs per cone, for N = 100 and 400
and for runs that adapt their own schedule against runs that follow a pilot's: the
offset of the log of the mean of all runs (a bias in P), of the log of the mean of R
runs (the stage's estimate before the correction; compare -var/2R) and of the estimate
(with the s^2/2 correction).

Usage: python benchmarks/bench_rare_event.py --part cones|speed|offset [--quick] [--out DIR]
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
from jamming.io import provenance, write_csv
from jamming.testsystems import force_cone, orthant, weyl_a

REPO = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------------ part: cones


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


def part_cones(args):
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
    fig, ax = _figure()
    for setting, marker in [("N500", "o"), ("N1000", "s")]:
        d = df[df.setting == setting]
        ax.scatter(d.cpu_seconds, d.log_p_err, marker=marker, label=setting)
        for _, r in d.iterrows():
            ax.annotate(r.cone, (r.cpu_seconds, r.log_p_err), fontsize=6)
    ax.set(xscale="log", yscale="log", xlabel="CPU seconds (4 runs)", ylabel="stated SE of ln P")
    ax.legend()
    _save(fig, out, "rare_event")


def _figure():
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4), tight_layout=True)
    return fig, fig.subplots()


def _save(fig, out: Path, name: str):
    fig.savefig(out / f"{name}.png", dpi=120)
    fig.savefig(out / f"{name}.pdf")
    print(f"wrote {out / (name + '.csv')} and {out / (name + '.png')}")


def _packing_cones(rigidity: Path, dz_lo: int, dz_hi: int, per_dz: int):
    """(label, delta_z, F) of up to per_dz steps per Delta Z in [dz_lo, dz_hi], taken in turn
    from the series under ``rigidity`` (each series contributes before any repeats)."""
    from jamming.rigidity import load_rigidity

    files = sorted(Path(rigidity).rglob("seed*.h5"))
    if not files:
        raise SystemExit(f"{rigidity}: no rigidity series (seed*.h5) below this folder")
    found: dict[int, list] = {dz: [] for dz in range(dz_lo, dz_hi + 1)}
    per_series = []
    for path in files:
        series = load_rigidity(path)
        table = series.table
        table = table[table["has_sss"] & (table["delta_z"] >= dz_lo) & (table["delta_z"] <= dz_hi)]
        name = f"d{series.attrs['d']}N{series.attrs['N']}s{series.attrs['seed']}"
        per_series.append([(name, series, int(r.k), int(r.delta_z)) for r in table.itertuples()])
    for turn in range(max((len(s) for s in per_series), default=0)):
        for steps in per_series:
            for name, series, k, dz in steps[turn : turn + 1]:
                if len(found[dz]) < per_dz and all(n != name for n, _, _ in found[dz]):
                    found[dz].append((name, series, k))
    for dz, chosen in found.items():
        for name, series, k in chosen:
            yield f"{name} k={k}", dz, series.sss(k)


# ----------------------------------------------------------------------- part: speed

# (label, options of force_volume, repeats in full mode, largest Delta Z). "old default"
# is the stage before issue 15: LP reduction first, every run adapting its own schedule,
# N = 1000, R = 4 (about 10 CPU minutes per packing at Delta Z = 99, 90 % of it the
# reduction: --old-default adds it); "old, no reduction" is its estimator alone, the
# baseline of the ratio cpu_over_old (up to --baseline-dz-max). "no subset" is the pilot
# estimator on every row with the analytic arc (the stage at the start of this round);
# "analytic" moves on the row subset with the analytic arc; the others are the defaults
# (row subset within 3.5 EP standard deviations, constraints by shrinkage, pilot 0.3 N).
# "reference" adds long runs to the pooled reference.
OLD = dict(
    n_particles=1000, n_runs=4, pilot=False, max_moves=50, row_margin=None, analytic_arc=True
)
NO_SUBSET = dict(row_margin=None, analytic_arc=True, pilot_fraction=0.5)
SPEED_SETTINGS = [
    ("old, no reduction", {**OLD, "reduce_max_dim": 0}, 1, None),
    ("no subset N250 R4", dict(n_particles=250, n_runs=4, max_moves=100, **NO_SUBSET), 1, 100),
    ("analytic N250 R4", dict(n_particles=250, n_runs=4, max_moves=100, analytic_arc=True), 1, 100),
    ("stage N250 R4", dict(n_particles=250, n_runs=4, max_moves=100), 1, None),
    ("N250 R2", dict(n_particles=250, n_runs=2, max_moves=100), 3, None),
    ("N150 R4", dict(n_particles=150, n_runs=4, max_moves=100), 3, None),
    ("reference N1000 R4", dict(n_particles=1000, n_runs=4, max_moves=100), 1, None),
]
OLD_DEFAULT = ("old default", {**OLD, "reduce_max_dim": 10**6}, 1, None)


def part_speed(args):
    """CPU and error of ln V_f per packing at Delta Z ~ 100 for each setting."""
    from jamming.forcevolume import force_volume
    from jamming.rigidity import load_rigidity

    out = Path(args.out)
    if args.from_runs:
        # the summary again from the per-estimate table of an earlier run (no timing)
        from jamming.io import read_csv

        frame, header = read_csv(out / "rare_event_speed_runs.csv", "benchmark")
        record = {k: v for k, v in header.items() if k not in ("jamming_kind", "rows")}
        print(_speed_tables(frame.to_dict("records"), out, record).to_string(index=False))
        return
    series = load_rigidity(args.rigidity)
    table = series.table
    table = table[table["has_sss"] & (table["delta_z"] >= args.dz_lo)]
    table = table[table["delta_z"] <= args.dz_hi].sort_values("delta_z")
    if table.empty:
        raise SystemExit(
            f"{args.rigidity}: no SSS basis with {args.dz_lo} <= Delta Z <= {args.dz_hi}"
        )
    steps = [(int(r.k), int(r.delta_z)) for r in table.itertuples()]
    if args.quick:
        steps = steps[:1]
    record = provenance(
        None, 1, benchmark="rare_event_speed", quick=bool(args.quick), rigidity=str(args.rigidity)
    )
    rows = []
    settings = ([OLD_DEFAULT] if args.old_default else []) + SPEED_SETTINGS
    for k_step, dz in steps:
        F = series.sss(k_step)
        for label, options, repeats, dz_max in settings:
            if dz_max is not None and dz > dz_max:
                continue
            if args.quick and options["n_particles"] * options["n_runs"] > 600:
                continue  # minutes each: the full run measures the baseline
            for rep in range(1 if args.quick else repeats):
                if label.startswith("old") and dz > args.baseline_dz_max:
                    continue
                t = time.process_time()
                res = force_volume(F, method="rare_event", rng=[dz, rep], **options)
                cpu = time.process_time() - t
                re_diag = res.diagnostics["rare_event"]
                rows.append(
                    dict(
                        packing=f"k={k_step}",
                        delta_z=dz,
                        m=F.shape[0],
                        m_used=re_diag.get("m"),
                        setting=label,
                        n_particles=options["n_particles"],
                        n_runs=options["n_runs"],
                        max_moves=options["max_moves"],
                        pilot=options.get("pilot", True),
                        row_margin=options.get("row_margin", 3.5),
                        analytic_arc=options.get("analytic_arc", False),
                        rows_used=re_diag.get("rows_used"),
                        repeat=rep,
                        log_V=res.log_value,
                        log_V_err=res.log_stderr,
                        cpu_seconds=cpu,
                        cpu_seconds_reduce=res.diagnostics.get("seconds_reduce", 0.0),
                        sweeps=float(np.mean([sum(r["sweeps_per_step"]) for r in re_diag["runs"]])),
                        levels=float(np.mean(res.diagnostics["n_levels"])),
                        converged=res.converged,
                        run_log_p=" ".join(f"{v:.6f}" for v in res.diagnostics["run_log_p"]),
                        log_sphere=res.log_value
                        - re_diag["log_mean_p"]
                        - re_diag.get("log_correction", 0.0),
                    )
                )
                print(
                    f"Delta Z={dz} {label:18s} rep {rep}: ln V_f = {res.log_value:.3f} +-"
                    f" {res.log_stderr:.3f}, {cpu:.1f} s CPU",
                    flush=True,
                )
                _speed_tables(rows, out, record)
    summary = _speed_tables(rows, out, record)
    print(summary.to_string(index=False))
    fig, ax = _figure()
    for _, r in summary.iterrows():
        ax.scatter(r.cpu_seconds_median, r.rms_error, marker="o" if r.pilot else "x")
        ax.annotate(r.setting, (r.cpu_seconds_median, r.rms_error), fontsize=6)
    ax.axhline(0.1, color="grey", lw=0.5)
    ax.axvline(10.0, color="grey", lw=0.5)
    ax.set(
        xscale="log",
        xlabel="CPU seconds per packing (median)",
        ylabel="RMS error of ln V_f against the pooled reference",
        title=f"rare_event at Delta Z = {steps[0][1]}..{steps[-1][1]}, m ~ {rows[0]['m']}",
    )
    _save(fig, out, "rare_event_speed")


def _speed_tables(rows, out, record):
    """Per-estimate table with errors against a leave-one-setting-out reference, and the
    summary per setting. The reference of a packing is the log of the mean P of every
    pilot run (each unbiased in P) of the other settings, plus its s^2 / 2."""
    df = pd.DataFrame(rows)
    ref, ref_err = [], []
    for _, r in df.iterrows():
        others = df[(df.packing == r.packing) & df.pilot & (df.setting != r.setting)]
        runs = np.array([float(v) for s in others.run_log_p for v in s.split()])
        if runs.size < 2:
            ref.append(np.nan)
            ref_err.append(np.nan)
            continue
        lm = _log_mean_exp(runs)
        s2 = _rel_var(runs) / runs.size
        ref.append(lm + s2 / 2 + float(others.log_sphere.iloc[0]))
        ref_err.append(math.sqrt(s2))
    df["log_V_ref"], df["log_V_ref_err"] = ref, ref_err
    df["error"] = df["log_V"] - df["log_V_ref"]
    # an honest error bar has |error| / stated of order 1 (the reference's own error
    # added in quadrature)
    df["z"] = df["error"] / np.hypot(df["log_V_err"], df["log_V_ref_err"])
    write_csv(out / "rare_event_speed_runs.csv", df, "benchmark", record)
    summary = (
        df.groupby("setting", sort=False)
        .agg(
            n_particles=("n_particles", "first"),
            n_runs=("n_runs", "first"),
            max_moves=("max_moves", "first"),
            pilot=("pilot", "first"),
            estimates=("error", "size"),
            cpu_seconds_median=("cpu_seconds", "median"),
            cpu_seconds_reduce=("cpu_seconds_reduce", "median"),
            rms_error=("error", lambda e: float(np.sqrt(np.nanmean(np.square(e))))),
            mean_error=("error", "mean"),
            stated_err_median=("log_V_err", "median"),
            ref_err_median=("log_V_ref_err", "median"),
            z_rms=("z", lambda z: float(np.sqrt(np.nanmean(np.square(z))))),
            sweeps_median=("sweeps", "median"),
            rows_used_median=("rows_used", "median"),
            m_median=("m", "median"),
        )
        .reset_index()
    )
    # the ratio to the baseline packing by packing (the baseline runs only on some)
    base_label = "old default" if (df.setting == "old default").any() else "old, no reduction"
    base = df[df.setting == base_label].groupby("packing")["cpu_seconds"].median()
    per = df[df.packing.isin(base.index)].groupby(["setting", "packing"])["cpu_seconds"].median()
    ratio = (per / base.reindex(per.index.get_level_values("packing")).to_numpy()).groupby(
        "setting"
    )
    summary["cpu_over_old"] = summary["setting"].map(ratio.median())
    summary["baseline"] = base_label
    write_csv(out / "rare_event_speed.csv", summary, "benchmark", record)
    return summary


# ---------------------------------------------------------------------- part: offset


OFFSET_VARIANTS = [(100, False), (100, True), (400, False), (400, True)]  # (N, pilot)


def part_offset(args):
    """Offset of rare_event against exact on real packings, with n_big runs per cone, for
    N = 100 and 400 particles, each with every run adapting its own schedule (the stage
    before issue 15) and with the pilot's schedule (now)."""
    from jamming.forcevolume import ExactRefused, force_volume, log_sphere_area

    out = Path(args.out)
    n_big = 12 if args.quick else 60
    per_dz = 2 if args.quick else 7
    R = args.n_runs
    record = provenance(
        None,
        1,
        benchmark="rare_event_offset",
        quick=bool(args.quick),
        n_runs_stage=R,
        runs_per_cone=n_big,
        rigidity=str(args.rigidity),
    )
    cones = []
    for i, (label, dz, F) in enumerate(_packing_cones(args.rigidity, 2, 7, per_dz)):
        try:
            ex = force_volume(F, method="exact")
        except ExactRefused as exc:
            print(f"{label}: exact refused ({str(exc)[:80]}); skipped", flush=True)
            continue
        if not ex.converged or ex.log_stderr > 1e-3:
            continue
        exact_log_p = ex.log_value - log_sphere_area(F.shape[1])  # the runs are ln P
        for n_particles, pilot in OFFSET_VARIANTS:
            t = time.process_time()
            res = force_volume(
                F,
                method="rare_event",
                rng=1000 + i,
                n_particles=n_particles,
                n_runs=n_big,
                pilot=pilot,
            )
            cpu = time.process_time() - t
            runs = np.asarray(res.diagnostics["run_log_p"], dtype=float)
            groups = runs[: (n_big // R) * R].reshape(-1, R)
            lm = np.array([_log_mean_exp(g) for g in groups])  # ln of the mean of R runs
            spread2 = np.array([_rel_var(g) / R for g in groups])  # stderr_spread^2
            cones.append(
                dict(
                    cone=label,
                    delta_z=dz,
                    m=F.shape[0],
                    n_particles=n_particles,
                    pilot=pilot,
                    log_V_exact=ex.log_value,
                    sd_run_log_p=float(np.std(runs, ddof=1)),
                    offset_mean_log=float(np.mean(runs) - exact_log_p),
                    offset_log_mean_all=float(_log_mean_exp(runs) - exact_log_p),
                    offset_log_mean_R=float(np.mean(lm) - exact_log_p),
                    offset_stage=float(np.mean(lm + spread2 / 2) - exact_log_p),
                    cpu_seconds_per_run=cpu / n_big,
                )
            )
            print(
                pd.DataFrame(cones[-1:]).to_string(header=len(cones) == 1, index=False),
                flush=True,
            )
        write_csv(out / "rare_event_offset_cones.csv", pd.DataFrame(cones), "benchmark", record)
    df = pd.DataFrame(cones)
    rows = []
    for (n_particles, pilot), g in df.groupby(["n_particles", "pilot"], sort=False):
        n = len(g)
        var = g["sd_run_log_p"] ** 2

        def mean_se(column, g=g, n=n):
            return float(g[column].mean()), float(g[column].std(ddof=1) / math.sqrt(n))

        all_runs, all_err = mean_se("offset_log_mean_all")
        raw, raw_err = mean_se("offset_log_mean_R")
        stage, stage_err = mean_se("offset_stage")
        single, single_err = mean_se("offset_mean_log")
        rows.append(
            dict(
                n_particles=n_particles,
                schedule="pilot" if pilot else "adaptive",
                n_cones=n,
                offset_all_runs=all_runs,
                offset_all_runs_err=all_err,
                offset_log_mean_R=raw,
                offset_log_mean_R_err=raw_err,
                predicted_minus_var_over_2R=float(-var.mean() / (2 * R)),
                offset_estimate=stage,
                offset_estimate_err=stage_err,
                offset_single_run=single,
                offset_single_run_err=single_err,
                predicted_minus_var_over_2=float(-var.mean() / 2),
                sd_run_log_p_median=float(g["sd_run_log_p"].median()),
                runs_per_cone=n_big,
                R=R,
            )
        )
    summary = pd.DataFrame(rows)
    print(summary.to_string(index=False))
    write_csv(out / "rare_event_offset.csv", summary, "benchmark", record)
    fig, ax = _figure()
    ax.axhline(0, color="grey", lw=0.5)
    for (n_particles, pilot), g in df.groupby(["n_particles", "pilot"], sort=False):
        shift = 0.1 * (2 * pilot - 1) + 0.05 * (n_particles == 400)
        ax.scatter(
            g["delta_z"] + shift,
            g["offset_log_mean_all"],
            s=10,
            marker="o" if pilot else "x",
            label=f"N = {n_particles}, {'pilot' if pilot else 'adaptive'}",
        )
    ax.set(
        xlabel="Delta Z",
        ylabel=f"ln (mean P of {n_big} runs) - ln P (exact)",
        title="rare_event against exact on real packings",
    )
    ax.legend(fontsize=7)
    _save(fig, out, "rare_event_offset")


def _log_mean_exp(v):
    v = np.asarray(v, dtype=float)
    mx = np.max(v)
    return float(mx + math.log(np.mean(np.exp(v - mx))))


def _rel_var(v):
    """Sample variance of P_r / mean(P) over the runs (what stderr_spread^2 * R estimates)."""
    rel = np.exp(np.asarray(v) - _log_mean_exp(v))
    return float(np.var(rel, ddof=1))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=["cones", "speed", "offset"], default="cones")
    ap.add_argument("--quick", action="store_true", help="small sizes only (about a minute)")
    ap.add_argument(
        "--out", type=Path, default=REPO / "results" / "benchmarks", help="output folder"
    )
    ap.add_argument(
        "--rigidity",
        type=Path,
        default=REPO / "results" / "rigidity",
        help="offset: folder of rigidity series (Delta Z = 2..7 is used); speed: one rigidity"
        " series file with SSS bases at Delta Z ~ 100",
    )
    ap.add_argument(
        "--old-default",
        action="store_true",
        help="speed: also the stage before issue 15 with its LP reduction (minutes per packing)",
    )
    ap.add_argument(
        "--from-runs",
        action="store_true",
        help="speed: rewrite the summary from DIR/rare_event_speed_runs.csv (no timing)",
    )
    ap.add_argument("--dz-lo", type=int, default=70, help="speed: smallest Delta Z")
    ap.add_argument("--dz-hi", type=int, default=120, help="speed: largest Delta Z")
    ap.add_argument(
        "--baseline-dz-max",
        type=int,
        default=100,
        help="speed: the old default (minutes per packing) only up to this Delta Z",
    )
    ap.add_argument("--n-runs", type=int, default=3, help="offset: runs per estimate (stage)")
    args = ap.parse_args(argv)
    Path(args.out).mkdir(parents=True, exist_ok=True)
    {"cones": part_cones, "offset": part_offset, "speed": part_speed}[args.part](args)


if __name__ == "__main__":
    main()
