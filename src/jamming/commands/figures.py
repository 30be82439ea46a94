"""`jamming figure <name>`: draw one figure from results files (jamming.figures.*).

No science here: each subcommand parses its inputs and calls the module's ``make``.
"""

from __future__ import annotations

import importlib

from jamming.commands import add_config_hash


def _common(p):
    p.add_argument("--out", required=True, help="output stem; writes <stem>.pdf and/or <stem>.png")
    p.add_argument("--formats", nargs="+", default=["pdf", "png"], choices=["pdf", "png"])
    add_config_hash(p)


def register(subparsers) -> None:
    top = subparsers.add_parser("figure", help="draw one figure from results files")
    sub = top.add_subparsers(dest="figure", metavar="NAME", required=True)

    p = sub.add_parser("fig1", help="Figure 1: the method on the tiny 2D series (Delta Z = 1)")
    p.add_argument("--packing", required=True, help="packing series of config figure1")
    _common(p)
    p.set_defaults(func=lambda a: _make(a, "fig1", a.packing, a.out, a.formats))

    p = sub.add_parser("fig2", help="Figure 2: V_f against Delta Z for the main system")
    p.add_argument("--forcevolume", nargs="+", required=True)
    p.add_argument("--summary", required=True)
    p.add_argument("--d", type=int, required=True)
    p.add_argument("--N", type=int, required=True)
    _common(p)
    p.set_defaults(func=lambda a: _make(a, "fig2", a.forcevolume, a.summary, a.d, a.N, a.out, a.formats))

    p = sub.add_parser("fig3", help="Figure 3: scaled angoricity for every (d, N)")
    p.add_argument("--angoricity", nargs="+", required=True, help="angoricity curves (.../N*.csv)")
    p.add_argument("--summary", required=True)
    p.add_argument("--estimator", default="logistic")
    _common(p)
    p.set_defaults(func=lambda a: _make(a, "fig3", a.angoricity, a.summary, a.estimator, a.out, a.formats))

    p = sub.add_parser("fig4", help="Figure 4: delta z_c and h_f against N")
    p.add_argument("--summary", required=True)
    _common(p)
    p.set_defaults(func=lambda a: _make(a, "fig4", a.summary, a.out, a.formats))

    p = sub.add_parser("delta_z_collapse", help="Delta Z / N against sqrt(P), giving B(d)")
    p.add_argument("--rigidity", nargs="+", required=True)
    p.add_argument("--summary", required=True)
    p.add_argument("--fits", required=True, help="summary_fits JSON of the scaling stage")
    _common(p)
    p.set_defaults(func=lambda a: _make(a, "delta_z_collapse", a.rigidity, a.summary, a.fits, a.out, a.formats))

    p = sub.add_parser("entropy_comparison", help="entropy from V_f against entropy from angoricity")
    p.add_argument("--entropy", required=True, help="entropy_comparison CSV of the scaling stage")
    p.add_argument("--summary", required=True)
    _common(p)
    p.set_defaults(func=lambda a: _make(a, "entropy_comparison", a.entropy, a.summary, a.out, a.formats))


def _make(args, name, *inputs) -> int:
    from jamming.figures import FIGURES, style
    from jamming.io import provenance

    style.PROVENANCE = provenance(args.config_hash, figure=name)

    module = importlib.import_module(f"jamming.figures.{FIGURES[name]}")
    out = module.make(*inputs)
    paths = out[0] if isinstance(out, tuple) else out
    for path in paths:
        print(path)
    return 0
