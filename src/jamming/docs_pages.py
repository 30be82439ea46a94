"""Numbers of the docs, generated from the workflow's own outputs.

Every number in the docs that comes from a run is written here from that run's files,
with the file, its commit and its date, so that no number is copied by hand and none
goes stale unseen. A page marks a generated block with two HTML comments::

    <!-- generated: NAME -->
    ...whatever the last run wrote...
    <!-- /generated -->

``NAME`` is ``summary`` (``results/tables/summary.csv``: the constants of every
(d, N), the paper's values beside them) or ``benchmark:<name>``
(``results/benchmarks/<name>.csv``, any benchmark written with
:func:`jamming.io.write_csv`). :func:`update_pages` rewrites every block whose source
exists and leaves the others as they are, reporting them (a block is never blanked).

This module formats numbers and edits Markdown; it must not compute science or read
anything but the CSV files named above.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from jamming import io

# A block's two markers each stand alone at the start of a line (an indented or quoted
# marker, as in an example, is not a block).
MARKER = re.compile(
    r"^(?P<open><!-- generated: (?P<name>[A-Za-z0-9_:.\-]+) -->\n)(?P<body>.*?)"
    r"^(?P<close><!-- /generated -->)$",
    re.DOTALL | re.MULTILINE,
)

# Columns of the results table: (header, value column, error column).
SUMMARY_COLUMNS = [
    ("B", "B", "B_err"),
    ("gamma", "gamma", "gamma_err"),
    ("C", "C", "C_err"),
    ("P_c", "P_c", "P_c_err"),
    ("A/(d m)", "A_over_dm", "A_over_dm_err"),
    ("h_f (from P_c)", "h_f", "h_f_err"),
    ("h_f (entropy match)", "h_f_entropy", "h_f_entropy_err"),
    ("delta z_c = 2 B sqrt(P_c)", "dz_c", "dz_c_err"),
]

# The paper's values (constants of the paper, not of a run; docs/science.md section 7).
PAPER_ROW = [
    "paper",
    "256-4096",
    "",
    "2.1 (d = 2), 6.0 (d = 3), 12.5, 23",
    "0.0435 (d = 3, N = 256); falls with N and d",
    "0.888 (d = 3, N = 256); ~1",
    "independent of N, falls with d",
    "~0.7 (m = 50)",
    "falls with N",
    "(not in the paper)",
    "independent of N",
]

# Columns shown per benchmark (the first name present of each alternative); a
# benchmark not listed here, or one holding none of its columns, shows all of them.
BENCHMARK_COLUMNS: dict[str, list[str | tuple[str, ...]]] = {
    "angoricity": [
        "estimator",
        "samples_per_step",
        "replicates",
        "cpu_s_median",
        "A_bias",
        "A_sd",
        "P_c_bias",
        "P_c_sd",
    ],
    "forcevolume": [
        "family",
        "case",
        "k",
        "method",
        "setting",
        "status",
        "log_V_true",
        "log_V",
        ("log_V_err", "log_stderr"),
        "abs_err_log_V",
        "z_score",
        "seconds",
    ],
    "rare_event": [
        "cone",
        "setting",
        "k",
        "m",
        "log_p",
        ("log_p_err", "log_p_stderr"),
        "truth",
        "error",
        "levels",
        "converged",
        "cpu_seconds",
    ],
    "localpressure": [
        "part",
        "N",
        "d",
        "m",
        "n_clusters",
        "seconds_median",
        "speedup_vs_brute_force",
    ],
    "rigidity": [
        "part",
        "source",
        "d",
        "N",
        "delta_z",
        ("route", "method"),
        "basis",
        "cpu_seconds",
        "peak_mb",
        "sss_residual",
        "orthonormality_error",
        "span_distance",
        "sv_rel_diff",
        "counting_ok",
        "ordering",
        "nnz_L",
        "flops",
        "cpu_exponent",
        "memory_exponent",
    ],
    "angoricity_fit": [
        "case",
        "repeats",
        "n_series",
        "coverage_A",
        "coverage_P_c",
        "coverage_points",
        "bias_A",
        "bias_A_err",
        "bias_P_c",
        "chi2_dof_mean",
        "collapse_median",
        "collapse_p90",
        "warned_fraction",
    ],
    "angoricity_evidence": [
        "d",
        "N",
        "m",
        "estimator",
        "A",
        "A_err",
        "A_over_dm",
        "P_c",
        "P_c_err",
        "fit_P_max",
        "window_z_above",
        "chi2_dof",
        "chi2_dof_spread",
        "collapse_decades",
        "collapse_median",
        "collapse_p90",
        "collapse_hidden",
    ],
    "packings": ["case", "d", "N", "metric", "value", "unit", "repeats"],
    "memory": [
        "d",
        "N",
        "seconds",
        "peak_mb",
        "bound_mb",
        "bytes_per_particle_dim",
        "bound_bytes_per_particle_dim",
        "bound_below_peak",
    ],
    "packings_vs_jaxmd": ["case", "d", "N", "metric", "value", "unit", "repeats"],
}


@dataclass
class Source:
    """One output file read for the docs: its path as the docs show it, kind and table."""

    shown: str
    kind: str
    record: dict
    table: object  # pandas DataFrame

    def stamp(self) -> str:
        """One line: which file, which commit, when."""
        commit = str(self.record.get("git_commit", "unknown"))
        sha, dirty = commit.removesuffix("-dirty"), commit.endswith("-dirty")
        sha = sha[:7] + (" with local changes" if dirty else "")
        created = str(self.record.get("created_utc", "unknown date"))
        created = created.replace("T", " ").removesuffix("+00:00")
        return f"_Generated by `jamming docs` from `{self.shown}` (commit {sha}, {created} UTC)._"


@dataclass
class Report:
    """What an update did: pages written, blocks replaced, blocks left as they were."""

    written: list[str] = field(default_factory=list)
    replaced: list[str] = field(default_factory=list)
    left: list[str] = field(default_factory=list)


# --- numbers -----------------------------------------------------------------------


def _finite(x) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


def format_number(x, digits: int = 3) -> str:
    """A number to ``digits`` significant digits; '' for NaN or a missing value."""
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    if not _finite(x):
        return "" if x is None or (isinstance(x, float) and math.isnan(x)) else str(x)
    x = float(x)
    if x == int(x) and abs(x) < 1e6:
        return str(int(x))
    return f"{x:.{digits}g}"


def format_value(value, err) -> str:
    """``value ± err`` with the error to 2 significant digits and the value to match.

    Without a finite positive error the value gets 3 significant digits and no error.
    Very small or very large numbers share one power of ten: ``(1.04 ± 0.17)e-3``.
    """
    if not _finite(value):
        return "–"
    value = float(value)
    if not _finite(err) or float(err) <= 0:
        return f"{value:.3g}"
    err = float(f"{float(err):.2g}")
    exponent = math.floor(math.log10(err))
    scale = 0
    if exponent < -4 or exponent > 4:
        scale = math.floor(math.log10(max(abs(value), err)))
    value_s, err_s, exponent = value / 10**scale, err / 10**scale, exponent - scale
    decimals = max(1 - exponent, 0)
    step = 10.0 ** (1 - exponent)
    value_s, err_s = round(value_s * step) / step, round(err_s * step) / step
    text = f"{value_s:.{decimals}f} ± {err_s:.{decimals}f}"
    return f"({text})e{scale}" if scale else text


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table; '|' inside a cell is escaped."""

    def line(cells):
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    return "\n".join([line(header), line(["---"] * len(header)), *map(line, rows)])


