"""`jamming scaling`: fit the constants of every (d, N) and write the summary table.

Groups the per-series files by the d<d>/N<N>/seed<seed> of their paths. No science here.
"""

from __future__ import annotations

from jamming.commands import add_config_hash


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "scaling",
        help="fit B, C, gamma, h_f, delta z_c per (d, N) -> results/tables/summary.csv",
        description="Fits with bootstrap errors over series; see jamming.scaling.",
    )
    p.add_argument("--rigidity", nargs="+", required=True, help="rigidity series files (.../d*/N*/seed*.h5)")
    p.add_argument("--forcevolume", nargs="+", required=True, help="force-volume series files (.../seed*.csv)")
    p.add_argument("--angoricity", nargs="*", default=[], help="angoricity curves (.../d*/N*.csv; the _fit.json beside each)")
    p.add_argument("--estimator", default="logistic", help="angoricity estimator whose fit is used")
    p.add_argument("--min-pn2", type=float, default=10.0, help="B fit range: ladder steps with P N^2 >= this")
    p.add_argument("--dz-min", type=int, default=1, help="V_f fit range: smallest Delta Z")
    p.add_argument("--dz-max", type=int, default=None, help="V_f fit range: largest Delta Z (default: all)")
    p.add_argument("--n-bootstrap", type=int, default=200, help="bootstrap replicates over series")
    p.add_argument("--m", type=int, default=None, help="cluster size m (for A/(d m) if the fit lacks it)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    add_config_hash(p)
    p.add_argument("--out", required=True, help="summary.csv")
    p.add_argument("--fits-out", required=True, help="diagnostics JSON (fit ranges, intervals)")
    p.add_argument("--entropy-out", required=True, help="entropy-comparison curves CSV")
    p.set_defaults(func=run)


def run(args) -> int:
    from jamming import io, scaling

    if args.n_bootstrap < 0:
        raise ValueError(f"--n-bootstrap must be >= 0, got {args.n_bootstrap}")
    if args.min_pn2 <= 0:
        raise ValueError(f"--min-pn2 must be positive, got {args.min_pn2}")
    if args.dz_max is not None and args.dz_max < args.dz_min:
        raise ValueError(f"--dz-max={args.dz_max} must be >= --dz-min={args.dz_min}")
    opts = scaling.FitOptions(
        min_pn2=args.min_pn2, dz_min=args.dz_min, dz_max=args.dz_max,
        n_bootstrap=args.n_bootstrap, seed=args.seed, m=args.m,
    )
    systems = scaling.load_systems(args.rigidity, args.forcevolume, args.angoricity, args.estimator)
    table, record, curves = scaling.summarize(systems, opts)
    prov = io.provenance(args.config_hash, args.seed, stage="scaling", estimator=args.estimator)
    scaling.write_summary(table, record, curves, args.out, args.fits_out, args.entropy_out, prov)
    with __import__("pandas").option_context("display.width", 200, "display.max_columns", 30):
        print(table.to_string(index=False))
    return 0
