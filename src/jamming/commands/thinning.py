"""`jamming thinning`: work-precision of the whole workflow from a finished scene.

Reads the finished series (``jamming.thinning.scene``), thins them one knob at a time,
refits the constants of every (d, N) and prices every setting (``jamming.thinning``);
writes the long table (``--out``), the cheapest setting per constant (``--cheapest-out``)
and one chart per constant (``--figures``). Defaults come from the config schema. No
science here.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from jamming.commands import add_config_hash
from jamming.commands.scaling import add_scaling_fit_options
from jamming.config import default

WORK_PRECISION_KIND = "thinning_work_precision"
CHEAPEST_KIND = "thinning_cheapest"
SUMMARY_KIND = "thinning_summary"


def _fit_options(p) -> None:
    from jamming.commands.angoricity import add_fit_options

    p.add_argument(
        "--estimator",
        default=default("angoricity.main_estimator"),
        help="angoricity estimator of A and P_c (config angoricity.main_estimator)",
    )
    p.add_argument(
        "--angoricity-bootstrap",
        type=int,
        default=default("angoricity.n_bootstrap"),
        help="series-bootstrap replicates of the angoricity (config angoricity.n_bootstrap)",
    )
    p.add_argument(
        "--bridge-gaps",
        action=argparse.BooleanOptionalAction,
        default=default("angoricity.bridge_gaps"),
        help="bridge steps without overlap with the variance estimator (angoricity.bridge_gaps)",
    )
    for key in ("fit_P_min", "fit_P_max"):
        p.add_argument(
            "--" + key.replace("_", "-"), dest=key, type=float, default=default(f"angoricity.{key}")
        )
    add_fit_options(p, "angoricity: {}")
    add_scaling_fit_options(p)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "thinning",
        help="work-precision of the workflow: thin a finished scene, refit, price"
        " -> results/thinning/work_precision.csv",
        description=(
            "Thins the finished series one knob at a time (every s-th ladder step, fewer"
            " seeds, clusters, force-volume runs or force volumes per Delta Z), refits B,"
            " gamma, C, P_c, A, h_f, delta z_c with bootstrap errors and prices each setting"
            " with the cost model (jamming.cluster). Nothing is recomputed."
        ),
    )
    p.add_argument("--rigidity", nargs="+", required=True, help="rigidity series files")
    p.add_argument("--forcevolume", nargs="+", required=True, help="force-volume series files")
    p.add_argument("--localpressure", nargs="+", required=True, help="local-pressure series")
    p.add_argument(
        "--packings", nargs="*", default=[], help="packings series (their recorded seconds)"
    )
    p.add_argument(
        "--strides",
        nargs="*",
        type=int,
        default=default("thinning.strides"),
        help="keep every s-th ladder step (default: every stride the scene allows)",
    )
    p.add_argument(
        "--seeds",
        nargs="*",
        type=int,
        default=default("thinning.seeds"),
        help="keep the first n seeds (default: 2, n/4, n/2, 3n/4 of the scene's n)",
    )
    p.add_argument(
        "--cluster-fractions", nargs="*", type=float, default=default("thinning.cluster_fractions")
    )
    p.add_argument("--fv-runs", nargs="*", type=int, default=default("thinning.fv_runs"))
    p.add_argument(
        "--fv-per-delta-z", nargs="*", type=int, default=default("thinning.fv_per_delta_z")
    )
    _fit_options(p)
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstraps")
    add_config_hash(p)
    p.add_argument("--out", required=True, type=Path, help="work_precision.csv to write")
    p.add_argument("--cheapest-out", required=True, type=Path, help="cheapest.csv to write")
    p.add_argument(
        "--summary-out", type=Path, default=None, help="one row per setting (worst shifts)"
    )
    p.add_argument(
        "--figures", type=Path, default=None, help="folder of the charts (none: no charts)"
    )
    p.add_argument(
        "--formats", nargs="+", default=default("figures.formats"), choices=("pdf", "png")
    )
    p.add_argument(
        "--chart-cost",
        choices=("model", "measured"),
        default="model",
        help="x axis of the charts: the cost model's core-hours, or those the files recorded",
    )
    p.set_defaults(
        func=run, outputs=("out", "cheapest_out", "summary_out"), output_dirs=("figures",)
    )

    q = subparsers.add_parser(
        "thinning-proxy",
        help="the thinning proxy check: a thinned ladder against one really run coarser"
        " -> results/benchmarks/thinning_proxy.csv",
        description=(
            "Refits the constants of the --fine results thinned to the --coarse results'"
            " steps per decade and of the --coarse results themselves (both results"
            " folders in the workflow's layout, the same systems and seeds), and writes"
            " them side by side with z = difference / combined error, and the recorded"
            " core-hours of both."
        ),
    )
    q.add_argument("--fine", type=Path, required=True, help="results folder of the fine ladder")
    q.add_argument(
        "--coarse",
        type=Path,
        nargs="+",
        required=True,
        help="results folders of coarser ladders (each compared with --fine thinned to it)",
    )
    _fit_options(q)
    q.add_argument("--seed", type=int, default=0, help="seed of the bootstraps")
    add_config_hash(q)
    q.add_argument(
        "--out", type=Path, default=Path("results/benchmarks/thinning_proxy.csv"), help="table"
    )
    q.set_defaults(func=run_proxy, outputs=("out",))


def _settings(args, m: int):
    from jamming.angoricity import AngoricitySettings
    from jamming.commands.angoricity import fit_option_values
    from jamming.scaling import FitOptions

    angoricity = AngoricitySettings.from_config(
        None,
        estimators=[args.estimator],
        main_estimator=args.estimator,
        n_bootstrap=args.angoricity_bootstrap,
        bridge_gaps=args.bridge_gaps,
        fit_P_min=args.fit_P_min,
        fit_P_max=args.fit_P_max,
        **fit_option_values(args),
    )
    opts = FitOptions(
        min_pn2=args.min_pn2, max_P=args.max_P, dz_min=args.dz_min, dz_max=args.dz_max,
        n_bootstrap=args.n_bootstrap, m=m, seed=args.seed,
    )  # fmt: skip
    return opts, angoricity


def _results(folder: Path):
    """A finished scene from a results folder in the workflow's layout."""
    from jamming.thinning import load_scene

    def files(stage, ext):
        found = sorted(folder.glob(f"{stage}/d*/N*/seed*.{ext}"))
        if not found and stage != "packings":
            raise ValueError(f"{folder}: no {stage}/d*/N*/seed*.{ext} files (a results folder?)")
        return found

    return load_scene(
        files("rigidity", "h5"),
        files("forcevolume", "csv"),
        files("localpressure", "h5"),
        files("packings", "h5"),
    )


