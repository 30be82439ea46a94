"""Where a scene's angoricity data depart from the model, and why: one table of evidence.

For every (d, N) of a results folder, :func:`evidence` runs the stage
(:func:`jamming.angoricity.analyze`, the schema's settings) on

- the scene's local-pressure series (``results/localpressure``, the scene's m), and
- the same packings (``results/packings``) with clusters of ``m_alt`` neighbours (the
  paper's m = 50; the same cluster count and draws), computed here and not kept,

and writes one row per (d, N, m, estimator) of ``angoricity_evidence.csv``: A, A/(d m),
P_c with their errors, the fit range found from the data and the window z above it,
chi^2/dof with its spread, the collapse numbers over P <= ``angoricity.collapse_P_max``
(decades, median and 90th-percentile deviation, hidden points), and the two branches (A
of the 1/P decades, P_c of the crossover decades, with their p-values against the whole
fit). Side by side: m against m_alt on the same packings, and the histogram estimator
(the paper's) against the binless ones. ``benchmarks/bench_angoricity.py --evidence``
calls it; docs/stages/angoricity.md shows the table.

This module must not be imported by the stage itself: it is a benchmark.
"""

from __future__ import annotations

import time
from pathlib import Path

import pandas as pd

from jamming import io
from jamming.angoricity.analysis import analyze

__all__ = ["evidence", "evidence_rows"]


def _get(doc, *keys):
    for key in keys:
        if not isinstance(doc, dict):
            return None
        doc = doc.get(key)
    return doc


def evidence_rows(series: list, d: int, N: int) -> list[dict]:
    """The rows of one system and one m: every estimator's fit, range, collapse, branches."""
    t0 = time.process_time()
    _, doc = analyze(series)
    cpu = time.process_time() - t0
    rows = []
    for name, fit in doc["estimators"].items():
        rows.append(
            {
                "d": d,
                "N": N,
                "m": doc["m"],
                "estimator": name,
                "n_series": doc["n_series"],
                "A": fit.get("A"),
                "A_err": fit.get("A_err"),
                "A_over_dm": fit.get("A_over_dm"),
                "A_over_dm_err": fit.get("A_over_dm_err"),
                "P_c": fit.get("P_c"),
                "P_c_err": fit.get("P_c_err"),
                "fit_P_min": fit.get("fit_P_min"),
                "fit_P_max": fit.get("fit_P_max"),
                "window_z_above": _get(fit, "fit_range", "window_z_above"),
                "chi2_dof": fit.get("chi2_dof"),
                "chi2_dof_spread": fit.get("chi2_dof_spread"),
                "collapse_decades": _get(fit, "collapse", "decades"),
                "collapse_median": _get(fit, "collapse", "median_deviation"),
                "collapse_p90": _get(fit, "collapse", "p90_deviation"),
                "collapse_hidden": _get(fit, "collapse", "hidden"),
                "low_A": _get(fit, "branches", "low", "A"),
                "low_A_err": _get(fit, "branches", "low", "A_err"),
                "low_p": _get(fit, "branches", "low", "difference_p"),
                "crossover_P_c": _get(fit, "branches", "crossover", "P_c"),
                "crossover_P_c_err": _get(fit, "branches", "crossover", "P_c_err"),
                "crossover_p": _get(fit, "branches", "crossover", "log_ratio_p"),
                "n_warnings": len(fit.get("warnings", [])),
                "cpu_s": cpu,
            }
        )
    return rows


def evidence(results: str | Path, out: str | Path, m_alt: int = 50) -> Path:
    """Run the stage on every system of ``results`` at its m and at ``m_alt``; write the table."""
    from jamming.localpressure import load_samples, sample_packings_series

    results, out = Path(results), Path(out)
    rows = []
    systems = sorted(results.glob("localpressure/d*/N*"))
    if not systems:
        raise ValueError(f"{results}: no localpressure/d*/N* folders (run the scene first)")
    for folder in systems:
        files = sorted(folder.glob("seed*.h5"))
        series = [load_samples(f) for f in files]
        d, N = int(series[0].attrs["d"]), int(series[0].attrs["N"])
        rows += evidence_rows(series, d, N)
        if int(series[0].attrs["m"]) == m_alt or m_alt > N - 1:
            continue
        packings = [results / "packings" / f"d{d}" / f"N{N}" / f.name for f in files]
        if not all(p.exists() for p in packings):
            continue
        alt = [
            sample_packings_series(p, m_alt, int(s.attrs["n_clusters"]), int(s.attrs["seed"]))
            for p, s in zip(packings, series)
        ]
        rows += evidence_rows(alt, d, N)
    return io.write_csv(
        out / "angoricity_evidence.csv",
        pd.DataFrame(rows),
        "benchmark",
        io.provenance(None, 0, benchmark="angoricity_evidence", results=str(results), m_alt=m_alt),
    )
