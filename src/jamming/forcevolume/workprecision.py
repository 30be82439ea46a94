"""Work-precision benchmark of the force-volume methods: the table and chart the workflow draws.

For each method (exact, plain Monte Carlo at several sample sizes, the rare-event
estimator at several population sizes) and each cone, the error of ln V (= relative
error of V) against the wall time on one core, as Delta Z = k - 1 grows, and where each
method stops working (refused, no hits, not converged).

Cones (``jamming.testsystems.cones``):

- closed form, non-simplicial and pinched like real packings: ``polygons``, j rotated
  copies of a cone over a regular 8-gon of half-angle 0.15 (k = 3 j, m = 8 j facets,
  P = p^j);
- closed form, simplicial: ``equicorr``, k rows with pairwise correlation 1/2
  (P = 1/(k+1)), and ``weyl``, the Weyl chamber A_(k) (P = 1/(k+1)!, a thin anisotropic
  cone);
- real packings: the Goodrich jammed packings of the reference folder (d = 2, N = 64 and
  d = 3, N = 128 at p = 1e-4, Delta Z = 2..8; full mode adds d = 2 at p = 0.1,
  Delta Z = 46), reference = the exact method where it runs.

Every random stream has a fixed seed, so two runs give the same errors (the times and,
near a time budget, the refusals are the machine's). This module only runs the methods
and draws; the estimators are those of the package.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np

TABLE = "forcevolume.csv"
CHART = "work_precision_forcevolume"


def work_precision(
    out_dir: Path,
    references: Path,
    quick: bool = True,
    record: Mapping[str, str] | None = None,
    *,
    repeats: int | None = None,
):
    """Run the benchmark; write ``out_dir/forcevolume.csv`` and the chart
    ``out_dir/work_precision_forcevolume.{pdf,png}``; return the table.

    ``references``: the folder of the Goodrich reference packings. ``quick``: the small
    grid (a few minutes) instead of the full one (about half an hour). ``record``: the
    table's provenance (default: ``jamming.io.provenance`` of this benchmark).
    ``repeats``: timing repeats (default 1 quick, 3 full; times are medians, the error is
    that of the first run).
    """
    import pandas as pd

    from jamming.io import provenance, write_csv

    out_dir, references = Path(out_dir), Path(references)
    if not references.is_dir():
        raise ValueError(f"{references}: no such folder of reference packings")
    repeats = repeats or (1 if quick else 3)
    rows_out = []
    for family, label, rows, log_true in _cases(quick, references):
        k = rows.shape[1]
        results = {}
        for method, setting_label, setting in _settings(quick):
            status, log_v, log_se, sec, note = _run_one(rows, method, setting, repeats, seed=7)
            results[(method, setting_label)] = (status, log_v, log_se, sec, note)
            print(
                f"{family:9s} {label:22s} k={k:3d} {method:10s} {setting_label:8s} {status:13s} "
                f"log V={log_v:10.4f} +- {log_se:8.2g}  {sec:8.3f} s  {note[:60]}",
                flush=True,
            )
        exact = results[("exact", "default")]
        if log_true is None:  # real packing: the exact method is the reference where it ran
            log_true = exact[1] if exact[0] == "ok" else math.nan
            ref = "exact" if exact[0] == "ok" else "none"
        else:
            ref = "closed_form"
        exact_sec = exact[3] if exact[0] == "ok" else math.nan
        for (method, setting_label), (status, log_v, log_se, sec, note) in results.items():
            err = (
                abs(log_v - log_true) if np.isfinite(log_v) and np.isfinite(log_true) else math.nan
            )
            rows_out.append(
                {
                    "family": family,
                    "case": label,
                    "k": k,
                    "delta_z": k - 1,
                    "method": method,
                    "setting": setting_label,
                    "status": status,
                    "log_V_true": log_true,
                    "reference": ref,
                    "log_V": log_v,
                    "log_V_err": log_se,
                    "abs_err_log_V": err,
                    "z_score": err / log_se
                    if log_se and np.isfinite(err) and log_se > 0
                    else math.nan,
                    "seconds": sec,
                    "seconds_over_exact": sec / exact_sec if np.isfinite(exact_sec) else math.nan,
                    "repeats": repeats,
                    "note": note,
                }
            )
    frame = pd.DataFrame(rows_out)
    if record is None:
        record = provenance(None, 0, benchmark="forcevolume", quick=bool(quick))
    table = write_csv(out_dir / TABLE, frame, "benchmark", record)
    print(f"wrote {table}")
    _plot(frame, out_dir / CHART)
    return frame


# ------------------------------------------------------------------------- cases


def _rotated(rows, seed):
    from scipy.stats import ortho_group

    k = rows.shape[1]
    return rows @ ortho_group.rvs(k, random_state=seed) if k > 1 else rows


def _goodrich_basis(references: Path, name: str, i: int):
    """The SSS basis of one Goodrich packing, from the rigidity stage."""
    from jamming.io import load_goodrich
    from jamming.rigidity import analyze

    packing = load_goodrich(references / name, i)
    return analyze(packing.positions, packing.diameters, packing.box_length).sss


def _cases(quick: bool, references: Path):
    from jamming.forcevolume import log_sphere_area
    from jamming.testsystems import direct_sum, equicorrelated, polygon_cone, weyl_a_sum_zero

    out = []
    for j in [1, 2] if quick else [1, 2, 3, 4]:
        normals, lp = polygon_cone(8, 0.15)
        rows = _rotated(direct_sum(*[normals] * j), 100 + j)
        out.append(("polygons", f"8-gon^{j}", rows, j * lp + log_sphere_area(rows.shape[1])))
    for k in [5, 20] if quick else [5, 20, 50, 101]:
        rows, lp = equicorrelated(k, 0.5)
        out.append(("equicorr", f"rho=1/2 k={k}", _rotated(rows, 200 + k), lp + log_sphere_area(k)))
    for m in [10] if quick else [10, 20, 40]:
        rows, lp = weyl_a_sum_zero(m)
        out.append(("weyl", f"A_{m}", rows, lp + log_sphere_area(m)))
    packings = [
        ("2d_polyuniform_N64_Lp-4.0.nc", 8),
        ("3d_bi_N128_Lp-4.0.nc", 0),
        ("3d_bi_N128_Lp-4.0.nc", 1),
    ]
    if not quick:
        packings += [
            ("3d_bi_N128_Lp-4.0.nc", 9),
            ("3d_bi_N128_Lp-4.0.nc", 4),
            ("2d_polyuniform_N64_Lp-1.0.nc", 2),
        ]
    for name, i in packings:
        F = _goodrich_basis(references, name, i)
        out.append(
            ("packing", f"{name[:2]} N={'64' if name.startswith('2d') else '128'} no.{i}", F, None)
        )
    return out


def _settings(quick: bool):
    mc = [1e5, 1e6] if quick else [1e4, 1e5, 1e6, 1e7]
    re = [300, 1000] if quick else [250, 500, 1000, 2000, 4000]
    out = [("exact", "default", {"time_budget": 60.0 if quick else 120.0})]
    out += [("montecarlo", f"n={int(n):.0e}", {"n_samples": int(n)}) for n in mc]
    out += [("rare_event", f"N={n}", {"n_particles": n, "n_runs": 4}) for n in re]
    return out


def _run_one(rows, method: str, setting: dict, repeats: int, seed: int):
    """(status, log V, stated log SE, median seconds, note) of one method on one cone."""
    from jamming.forcevolume import ExactRefused, InsufficientHits, solid_angle

    times, first = [], None
    for r in range(repeats):
        start = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                res = solid_angle(rows, method=method, rng=seed + r, **setting)
        except ExactRefused as exc:
            return "refused", math.nan, math.nan, time.perf_counter() - start, str(exc)[:160]
        except InsufficientHits as exc:
            return "no_hits", math.nan, math.nan, time.perf_counter() - start, f"{exc.hits} hits"
        times.append(time.perf_counter() - start)
        if first is None:
            first = res
    status = "ok" if first.converged else "not_converged"
    return (
        status,
        first.log_value,
        first.log_stderr,
        float(np.median(times)),
        first.diagnostics.get("route", ""),
    )


# -------------------------------------------------------------------------- chart


def _plot(frame, stem: Path) -> None:
    """Three panels: closed-form cones, real packings, error against Delta Z."""
    from matplotlib.figure import Figure

    markers = {"exact": "s", "montecarlo": "o", "rare_event": "^"}
    colors = {"exact": "k", "montecarlo": "tab:blue", "rare_event": "tab:red"}
    fig = Figure(figsize=(16, 4.8), constrained_layout=True)
    axes = fig.subplots(1, 3)
    floor = 1e-10
    for ax, fams, title in (
        (axes[0], ("polygons", "equicorr", "weyl"), "closed-form cones"),
        (axes[1], ("packing",), "real packings (reference: exact, drawn at the floor)"),
    ):
        sub = frame[frame.family.isin(fams)]
        for method in markers:
            s = sub[sub.method == method]
            ok = s[s.status.isin(["ok", "not_converged"]) & np.isfinite(s.abs_err_log_V)]
            sc = ax.scatter(
                ok.seconds,
                np.maximum(ok.abs_err_log_V, floor),
                c=ok.delta_z,
                cmap="viridis",
                marker=markers[method],
                edgecolors=colors[method],
                s=45,
                vmin=0,
                vmax=max(1, frame.delta_z.max()),
                label=method,
            )
            bad = s[~s.status.isin(["ok", "not_converged"])]
            ax.scatter(bad.seconds, np.full(len(bad), 3.0), marker="x", color=colors[method], s=40)
        ax.axhline(3.0, color="0.7", lw=0.8)
        ax.text(
            0.02,
            0.97,
            "x: failed / refused",
            fontsize=8,
            color="0.4",
            transform=ax.transAxes,
            va="top",
        )
        ax.axhline(0.1, color="0.5", ls=":", lw=0.8)
        ax.set(
            xscale="log",
            yscale="log",
            xlabel="wall time on one core [s]",
            ylabel="|error of ln V|",
            title=title,
            ylim=(floor / 2, 10),
        )
        ax.legend(fontsize=8, loc="lower left")
    fig.colorbar(sc, ax=axes[1], label="Delta Z = k - 1 (marker fill)")
    ax = axes[2]
    default = {
        "exact": "default",
        "montecarlo": frame[frame.method == "montecarlo"].setting.iloc[-1],
        "rare_event": frame[frame.method == "rare_event"].setting.iloc[-1],
    }
    for method, setting in default.items():
        s = frame[(frame.method == method) & (frame.setting == setting)].sort_values("delta_z")
        s = s[s.reference != "exact"] if method == "exact" else s  # the reference itself
        ok = s[np.isfinite(s.abs_err_log_V)]
        ax.scatter(
            ok.delta_z,
            np.maximum(ok.abs_err_log_V, floor),
            marker=markers[method],
            color=colors[method],
            label=f"{method} ({setting})",
        )
        bad = s[~s.status.isin(["ok", "not_converged"])]
        ax.scatter(bad.delta_z, np.full(len(bad), 3.0), marker="x", color=colors[method], s=50)
    ax.axhline(0.1, color="0.5", ls=":", lw=0.8)
    ax.set(
        yscale="log",
        xlabel="Delta Z = k - 1",
        ylabel="|error of ln V|",
        ylim=(floor / 2, 10),
        title="error vs Delta Z (x: method stopped)",
    )
    ax.legend(fontsize=8)
    from jamming.figures.style import save

    stem.parent.mkdir(parents=True, exist_ok=True)
    save(fig, stem.with_suffix(""))  # atomic, with provenance in the metadata
    print(f"wrote {stem.with_suffix('.pdf')} and {stem.with_suffix('.png')}")