# --- sources -----------------------------------------------------------------------


def csv_kind(path: Path) -> str | None:
    """The ``# jamming_kind:`` of a CSV, or None when it has none."""
    with path.open() as fh:
        for line in fh:
            if not line.startswith("#"):
                return None
            key, _, value = line[1:].strip().partition(":")
            if key.strip() == "jamming_kind":
                return value.strip()
    return None


def read_source(results: Path, relative: str) -> Source | None:
    """Read ``results/<relative>`` through :func:`jamming.io.read_csv`; None if absent.

    A CSV without a ``jamming_kind`` line carries no provenance: it is not used.
    """
    path = Path(results) / relative
    if not path.is_file():
        return None
    kind = csv_kind(path)
    if kind is None:
        return None
    got = io.read_csv(path, kind)
    table, record = got if isinstance(got, tuple) else (got.table, got.attrs)
    record = dict(record.get("provenance", record))
    return Source(f"results/{relative}", kind, record, table)


def source_of(name: str) -> str:
    """The file (relative to the results folder) a block name is generated from."""
    if name == "summary":
        return "tables/summary.csv"
    if name.startswith("benchmark:") and name.removeprefix("benchmark:"):
        return f"benchmarks/{name.removeprefix('benchmark:')}.csv"
    raise ValueError(f"unknown generated block {name!r} (known: summary, benchmark:<name>)")


# --- tables ------------------------------------------------------------------------


