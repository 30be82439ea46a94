"""``jamming rigidity``: rigidity, counting and SSS basis of every step of a packings series.

Reads a packings series file (``jamming.packings.series.load_series``), writes the
``rigidity_series`` file of docs/contracts.md. Argument checks only; the work is in
``jamming.rigidity``. Defaults of config keys come from the schema
(``jamming.config.default``).
"""

from __future__ import annotations

from pathlib import Path

from jamming.commands import add_config_hash
from jamming.config import default


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "rigidity",
        help="rigidity matrix, Delta Z counting and SSS basis of each ladder step",
        description=(
            "For every ladder step of a packings series: contacts among stable particles, the"
            " rigidity matrix R and the Delta Z counting; an orthonormal basis of the states of"
            " self stress where Delta Z <= --sss-max-delta-z (at most --sss-max-per-delta-z"
            " steps of each Delta Z); the check N_contact - rank(R) = Delta Z + 1 there and at"
            " every step with k % --rank-every == 0."
        ),
    )
    p.add_argument("packings", type=Path, help="input packings series HDF5 (results/packings/...)")
    p.add_argument("output", type=Path, help="output rigidity_series HDF5 (results/rigidity/...)")
    p.add_argument(
        "--sss-max-delta-z",
        type=int,
        default=default("rigidity.sss_max_delta_z"),
        help="store the SSS basis only for steps with Delta Z up to this"
        " (default %(default)s: config key rigidity.sss_max_delta_z)",
    )
    p.add_argument(
        "--sss-max-per-delta-z",
        type=int,
        default=default("rigidity.sss_max_per_delta_z"),
        help="the SSS basis at most at this many steps of each Delta Z, the ones the force"
        " volume stage picks with the same cap (0 = every step up to --sss-max-delta-z;"
        " default %(default)s: config key rigidity.sss_max_per_delta_z)",
    )
    p.add_argument(
        "--rank-every",
        type=int,
        default=default("rigidity.rank_every"),
        help="rank(R) and the singular values at the basis steps and at every step with"
        " k %% RANK_EVERY == 0, the Delta Z counting alone elsewhere (1 = every step;"
        " default %(default)s: config key rigidity.rank_every)",
    )
    p.add_argument(
        "--method",
        choices=["auto", "dense", "sparse"],
        default="auto",
        help="dense SVD, sparse factorisation, or auto (dense for small R; default)",
    )
    p.add_argument(
        "--factorization",
        choices=["multifrontal", "superlu"],
        default=default("rigidity.factorization"),
        help="factor of K = R'^T R' in the sparse route: multifrontal Cholesky (nested"
        " dissection, LAPACK fronts) or scipy's SuperLU (the route before issue 15)"
        " (default %(default)s: config key rigidity.factorization)",
    )
    p.add_argument(
        "--no-resume",
        action="store_true",
        help="start afresh: remove the steps an earlier run saved in <output>.partial/"
        " (by default they are resumed, and refused if their settings differ)",
    )
    add_config_hash(p)
    p.add_argument("--seed", type=int, default=None, help="seed of the series (provenance)")
    p.set_defaults(func=run, outputs=("output",))


def run(args) -> int:
    from jamming.io import provenance
    from jamming.rigidity import analyze_series

    if args.sss_max_delta_z < 0:
        raise ValueError(f"--sss-max-delta-z must be >= 0, got {args.sss_max_delta_z}")
    if args.sss_max_per_delta_z < 0:
        raise ValueError(
            f"--sss-max-per-delta-z must be >= 0 (0 = no cap), got {args.sss_max_per_delta_z}"
        )
    if args.rank_every < 1:
        raise ValueError(
            f"--rank-every must be >= 1 (1 = the rank at every step), got {args.rank_every}"
        )
    if not args.packings.exists():
        raise ValueError(f"{args.packings}: no such packings series file")
    from jamming.packings.series import load_series

    series = load_series(args.packings)
    record = provenance(
        args.config_hash,
        args.seed,
        source=str(args.packings),
        sss_max_delta_z=int(args.sss_max_delta_z),
        sss_max_per_delta_z=int(args.sss_max_per_delta_z),
        rank_every=int(args.rank_every),
        method=args.method,
        factorization=args.factorization,
    )
    analyze_series(
        series,
        args.output,
        record,
        args.sss_max_delta_z,
        method=args.method,
        resume=not args.no_resume,
        log=lambda line: print(line, flush=True),
        factorization=args.factorization,
        sss_max_per_delta_z=args.sss_max_per_delta_z,
        rank_every=args.rank_every,
    )
    print(f"wrote {args.output}")
    return 0
