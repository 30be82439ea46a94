"""Work-precision of the angoricity estimators on synthetic gamma ladders of known answer.

A thin wrapper of :func:`jamming.angoricity.workprecision.work_precision` (see there for
what is measured). Writes ``DIR/angoricity.csv`` and ``DIR/work_precision_angoricity.{pdf,png}``
(``--out DIR``, default results/benchmarks). ``--quick`` runs the small version (seconds)
that the workflow and CI run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from jamming.angoricity.workprecision import PER_DECADE, work_precision


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes, few replicates")
    parser.add_argument(
        "--replicates", type=int, default=None, help="ladders per size (default: 4 quick, 30 full)"
    )
    parser.add_argument(
        "--per-decade",
        type=int,
        default=PER_DECADE,
        help="ladder steps per decade (default: %(default)s)",
    )
    parser.add_argument(
        "--out", default="results/benchmarks", help="output folder (default: %(default)s)"
    )
    args = parser.parse_args(argv)
    out = Path(args.out)
    work_precision(out, quick=args.quick, replicates=args.replicates, per_decade=args.per_decade)
    print(f"wrote {out / 'angoricity.csv'} and {out / 'work_precision_angoricity.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
