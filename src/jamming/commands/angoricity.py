"""``jamming angoricity``: alpha(P) of one (d, N) from all its local-pressure series, and the fit."""

from __future__ import annotations

import argparse
import sys

from jamming import io
from jamming.angoricity import (
    METHODS,
    AngoricitySettings,
    analyze,
    system_of,
    write_curve,
    write_fit,
)
from jamming.commands import add_config_hash
from jamming.config import default
from jamming.localpressure import load_samples

# Settings of the fit, its range and its checks: one option each, named as in the schema.
FIT_OPTIONS = (
    ("fit_min_decades", "shortest fit range, decades of P"),
    ("residual_window_decades", "window of residuals that tests the model, decades of P"),
    ("residual_z_max", "a window of residuals beyond this many SDs leaves the model"),
    ("noise_smoothing_decades", "window, decades of P, smoothing the bootstrap's SDs"),
    ("low_branch_x_max", "A of the 1/P branch from P/P_c below this"),
    ("crossover_x_min", "low end of the crossover decades (P/P_c)"),
    ("crossover_x_max", "high end of the crossover decades (P/P_c)"),
    ("collapse_P_max", "collapse diagnostics over P up to this"),
    ("collapse_min_decades", "check: the collapse spans this many decades"),
    ("collapse_median_max", "check: median deviation at most this"),
    ("collapse_p90_max", "check: 90th-percentile deviation at most this"),
)


def add_fit_options(p, help_format: str = "{} (default: %(default)s)") -> None:
    """One float option per :data:`FIT_OPTIONS` setting (``--residual-z-max``, ...), its
    default the schema's; ``help_format`` makes the help from the setting's text."""
    for key, text in FIT_OPTIONS:
        p.add_argument(
            "--" + key.replace("_", "-"),
            dest=key,
            type=float,
            default=default(f"angoricity.{key}"),
            help=help_format.format(text),
        )


def fit_option_values(args) -> dict:
    """The :data:`FIT_OPTIONS` settings parsed by :func:`add_fit_options`, by name."""
    return {key: getattr(args, key) for key, _ in FIT_OPTIONS}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "angoricity",
        help="angoricity alpha(P) from local-pressure series, bootstrap over series, fit A and P_c",
        description=(
            "Chains angoricity differences of neighbouring ladder steps (samples pooled over"
            " the series), bootstraps whole series for the error bars, and fits"
            " alpha = A (1/P + 1/sqrt(P_c P)) + offset (GLS on the differences) from"
            " --fit-P-min up to where the residuals leave the model (at most --fit-P-max);"
            " every replicate re-finds the range and refits A, P_c and the offset there,"
            " and each series is left out once (jackknife). Defaults are the scene"
            " schema's (angoricity.*)."
        ),
    )
    p.add_argument(
        "--inputs",
        nargs="+",
        required=True,
        help="localpressure_series files, one per series (seed) of one (d, N)",
    )
    p.add_argument("--curve", required=True, help="angoricity_curve CSV to write")
    p.add_argument("--fit", required=True, help="angoricity_fit JSON to write")
    p.add_argument(
        "--estimators",
        nargs="+",
        default=default("angoricity.estimators"),
        choices=METHODS,
        help="estimators to run (default: %(default)s)",
    )
    p.add_argument(
        "--main-estimator",
        default=default("angoricity.main_estimator"),
        choices=METHODS,
        help="estimator copied to the fit's top level (default: %(default)s)",
    )
    p.add_argument(
        "--bins",
        type=int,
        default=default("angoricity.histogram_bins"),
        help="histogram bins (histogram method; default: %(default)s)",
    )
    p.add_argument(
        "--fit-P-min",
        type=float,
        default=default("angoricity.fit_P_min"),
        help="low end of the fit range (default: %(default)s = the lowest pressure)",
    )
    p.add_argument(
        "--fit-P-max",
        type=float,
        default=default("angoricity.fit_P_max"),
        help="cap of the fit range; its top is found from the data below it"
        " (default: %(default)s = the top of the ladder)",
    )
    add_fit_options(p)
    p.add_argument(
        "--n-bootstrap",
        type=int,
        default=default("angoricity.n_bootstrap"),
        help="series-bootstrap replicates (default: %(default)s)",
    )
    p.add_argument(
        "--bridge-gaps",
        action=argparse.BooleanOptionalAction,
        default=default("angoricity.bridge_gaps"),
        help="bridge a pair of steps without overlap with the variance estimator"
        " (recorded in the outputs) instead of stopping with an error",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap draws")
    add_config_hash(p)
    p.set_defaults(func=run, outputs=("curve", "fit"), memory="angoricity")


def run(args) -> int:
    if args.main_estimator not in args.estimators:
        raise ValueError(
            f"--main-estimator={args.main_estimator} is not among --estimators {args.estimators}"
        )
    if args.n_bootstrap < 0:
        raise ValueError(f"--n-bootstrap={args.n_bootstrap}: expected >= 0")
    settings = AngoricitySettings(
        estimators=tuple(args.estimators),
        main_estimator=args.main_estimator,
        histogram_bins=args.bins,
        fit_P_min=args.fit_P_min,
        fit_P_max=args.fit_P_max,
        n_bootstrap=args.n_bootstrap,
        bridge_gaps=args.bridge_gaps,
        **fit_option_values(args),
    )
    series = [load_samples(path) for path in args.inputs]
    system_of(series)  # distinct series of one system, before any work
    frame, doc = analyze(series, settings, seed=args.seed)
    record = io.provenance(
        args.config_hash,
        args.seed,
        stage="angoricity",
        inputs=[str(p) for p in args.inputs],
        n_bootstrap=args.n_bootstrap,
    )
    write_curve(args.curve, frame, doc, record)
    write_fit(args.fit, doc, record)
    A, err = doc.get("A"), doc.get("A_err")
    result = (
        "no fit"
        if A is None
        else (
            f"A={A:.4g}"
            + (f" +- {err:.2g}" if err is not None else " (no error bar)")
            + f", P_c={doc['P_c']}, A/(dm)={doc['A_over_dm']:.3g}"
        )
    )
    print(
        f"angoricity: d={doc['d']} N={doc['N']} m={doc['m']}, {len(series)} series,"
        f" {doc['main_estimator']}: {result}, fit range [{doc.get('fit_P_min')},"
        f" {doc.get('fit_P_max')}] -> {args.curve}, {args.fit}"
    )
    for name, fit in doc["estimators"].items():
        for text in fit.get("warnings", []):
            print(f"warning: angoricity d={doc['d']} N={doc['N']} {name}: {text}", file=sys.stderr)
    return 0
