"""Benchmarks of the angoricity stage on synthetic ladders of known answer.

Default: the estimators' work-precision on gamma ladders, a thin wrapper of
:func:`jamming.angoricity.workprecision.work_precision` (see there for what is
measured); writes ``DIR/angoricity.csv`` and ``DIR/work_precision_angoricity.{pdf,png}``.
``--quick`` runs the small version (seconds) that the workflow and CI run.

``--fit``: how honest the fit is, :func:`jamming.angoricity.fitcheck.fit_check` (repeats of
the whole stage on scene-like ladders over nine decades: coverage of the error bars,
bias, chi^2, collapse, warnings, and a density of states the model does not describe);
writes ``DIR/angoricity_fit.csv`` and ``DIR/angoricity_fit.{pdf,png}`` (minutes).

``--evidence RESULTS``: where a scene's data depart from the model,
:func:`jamming.angoricity.evidence.evidence` (the stage on every system of the RESULTS
folder at the scene's m and at m = 50 on the same packings, every estimator); writes
``DIR/angoricity_evidence.csv`` (minutes).

``--out DIR``, default results/benchmarks.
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
        "--fit", action="store_true", help="the fit's honesty on scene-like ladders instead"
    )
    parser.add_argument(
        "--repeats", type=int, default=40, help="--fit: repeats of the model case (default: 40)"
    )
    parser.add_argument(
        "--evidence",
        metavar="RESULTS",
        default=None,
        help="the data against the model: the stage on a scene's results, m and m = 50",
    )
    parser.add_argument(
        "--out", default="results/benchmarks", help="output folder (default: %(default)s)"
    )
    args = parser.parse_args(argv)
    out = Path(args.out)
    if args.evidence:
        from jamming.angoricity.evidence import evidence

        print(f"wrote {evidence(args.evidence, out)}")
        return 0
    if args.fit:
        from jamming.angoricity.fitcheck import fit_check

        path = fit_check(out, repeats=args.repeats, crossover_repeats=max(3, args.repeats // 4))
        print(f"wrote {path} and {out / 'angoricity_fit.png'}")
        return 0
    work_precision(out, quick=args.quick, replicates=args.replicates, per_decade=args.per_decade)
    print(f"wrote {out / 'angoricity.csv'} and {out / 'work_precision_angoricity.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