def summary_block(source: Source) -> str:
    """The results table (one row per (d, N), the paper's row last) and B pooled per d."""
    frame = source.table.sort_values(["d", "N"])
    rows = []
    for _, row in frame.iterrows():
        cells = [
            format_number(row["d"]),
            format_number(row["N"]),
            format_number(row.get("n_series")),
        ]
        for _, value, err in SUMMARY_COLUMNS:
            error = row.get(err)
            if err == "A_over_dm_err" and err not in row and _finite(row.get("A")):
                # A/(d m) is A over a constant of the system: its error scales with A's
                error = row.get("A_err") * row["A_over_dm"] / row["A"]
            cells.append(format_value(row.get(value), error))
        rows.append(cells)
    rows.append(PAPER_ROW)
    header = ["d", "N", "series"] + [h for h, _, _ in SUMMARY_COLUMNS]
    text = [markdown_table(header, rows), ""]
    if "B_d" in frame:
        pooled = frame.drop_duplicates("d")
        parts = [
            f"{format_value(r['B_d'], r.get('B_d_err'))} (d = {format_number(r['d'])})"
            for _, r in pooled.iterrows()
        ]
        text += [
            "B pooled over N: " + ", ".join(parts) + " (paper: 2.1, 6.0, 12.5, 23 for "
            "d = 2..5). Errors: bootstrap standard deviations over whole series.",
            "",
        ]
    return "\n".join(text + [source.stamp()])


def benchmark_block(name: str, source: Source) -> str:
    """A benchmark CSV as a table of its main columns, numbers to 3 significant digits."""
    table = source.table
    columns = []
    for want in BENCHMARK_COLUMNS.get(name, []):
        options = want if isinstance(want, tuple) else (want,)
        columns += [c for c in options if c in table.columns][:1]
    columns = columns or list(table.columns)
    rows = [[format_number(v) for v in row] for row in table[columns].itertuples(index=False)]
    settings = {k: v for k, v in source.record.items() if k in ("quick", "machine")}
    note = ", ".join(f"{k}: {v}" for k, v in settings.items())
    lines = [markdown_table(columns, rows), ""]
    if note:
        lines += [f"Run settings: {note}.", ""]
    return "\n".join(lines + [source.stamp()])


def render(name: str, results: Path) -> tuple[str | None, str]:
    """The new body of block ``name`` (None when its source is absent) and that source."""
    relative = source_of(name)
    source = read_source(results, relative)
    if source is None:
        return None, f"results/{relative}"
    if name == "summary":
        return summary_block(source), source.shown
    return benchmark_block(name.removeprefix("benchmark:"), source), source.shown


# --- pages -------------------------------------------------------------------------


def replace_blocks(text: str, results: Path, report: Report, page: str = "") -> str:
    """Rewrite every generated block of ``text`` whose source exists; keep the others."""

    def one(match: re.Match) -> str:
        name = match["name"]
        body, shown = render(name, results)
        if body is None:
            report.left.append(f"{page}: {name} ({shown} not found)")
            return match.group(0)
        report.replaced.append(f"{page}: {name}")
        return match["open"] + body + "\n" + match["close"]

    return MARKER.sub(one, text)


def pages(docs: Path, readme: Path) -> list[Path]:
    """The pages that may hold generated blocks: the README, docs/*.md, docs/stages/*.md."""
    docs = Path(docs)
    found = [Path(readme)] + sorted(docs.glob("*.md")) + sorted(docs.glob("stages/*.md"))
    return [p for p in found if p.is_file()]


RESULTS_PAGE = """# Results of the default scene

The constants of every (d, N) of the last run of the default scene (`make docs`), next to
the paper's values. How each is fitted: [science.md](science.md) section 6 and
[stages/scaling.md](stages/scaling.md).

<!-- generated: summary -->
(not generated yet: run `make docs`)
<!-- /generated -->
"""


def update_pages(results: Path, docs: Path, readme: Path) -> Report:
    """Regenerate the blocks of every page from ``results``; write only changed pages.

    ``docs/results.md`` is created from :data:`RESULTS_PAGE` when it does not exist.
    """
    report = Report()
    results_page = Path(docs) / "results.md"
    if not results_page.exists():
        results_page.parent.mkdir(parents=True, exist_ok=True)
        results_page.write_text(RESULTS_PAGE)
    for page in pages(docs, readme):
        text = page.read_text()
        new = replace_blocks(text, Path(results), report, page.as_posix())
        if new != text:
            page.write_text(new)
            report.written.append(page.as_posix())
    return report
