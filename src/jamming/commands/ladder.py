"""``jamming ladder``: run (or resume) the pressure ladder of one (d, N, seed) series.

Thin wrapper: parses arguments into :class:`jamming.packings.ladder.LadderSettings` (which
refuses bad values before any work starts) and calls :func:`jamming.packings.ladder.run_ladder`.
"""

from __future__ import annotations

import sys

from jamming.packings.ladder import ConvergenceError, LadderSettings, run_ladder
from jamming.commands import add_config_hash


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "ladder",
        help="pressure ladder of one (d, N, seed) series -> packing_series HDF5",
        description="Random start, P = P_start, then n_per_decade steps per decade down to"
        " Delta Z = 0 and up to P_max; checkpoints every step into <out>.partial/ and resumes.",
    )
    p.add_argument("--d", type=int, required=True, help="spatial dimension (2..8)")
    p.add_argument("--N", type=int, required=True, help="number of particles (>= d + 2)")
    p.add_argument("--seed", type=int, required=True, help="seed of the random start")
    p.add_argument("--out", required=True, help="output file results/packings/d{d}/N{N}/seed{seed}.h5")
    p.add_argument("--P-start", type=float, default=1e-2)
    p.add_argument("--P-max", type=float, default=1e-1)
    p.add_argument("--P-floor", type=float, default=1e-12)
    p.add_argument("--n-per-decade", type=int, default=100)
    p.add_argument("--P-tolerance", type=float, default=1e-5)
    p.add_argument("--residual-tolerance", type=float, default=1e-10)
    p.add_argument("--max-adjustments", type=int, default=30)
    p.add_argument("--max-fire-iterations", type=int, default=2_000_000)
    p.add_argument("--stop-delta-z", type=int, default=0, help="low end: stop once Delta Z <= this")
    p.add_argument("--plateau-decades", type=float, default=2.0,
                   help="low end also when the contact network is unchanged over this many decades")
    add_config_hash(p)
    p.set_defaults(func=run)


def run(args) -> int:
    settings = LadderSettings(
        d=args.d, N=args.N, seed=args.seed, P_start=args.P_start, P_max=args.P_max,
        P_floor=args.P_floor, n_per_decade=args.n_per_decade, P_tolerance=args.P_tolerance,
        residual_tolerance=args.residual_tolerance, max_adjustments=args.max_adjustments,
        max_fire_iterations=args.max_fire_iterations, stop_delta_z=args.stop_delta_z,
        plateau_decades=args.plateau_decades,
    )
    try:
        run_ladder(settings, args.out, config_hash=args.config_hash, log=lambda s: print(s, flush=True))
    except ConvergenceError as exc:
        print(f"jamming ladder: error: {exc} (finished steps kept in {args.out}.partial/)", file=sys.stderr)
        return 1
    return 0
