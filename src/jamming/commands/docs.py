"""``jamming docs``: regenerate the numbers of the README and docs/ from results/.

Rewrites every ``<!-- generated: NAME -->`` block of README.md, docs/*.md and
docs/stages/*.md from the output it names (see :mod:`jamming.docs_pages`), and prints
which blocks it replaced and which it left as they were because their source file does
not exist. Argument checks only; the formatting is in ``jamming.docs_pages``.
"""

from __future__ import annotations

from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "docs",
        help="regenerate the generated blocks of README.md and docs/ from results/",
        description=(
            "Replace each '<!-- generated: NAME -->' block by a table made from the named"
            " output (summary: results/tables/summary.csv; benchmark:<name>:"
            " results/benchmarks/<name>.csv), with its file, commit and date. Blocks whose"
            " source is missing are left as they are and listed."
        ),
    )
    p.add_argument("--results", type=Path, default=Path("results"), help="results folder")
    p.add_argument("--docs", type=Path, default=Path("docs"), help="docs folder")
    p.add_argument("--readme", type=Path, default=Path("README.md"), help="the README")
    p.set_defaults(func=run)


def run(args) -> int:
    from jamming.docs_pages import update_pages

    if not args.results.is_dir():
        raise ValueError(f"--results {args.results}: no such folder")
    if not args.docs.is_dir():
        raise ValueError(f"--docs {args.docs}: no such folder")
    if not args.readme.is_file():
        raise ValueError(f"--readme {args.readme}: no such file")
    report = update_pages(args.results, args.docs, args.readme)
    for line in report.replaced:
        print(f"generated: {line}")
    for line in report.left:
        print(f"left as it was: {line}")
    print(f"{len(report.written)} page(s) written: {', '.join(report.written) or 'none'}")
    return 0
