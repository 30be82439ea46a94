"""Work-precision benchmark of the force-volume methods (a wrapper of
``jamming.forcevolume.workprecision``, which the workflow's work-precision rule runs too).

Writes ``DIR/forcevolume.csv`` (one row per cone x method x setting, with provenance),
the chart ``DIR/work_precision_forcevolume.pdf/png`` and, by the benchmarks' naming,
the same chart as ``DIR/forcevolume.pdf/png``.

Run ``NUMBA_NUM_THREADS=1 python benchmarks/bench_forcevolume.py --quick`` (a few
minutes) or without ``--quick`` (larger k and more settings; about half an hour).
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small grid (a few minutes)")
    parser.add_argument(
        "--repeats", type=int, default=None, help="timing repeats (default 1 quick, 3 full)"
    )
    parser.add_argument(
        "--out", type=Path, default=REPO / "results" / "benchmarks", help="output folder"
    )
    parser.add_argument(
        "--references",
        type=Path,
        default=REPO / "data" / "goodrich_packings",
        help="folder of the Goodrich reference packings",
    )
    args = parser.parse_args(argv)
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")

    from jamming.forcevolume.workprecision import CHART, work_precision
    from jamming.io import provenance

    record = provenance(None, 0, benchmark="forcevolume", quick=bool(args.quick))
    work_precision(args.out, args.references, quick=args.quick, record=record, repeats=args.repeats)
    for suffix in (".pdf", ".png"):
        shutil.copyfile(args.out / f"{CHART}{suffix}", args.out / f"forcevolume{suffix}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
