"""``jamming packings``: run (or resume) the pressure ladder of one (d, N, seed) series.

Thin wrapper: parses arguments into :class:`jamming.packings.LadderSettings` (which
refuses bad values before any work starts) and calls :func:`jamming.packings.run_ladder`.
Defaults come from the config schema (``packing.*``). Exit code 1 when a step does not
converge (the finished steps stay in the checkpoint), 2 for bad input.
"""

from __future__ import annotations

import sys

from jamming.commands import add_config_hash
from jamming.config import default

# option -> config key of the section "packing" (the schema holds the defaults)
SCHEMA_OPTIONS = (
    ("--P-start", "P_start", float, "pressure of the first packing, set from random positions"),
    ("--P-max", "P_max", float, "high end of the ladder"),
    ("--P-min", "P_min", float, "low end of the ladder"),
    (
        "--isostatic-decades",
        "isostatic_decades",
        float,
        "go on at least this many decades below the first step with Delta Z = 0",
    ),
    ("--P-floor", "P_floor", float, "no target below this"),
    ("--n-per-decade", "n_per_decade", int, "ladder steps per decade of pressure"),
    ("--P-tolerance", "P_tolerance", float, "accept a step when |P/P_target - 1| <= this"),
    (
        "--residual-tolerance",
        "residual_tolerance",
        float,
        "max net force on a non-rattler over mean contact force",
    ),
    ("--max-adjustments", "max_adjustments", int, "secant density adjustments per step"),
    ("--max-fire-iterations", "max_fire_iterations", int, "FIRE budget of one minimisation"),
    ("--protocol", "protocol", str, "how a step reaches its target: continuation or secant"),
)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "packings",
        help="pressure ladder of one (d, N, seed) series -> packings_series HDF5",
        description="Random start, P = P_start, then n_per_decade steps per decade down to"
        " P_min (on the isostatic network below Delta Z = 0) and up to P_max; checkpoints"
        " every step into <out>.partial/ and resumes (a checkpoint of other settings is"
        " refused; --no-resume starts afresh).",
    )
    p.add_argument("--d", type=int, required=True, help="spatial dimension (2..8)")
    p.add_argument("--N", type=int, required=True, help="number of particles (>= d + 2)")
    p.add_argument("--seed", type=int, required=True, help="seed of the random start")
    p.add_argument(
        "--out", required=True, help="output file results/packings/d{d}/N{N}/seed{seed}.h5"
    )
    for option, key, kind, text in SCHEMA_OPTIONS:
        value = default(f"packing.{key}")
        p.add_argument(option, dest=key, type=kind, default=value, help=f"{text} (default {value})")
    p.add_argument(
        "--stop-delta-z",
        type=int,
        default=None,
        help="stop the way down at the first step with Delta Z <= this (the Figure 1 series,"
        " config figure1.stop_delta_z; default: go on to the low end pressure)",
    )
    p.add_argument(
        "--no-resume",
        dest="resume",
        action="store_false",
        help="discard the steps saved in <out>.partial/ and start afresh",
    )
    add_config_hash(p)
    p.set_defaults(func=run, outputs=("out",), memory="packings")


def run(args) -> int:
    from jamming.packings.ladder import ConvergenceError, LadderSettings, run_ladder

    settings = LadderSettings(
        d=args.d,
        N=args.N,
        seed=args.seed,
        stop_delta_z=args.stop_delta_z,
        **{key: getattr(args, key) for _, key, _, _ in SCHEMA_OPTIONS},
    )
    try:
        run_ladder(
            settings,
            args.out,
            config_hash=args.config_hash,
            resume=args.resume,
            log=lambda s: print(s, flush=True),
        )
    except ConvergenceError as exc:
        print(
            f"jamming packings: error: {exc} (finished steps kept in {args.out}.partial/)",
            file=sys.stderr,
        )
        return 1
    return 0