def run_proxy(args) -> int:
    import pandas as pd

    from jamming import io
    from jamming.thinning.proxy import proxy_check

    fine = _results(args.fine)
    opts, angoricity = _settings(args, fine.m)
    tables = [proxy_check(fine, _results(c), opts, angoricity) for c in args.coarse]
    table = pd.concat(tables, ignore_index=True).assign(bridge_gaps=args.bridge_gaps)
    record = io.provenance(
        args.config_hash,
        args.seed,
        stage="thinning",
        benchmark="thinning_proxy",
        fine=str(args.fine),
        coarse=" ".join(str(c) for c in args.coarse),
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    io.write_csv(args.out, table, "thinning_proxy", record)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(table.to_string(index=False))
    print(args.out)
    return 0


def run(args) -> int:
    import pandas as pd

    from jamming import io
    from jamming.thinning import (
        Knobs,
        cheapest,
        draw_all,
        load_scene,
        settings_for,
        summary,
        work_precision,
    )

    knobs = Knobs.from_config(
        None,
        strides=args.strides,
        seeds=args.seeds,
        cluster_fractions=args.cluster_fractions,
        fv_runs=args.fv_runs,
        fv_per_delta_z=args.fv_per_delta_z,
    )
    scene = load_scene(args.rigidity, args.forcevolume, args.localpressure, args.packings)
    settings = settings_for(knobs, scene.shape())  # refuses a bad knob before any fit
    opts, angoricity = _settings(args, scene.m)
    table = work_precision(scene, settings, opts, angoricity, log=print)
    best = cheapest(table)
    record = io.provenance(
        args.config_hash,
        args.seed,
        stage="thinning",
        settings=",".join(s.label for s in settings),
        estimator=args.estimator,
    )
    io.write_csv(args.out, table, WORK_PRECISION_KIND, record)
    io.write_csv(args.cheapest_out, best, CHEAPEST_KIND, record)
    written = [args.out, args.cheapest_out]
    if args.summary_out is not None:
        io.write_csv(args.summary_out, summary(table), SUMMARY_KIND, record)
        written.append(args.summary_out)
    if args.figures is not None:
        cost = "core_hours" if args.chart_cost == "model" else "core_hours_measured"
        written += draw_all(table, args.figures, args.formats, record, cost)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(best.drop(columns="note").to_string(index=False))
    for path in written:
        print(path)
    return 0
