"""``jamming angoricity``: alpha(P) of one (d, N) from all its local-pressure series, and the fit."""

from __future__ import annotations

import math

from jamming import io
from jamming.angoricity import METHODS, analyze
from jamming.localpressure import load_samples
from jamming.commands import add_config_hash


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "angoricity",
        help="angoricity alpha(P) from local-pressure series, bootstrap over series, fit A and P_c",
        description=(
            "Chains angoricity differences of neighbouring ladder steps (samples pooled over"
            " the series), bootstraps whole series for the error bars, and fits"
            " alpha = A (1/P + 1/sqrt(P_c P)) + offset over [--fit-P-min, --fit-P-max]."
        ),
    )
    p.add_argument("--inputs", nargs="+", required=True,
                   help="localpressure_series files, one per series (seed) of one (d, N)")
    p.add_argument("--curve", required=True, help="angoricity_curve CSV to write")
    p.add_argument("--fit", required=True, help="angoricity_fit JSON to write")
    p.add_argument("--estimators", nargs="+", default=list(METHODS), choices=METHODS)
    p.add_argument("--main-estimator", default="logistic", choices=METHODS)
    p.add_argument("--bins", type=int, default=10, help="histogram bins (histogram method)")
    p.add_argument("--fit-P-min", type=float, default=None, help="low end of the fit range")
    p.add_argument("--fit-P-max", type=float, default=None, help="high end of the fit range")
    p.add_argument("--n-bootstrap", type=int, default=200, help="series-bootstrap replicates")
    p.add_argument("--bridge-gaps", action="store_true",
                   help="bridge a pair of steps without overlap with the variance estimator"
                        " (recorded in the outputs) instead of stopping with an error")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap draws")
    add_config_hash(p)
    p.set_defaults(func=run)


def _finite_or_none(value):
    """NaN and infinities become null, so the JSON stays strict."""
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def run(args) -> int:
    if args.main_estimator not in args.estimators:
        raise ValueError(f"--main-estimator={args.main_estimator} is not among --estimators"
                         f" {args.estimators}")
    if args.n_bootstrap < 0:
        raise ValueError(f"--n-bootstrap={args.n_bootstrap}: expected >= 0")
    series = [load_samples(path) for path in args.inputs]
    dims = {(int(s.attrs["d"]), int(s.attrs["N"]), int(s.attrs["m"])) for s in series}
    if len(dims) != 1:
        raise ValueError(f"the inputs mix systems (d, N, m) = {sorted(dims)}; expected one")
    d, n, m = dims.pop()
    frame, doc = analyze(series, args.estimators, args.main_estimator, d=d, m=m, bins=args.bins,
                         P_min=args.fit_P_min, P_max=args.fit_P_max,
                         n_bootstrap=args.n_bootstrap, seed=args.seed,
                         bridge_gaps=args.bridge_gaps)
    doc["N"] = n
    doc = _finite_or_none(doc)
    record = io.provenance(args.config_hash, args.seed, stage="angoricity",
                           inputs=[str(p) for p in args.inputs], n_bootstrap=args.n_bootstrap)
    io.write_csv(args.curve, frame, "angoricity_curve", record)
    io.write_json(args.fit, doc, "angoricity_fit", record)
    A, err = doc.get("A"), doc.get("A_err")
    result = "no fit" if A is None else (
        f"A={A:.4g}" + (f" +- {err:.2g}" if err is not None else " (no error bar)")
        + f", P_c={doc['P_c']}, A/(dm)={doc['A_over_dm']:.3g}")
    print(f"angoricity: d={d} N={n} m={m}, {len(series)} series, {doc['main_estimator']}:"
          f" {result} {doc.get('note', '')} -> {args.curve}, {args.fit}")
    return 0
