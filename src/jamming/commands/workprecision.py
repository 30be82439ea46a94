"""`jamming work-precision <stage>`: the work-precision chart of one stage's estimators.

Calls ``jamming.<stage>.workprecision.work_precision``, which runs the stage's estimators
on systems with known answers (``jamming.testsystems``; for the force volume also the
reference packings) and writes ``<stage>.csv`` and ``work_precision_<stage>.{pdf,png}``
into ``--out``; ``--figures`` moves the two charts into another folder (the workflow
keeps tables in results/benchmarks and charts in results/figures). No science here.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from jamming.commands import add_config_hash

STAGES = ("forcevolume", "angoricity")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "work-precision",
        help="work-precision table and chart of a stage's estimators -> <out>/<stage>.csv",
        description=(
            "Error against cost of the estimators of one stage on systems with known answers;"
            " writes <out>/<stage>.csv and work_precision_<stage>.pdf/.png."
        ),
    )
    p.add_argument("stage", choices=STAGES, help="the stage whose estimators are compared")
    p.add_argument(
        "--out", type=Path, default=Path("results/benchmarks"), help="folder of the table"
    )
    p.add_argument(
        "--figures",
        type=Path,
        default=None,
        help="folder of the two charts (default: the --out folder)",
    )
    p.add_argument(
        "--quick", action="store_true", help="the small grid (minutes) instead of the full one"
    )
    p.add_argument(
        "--references",
        type=Path,
        default=Path("data/goodrich_packings"),
        help="folder of the reference packings (forcevolume only)",
    )
    add_config_hash(p)
    p.set_defaults(func=run, output_dirs=("out", "figures"))


def run(args) -> int:
    from jamming.io import provenance

    record = provenance(
        args.config_hash, stage=args.stage, benchmark="work_precision", quick=str(args.quick)
    )
    args.out.mkdir(parents=True, exist_ok=True)
    if args.stage == "forcevolume":
        if not args.references.is_dir():
            raise ValueError(
                f"--references {args.references}: no such folder of reference packings"
            )
        from jamming.forcevolume.workprecision import work_precision

        work_precision(args.out, args.references, args.quick, record)
    else:
        from jamming.angoricity.workprecision import work_precision

        work_precision(args.out, args.quick, record)
    written = [args.out / f"{args.stage}.csv"]
    charts = [args.out / f"work_precision_{args.stage}.{fmt}" for fmt in ("pdf", "png")]
    if args.figures is not None and args.figures.resolve() != args.out.resolve():
        args.figures.mkdir(parents=True, exist_ok=True)
        moved = []
        for chart in charts:
            target = args.figures / chart.name
            shutil.move(chart, target)
            moved.append(target)
        charts = moved
    for path in written + charts:
        print(path)
    return 0
