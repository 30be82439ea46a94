"""`jamming scaling`: fit the constants of every (d, N) and write the summary table.

The per-series files are grouped by the (d, N, seed) their attributes record (see
:mod:`jamming.scaling.inputs`). Defaults come from the config schema. No science here.
"""

from __future__ import annotations

from jamming.commands import add_config_hash
from jamming.config import default


def add_scaling_fit_options(p) -> None:
    """The fit ranges and bootstrap of the scaling stage (config section ``scaling``), as
    ``jamming scaling`` and the thinning commands that refit with it take them."""
    p.add_argument(
        "--min-pn2",
        type=float,
        default=default("scaling.B_min_PN2"),
        help="B fit range: ladder steps with P N^2 >= this (config scaling.B_min_PN2)",
    )
    p.add_argument(
        "--B-max-P",
        dest="max_P",
        type=float,
        default=default("scaling.B_max_P"),
        help="B fit range: ladder steps with P <= this, near jamming (config scaling.B_max_P)",
    )
    p.add_argument(
        "--dz-min",
        type=int,
        default=default("scaling.fv_delta_z_min"),
        help="V_f fit range: smallest Delta Z (config scaling.fv_delta_z_min)",
    )
    p.add_argument(
        "--dz-max",
        type=int,
        default=default("scaling.fv_delta_z_max"),
        help="V_f fit range: largest Delta Z (config scaling.fv_delta_z_max; default: all)",
    )
    p.add_argument(
        "--n-bootstrap",
        type=int,
        default=default("scaling.n_bootstrap"),
        help="bootstrap replicates over series (config scaling.n_bootstrap)",
    )


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "scaling",
        help="fit B, C, gamma, h_f, delta z_c per (d, N) -> results/tables/summary.csv",
        description="Fits with bootstrap errors over series; see jamming.scaling.",
    )
    p.add_argument("--rigidity", nargs="+", required=True, help="rigidity series files")
    p.add_argument("--forcevolume", nargs="+", required=True, help="force-volume series files")
    p.add_argument(
        "--angoricity",
        nargs="*",
        default=[],
        help="angoricity curves (the _fit.json beside each is read too)",
    )
    p.add_argument(
        "--estimator",
        default=default("angoricity.main_estimator"),
        help="angoricity estimator whose fit is used (config angoricity.main_estimator)",
    )
    add_scaling_fit_options(p)
    p.add_argument(
        "--m",
        type=int,
        default=default("localpressure.m"),
        help="cluster size m, for A/(d m) where the angoricity fit lacks it (config localpressure.m)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    add_config_hash(p)
    p.add_argument("--out", required=True, help="summary.csv")
    p.add_argument("--fits-out", required=True, help="diagnostics JSON (fit ranges, intervals)")
    p.add_argument("--entropy-out", required=True, help="entropy-comparison curves CSV")
    p.set_defaults(func=run, outputs=("out", "fits_out", "entropy_out"))


def run(args) -> int:
    import pandas as pd

    from jamming import io, scaling

    opts = scaling.FitOptions(
        min_pn2=args.min_pn2, max_P=args.max_P, dz_min=args.dz_min, dz_max=args.dz_max,
        n_bootstrap=args.n_bootstrap, m=args.m, seed=args.seed,
    )  # fmt: skip
    systems = scaling.load_systems(args.rigidity, args.forcevolume, args.angoricity, args.estimator)
    table, record, curves = scaling.summarize(systems, opts)
    prov = io.provenance(args.config_hash, args.seed, stage="scaling", estimator=args.estimator)
    scaling.write_summary(table, record, curves, args.out, args.fits_out, args.entropy_out, prov)
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(table.to_string(index=False))
    return 0
