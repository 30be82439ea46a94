"""``jamming forcevolume``: the force volume V_f of every ladder step of a rigidity series.

Reads a ``rigidity_series`` file (``jamming.rigidity.load_rigidity``), writes the
``forcevolume_series`` CSV of docs/CONTRACTS.md. Argument checks only; the work is in
``jamming.forcevolume``.
"""

from __future__ import annotations

from pathlib import Path

from jamming.commands import add_config_hash


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "forcevolume",
        help="force volume V_f (solid angle of the SSS force cone) of each ladder step",
        description=(
            "For every ladder step with Delta Z <= --max-delta-z: V_f, the area on S^(Delta Z)"
            " of {lambda : F lambda >= 0} for the orthonormal SSS basis F, with its error bar."
            " 'auto' uses the exact hull/triangulation method up to --exact-max-delta-z (within"
            " --exact-time-budget) and the rare-event estimator beyond."
        ),
    )
    p.add_argument("rigidity", type=Path, help="input rigidity_series HDF5 (results/rigidity/...)")
    p.add_argument("output", type=Path, help="output forcevolume_series CSV (results/forcevolume/...)")
    p.add_argument("--max-delta-z", type=int, default=40, help="largest Delta Z to compute (default 40)")
    p.add_argument(
        "--method", choices=["auto", "exact", "montecarlo", "rare_event"], default="auto",
        help="estimator (default auto)",
    )
    p.add_argument(
        "--exact-max-delta-z", type=int, default=6,
        help="largest Delta Z for which auto tries the exact method (default 6)",
    )
    p.add_argument("--exact-time-budget", type=float, default=120.0,
                   help="seconds the exact method may take per step before it is refused (default 120)")
    p.add_argument("--n-runs", type=int, default=4, help="independent rare-event runs (default 4)")
    p.add_argument("--n-particles", type=int, default=1000, help="particles per rare-event run (default 1000)")
    p.add_argument("--no-resume", action="store_true", help="ignore a partial file of an earlier run")
    add_config_hash(p)
    p.add_argument("--seed", type=int, default=0, help="seed of the series (random streams and provenance)")
    p.set_defaults(func=run)


def run(args) -> int:
    from jamming.forcevolume import SeriesSettings, forcevolume_series, rigidity_steps
    from jamming.io import provenance

    settings = SeriesSettings(
        max_delta_z=args.max_delta_z, method=args.method, exact_max_delta_z=args.exact_max_delta_z,
        n_runs=args.n_runs, n_particles=args.n_particles, exact_time_budget=args.exact_time_budget,
        seed=args.seed,
    )
    if not args.rigidity.exists():
        raise ValueError(f"{args.rigidity}: no such rigidity series file")
    from jamming.rigidity import load_rigidity

    series = load_rigidity(args.rigidity)
    record = provenance(args.config_hash, args.seed, source=str(args.rigidity), **{
        f"forcevolume_{key}": value for key, value in vars(settings).items()})
    frame = forcevolume_series(
        rigidity_steps(series), args.output, record, settings,
        resume=not args.no_resume, log=lambda line: print(line, flush=True),
    )
    print(f"wrote {args.output} ({len(frame)} steps)")
    return 0
