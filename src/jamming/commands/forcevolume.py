"""``jamming forcevolume``: the force volume V_f of the ladder steps of a rigidity series
that the figures need (Delta Z <= --max-delta-z, at most --max-per-delta-z per Delta Z).

Reads a ``rigidity_series`` file (``jamming.rigidity.load_rigidity``), writes the
``forcevolume_series`` CSV of docs/contracts.md. Argument checks only; the work is in
``jamming.forcevolume.series``. Defaults come from the config schema.
"""

from __future__ import annotations

from pathlib import Path

from jamming.commands import add_config_hash
from jamming.config import default

# jamming.forcevolume.METHODS, spelt out so that building the parser imports no science
METHODS = ("auto", "exact", "montecarlo", "rare_event")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "forcevolume",
        help="force volume V_f (solid angle of the SSS force cone) of each ladder step",
        description=(
            "For the ladder steps with Delta Z <= --max-delta-z (at most --max-per-delta-z of"
            " each Delta Z, spread evenly in P): V_f, the area on S^(Delta Z)"
            " of {lambda : F lambda >= 0} for the orthonormal SSS basis F, with its error bar."
            " 'auto' uses the exact hull/triangulation method up to --exact-max-delta-z (within"
            " --exact-time-budget) and the rare-event estimator beyond."
        ),
    )
    p.add_argument("rigidity", type=Path, help="input rigidity_series HDF5 (results/rigidity/...)")
    p.add_argument(
        "output", type=Path, help="output forcevolume_series CSV (results/forcevolume/...)"
    )
    p.add_argument(
        "--max-delta-z",
        type=int,
        default=default("forcevolume.max_delta_z"),
        help="largest Delta Z to compute (default %(default)s)",
    )
    p.add_argument(
        "--max-per-delta-z",
        type=int,
        default=default("forcevolume.max_per_delta_z") or 0,
        help="at most this many steps per Delta Z, spread evenly in P; 0: every step"
        " (default %(default)s)",
    )
    p.add_argument(
        "--method",
        choices=list(METHODS),
        default=default("forcevolume.method"),
        help="estimator (default %(default)s)",
    )
    p.add_argument(
        "--exact-max-delta-z",
        type=int,
        default=default("forcevolume.exact_max_delta_z"),
        help="largest Delta Z for which auto tries the exact method (default %(default)s)",
    )
    p.add_argument(
        "--exact-time-budget",
        type=float,
        default=float(default("forcevolume.exact_time_budget")),
        help="seconds the exact method may take per step before it is refused (default %(default)s)",
    )
    p.add_argument(
        "--n-runs",
        type=int,
        default=default("forcevolume.n_runs"),
        help="independent rare-event runs (default %(default)s)",
    )
    p.add_argument(
        "--n-particles",
        type=int,
        default=default("forcevolume.n_particles"),
        help="particles per rare-event run (default %(default)s)",
    )
    p.add_argument(
        "--no-resume",
        action="store_true",
        help="start afresh instead of resuming the saved steps of an earlier run (<output>.partial/)",
    )
    add_config_hash(p)
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the series (random streams and provenance); default: the rigidity file's",
    )
    p.set_defaults(func=run, outputs=("output",), memory="forcevolume")


def run(args) -> int:
    from jamming.forcevolume.series import (
        SeriesSettings,
        forcevolume_series,
        rigidity_steps,
        source_identity,
    )
    from jamming.io import provenance

    if not args.rigidity.exists():
        raise ValueError(f"{args.rigidity}: no such rigidity series file")
    from jamming.rigidity import load_rigidity
    from jamming.rigidity.series import basis_covers

    series = load_rigidity(args.rigidity)
    series_seed = series.attrs.get("seed")
    seed = int(series_seed) if args.seed is None and series_seed is not None else args.seed
    if seed is None:
        raise ValueError(f"{args.rigidity}: no seed attribute; pass --seed")
    if series_seed is not None and int(series_seed) != seed:
        raise ValueError(
            f"--seed {seed} differs from the seed {int(series_seed)} of {args.rigidity}"
        )
    settings = SeriesSettings(
        max_delta_z=args.max_delta_z,
        max_per_delta_z=args.max_per_delta_z,
        method=args.method,
        exact_max_delta_z=args.exact_max_delta_z,
        n_runs=args.n_runs,
        n_particles=args.n_particles,
        exact_time_budget=args.exact_time_budget,
        seed=seed,
    )
    # The rigidity stage stores the basis at the steps its own cap picks (all in range for 0).
    rigidity_cap = int(series.attrs.get("sss_max_per_delta_z", 0))
    if not basis_covers(rigidity_cap, settings.max_per_delta_z):
        raise ValueError(
            f"{args.rigidity} holds the SSS basis at the at most {rigidity_cap} steps per"
            f" Delta Z that --max-per-delta-z {rigidity_cap} picks (its"
            f" sss_max_per_delta_z); --max-per-delta-z {settings.max_per_delta_z} would pick"
            f" steps without one. Use --max-per-delta-z {rigidity_cap}, or rerun the rigidity"
            " stage with --sss-max-per-delta-z 0"
            + (f" or {settings.max_per_delta_z}" if settings.max_per_delta_z else "")
        )
    source = source_identity(args.rigidity)
    record = provenance(args.config_hash, seed, source=str(args.rigidity), **source)
    result = forcevolume_series(
        rigidity_steps(series),
        args.output,
        record,
        settings,
        series.attrs,
        source=source,
        resume=not args.no_resume,
        log=lambda line: print(line, flush=True),
    )
    print(f"wrote {args.output} ({len(result.table)} steps)")
    return 0
