"""`jamming figure <name>`: draw one figure from results files (jamming.figures.<name>).

One command for every figure: the figure's inputs are options (``--summary``,
``--forcevolume``, ...), and each figure module names the ones it needs in ``INPUTS``
and ``SETTINGS``; a missing one, or one the figure does not take, is refused. No science
here.
"""

from __future__ import annotations

import importlib

from jamming.commands import add_config_hash
from jamming.config import default

#: Input files, by option: (nargs, help).
FILE_OPTIONS = {
    "packing": (None, "packing series of config figure1 (fig1_method)"),
    "rigidity": ("+", "rigidity series files (delta_z_collapse)"),
    "forcevolume": ("+", "force-volume series files (fig2_force_volume)"),
    "angoricity": (
        "+",
        "angoricity curves; the _fit.json beside each is read too (fig3_angoricity)",
    ),
    "summary": (None, "summary.csv of the scaling stage"),
    "fits": (None, "summary_fits.json of the scaling stage (delta_z_collapse)"),
    "entropy": (None, "entropy_comparison.csv of the scaling stage (entropy_comparison)"),
}


def register(subparsers) -> None:
    from jamming.figures import FIGURES

    p = subparsers.add_parser(
        "figure",
        help="draw one figure from results files",
        description="Draw results/figures/<name>.<fmt> from the files given as options.",
    )
    p.add_argument("name", choices=FIGURES, help="the figure (its output file's name)")
    for option, (nargs, text) in FILE_OPTIONS.items():
        p.add_argument(f"--{option}", nargs=nargs, default=None, help=text)
    p.add_argument("--d", type=int, default=None, help="d of the main system (fig2_force_volume)")
    p.add_argument("--N", type=int, default=None, help="N of the main system (fig2_force_volume)")
    p.add_argument(
        "--estimator",
        default=None,
        help="angoricity estimator (fig3_angoricity; default: config angoricity.main_estimator)",
    )
    p.add_argument("--out", required=True, help="output stem; writes <stem>.pdf and/or <stem>.png")
    p.add_argument(
        "--formats",
        nargs="+",
        default=default("figures.formats"),
        choices=["pdf", "png"],
        help="config figures.formats",
    )
    add_config_hash(p)
    p.set_defaults(func=run, outputs=("out",))


def _arguments(args, module) -> dict:
    """The options the figure takes, refusing missing and foreign ones."""
    from jamming.cli import UsageError

    takes = (*module.INPUTS, *module.SETTINGS)
    if "estimator" in module.SETTINGS and args.estimator is None:
        args.estimator = default("angoricity.main_estimator")
    missing = [f"--{k}" for k in takes if getattr(args, k) is None]
    if missing:
        raise UsageError(f"figure {args.name} needs {' '.join(missing)}")
    foreign = [
        f"--{k}" for k in (*FILE_OPTIONS, "d", "N", "estimator")
        if k not in takes and getattr(args, k) is not None
    ]  # fmt: skip
    if foreign:
        raise UsageError(
            f"figure {args.name} takes no {' '.join(foreign)} (it reads {', '.join(takes)})"
        )
    return {k: getattr(args, k) for k in takes}


def run(args) -> int:
    from jamming.figures import style
    from jamming.io import provenance

    module = importlib.import_module(f"jamming.figures.{args.name}")
    inputs = _arguments(args, module)
    style.PROVENANCE = provenance(args.config_hash, figure=args.name)
    out = module.make(**inputs, out_stem=args.out, formats=args.formats)
    paths = out[0] if isinstance(out, tuple) else out
    for path in paths:
        print(path)
    return 0
