"""Benchmark of the packing engine: FIRE iteration cost, pair interactions per second
against a simple roofline, ladder-step cost, FIRE + Newton against FIRE alone, and the
peak memory of one N = 4096, d = 5 minimisation.

    python benchmarks/bench_packings.py [--quick] [--only SECTIONS] [--out results/benchmarks]

Writes ``DIR/packings.csv`` (kind ``benchmark``, with provenance; one row per
measurement: ``case, d, N, metric, value, unit, repeats``) and a chart
``DIR/packings.png`` (+ ``.pdf``). With ``--peer-python`` (jax-md's venv, the Makefile's
``bench-packings-peer``) the files are ``DIR/packings_vs_jaxmd.*`` instead, and the peer's
own rows go to ``DIR/packings_peer.csv``. Timings are medians of several repeats;
ratios are against baselines measured in the same run. Set NUMBA_NUM_THREADS=1 (the
kernels are serial anyway).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from jamming.constants import base_box_length, base_diameters
from jamming.io import provenance, write_csv
from jamming.packings.fire import fire, spatial_order
from jamming.packings.ladder import LadderSettings, initial_step, next_step
from jamming.packings.minimize import MinimizeOptions, minimize
from jamming.packings.neighbors import build_pairs, pair_table
from jamming.packings.potential import harmonic_forces, table_forces

ROWS: list[dict] = []


def record(case, d, n, metric, value, unit, repeats=1):
    ROWS.append(
        dict(case=case, d=d, N=n, metric=metric, value=float(value), unit=unit, repeats=repeats)
    )
    print(f"{case:>14s} d={d} N={n:5d} {metric:>28s} = {value:.4g} {unit}", flush=True)


def start(d, n, seed=0, above=1.03):
    rng = np.random.default_rng(seed)
    L = base_box_length(d, n)
    D = base_diameters(d, n) * above ** (1.0 / d)
    return rng.uniform(0, L, (n, d)), D, L


def median_seconds(call, repeats, inner):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            call()
        times.append((time.perf_counter() - t0) / inner)
    return float(np.median(times))


def bench_fire_iterations(d, n, iterations, repeats):
    """Per-iteration cost of FIRE from a random start (Verlet list rebuilt inside), and
    the pair rate of its force kernel on a packing FIRE has relaxed to 1e-4, against
    the general kernel (harmonic_forces: pair list, minimum image each time) there."""
    x, D, L = start(d, n)
    fire(x, D, L, 1e-30, 10)  # compile
    times = []
    evals = 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        _, its, _, _, evals = fire(x, D, L, 1e-30, iterations)
        times.append((time.perf_counter() - t0) / its)
    per_it = float(np.median(times))
    relaxed, *_ = fire(x, D, L, 1e-4, 200_000)
    order = spatial_order(relaxed, D, L)  # FIRE works in this order too
    xs, Ds = np.ascontiguousarray(relaxed[order]), np.ascontiguousarray(D[order])
    pairs = build_pairs(xs, Ds, L, 0.3 * Ds.min())
    table = pair_table(xs, Ds, L, pairs)
    forces = np.empty_like(xs)
    v = np.zeros_like(xs)
    table_forces(xs, *table, forces, v, 0.0)
    harmonic_forces(xs, Ds, L, pairs, forces)
    inner = max(5, 200_000 // max(len(pairs), 1))
    per_table = median_seconds(
        lambda: table_forces(xs, *table, forces, v, 0.0), max(repeats, 5), inner
    )
    per_general = median_seconds(
        lambda: harmonic_forces(xs, Ds, L, pairs, forces), max(repeats, 5), inner
    )
    record("fire", d, n, "seconds_per_iteration", per_it, "s", repeats)
    record("fire", d, n, "pairs_in_list", evals / max(iterations, 1), "pairs")
    record(
        "forces", d, n, "pair_interactions_per_s", len(pairs) / per_table, "1/s", max(repeats, 5)
    )
    record(
        "forces",
        d,
        n,
        "pair_interactions_per_s_general_kernel",
        len(pairs) / per_general,
        "1/s",
        max(repeats, 5),
    )
    record(
        "forces", d, n, "speedup_over_general_kernel", per_general / per_table, "x", max(repeats, 5)
    )
    return per_it, len(pairs) / per_table


def bench_ladder_steps(d, n, n_steps, repeats, n_per_decade=20):
    """Cost of ladder steps down from a packing at P = 1e-2 (20 steps per decade)."""
    settings = LadderSettings.from_config(
        d=d, N=n, seed=0, P_start=1e-2, P_max=1e-2, n_per_decade=n_per_decade
    )
    t0 = time.perf_counter()
    step0 = initial_step(settings)
    record("ladder", d, n, "seconds_initial_step", time.perf_counter() - t0, "s")
    secs, fires, newtons = [], [], []
    for _ in range(repeats):
        prev, before = step0, None
        for k in range(-1, -n_steps - 1, -1):
            step = next_step(settings, prev, before, k)
            secs.append(step["seconds"])
            fires.append(step["fire_iterations"])
            newtons.append(step["newton_iterations"])
            prev, before = step, prev
    record("ladder", d, n, "seconds_per_step", np.median(secs), "s", len(secs))
    record("ladder", d, n, "fire_iterations_per_step", np.median(fires), "iterations", len(secs))
    record(
        "ladder", d, n, "newton_iterations_per_step", np.median(newtons), "iterations", len(secs)
    )
    return step0


def bench_newton_vs_fire(d, n, repeats, fire_budget, P=1e-4):
    """One ladder step near jamming (from the packing at P to P 10^(-1/20)), to 1e-10:
    FIRE + Newton against FIRE alone (float64), same start."""
    settings = LadderSettings.from_config(d=d, N=n, seed=0, P_start=P, P_max=P, n_per_decade=20)
    step0 = initial_step(settings)
    target = settings.pressure(-1)
    phi = step0["phi"] + (target - step0["P"]) / step0["dP_dphi"]
    D = step0["diameters"] * (phi / step0["phi"]) ** (1.0 / d)
    x, L = step0["positions"], step0["box_length"]
    t_newton, t_fire, res_fire = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = minimize(
            x, D, L, MinimizeOptions(tolerance=1e-10), previous_diameters=step0["diameters"]
        )
        t_newton.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        _, its, status, res, _ = fire(x, D, L, 1e-10, fire_budget)
        t_fire.append(time.perf_counter() - t0)
        res_fire.append(res)
    record("polish", d, n, "P_start", P, "1")
    record("polish", d, n, "seconds_fire_plus_newton", np.median(t_newton), "s", repeats)
    record("polish", d, n, "fire_iterations_fire_plus_newton", r.fire_iterations, "iterations")
    record("polish", d, n, "newton_iterations_fire_plus_newton", r.newton_iterations, "iterations")
    record("polish", d, n, "residual_fire_plus_newton", r.residual, "1", repeats)
    record("polish", d, n, "seconds_fire_alone", np.median(t_fire), "s", repeats)
    record("polish", d, n, "iterations_fire_alone", its, "iterations", repeats)
    record("polish", d, n, "residual_fire_alone", np.max(res_fire), "1", repeats)
    record("polish", d, n, "fire_alone_reached_1e-10", float(status == 0), "bool", repeats)
    # a lower bound when FIRE alone did not get there within its budget
    record(
        "polish",
        d,
        n,
        "speedup_newton_over_fire",
        np.median(t_fire) / np.median(t_newton),
        "x",
        repeats,
    )


def roofline():
    """Clock and streaming bandwidth of this CPU (one core), for the pair-kernel roofline."""
    clock_ghz = None
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("cpu MHz"):
                clock_ghz = float(line.split(":")[1]) / 1000
                break
    except OSError:
        pass
    clock_ghz = clock_ghz or 2.5
    a = np.ones(2**24)
    b = np.zeros_like(a)  # written once before timing: no page faults in the copies
    t = []
    for _ in range(5):
        t0 = time.perf_counter()
        np.copyto(b, a)
        t.append(time.perf_counter() - t0)
    bandwidth = 2 * a.nbytes / np.median(t)
    del a, b
    return clock_ghz, bandwidth


def pair_ceiling(d, clock_ghz, bandwidth):
    """A simple roofline for one pair interaction on one core.

    Compute: the pair loop is scalar (gathers, a branch on r < s), so its ceiling is
    the scalar FMA throughput, 2 ports x 2 flop = 4 flop/cycle x clock. Flops per pair
    of the pair-table kernel: per component sub, add the image shift, fma into r^2,
    then multiply by f/r and add to F_j and F_i, 6 d; and ~12 for sqrt, 1/r, overlap,
    force, energy and virial. Memory when nothing is cached: x_j, the image shift and
    F_j read and written (32 d bytes), the partner index and 1/s (12 bytes).
    """
    flops = 6 * d + 12
    compute = 4 * clock_ghz * 1e9 / flops
    memory = bandwidth / (32 * d + 12)
    return min(compute, memory), compute, memory


def fits(d, n):
    """Only systems whose box is wider than 2.2 of the largest diameters."""
    return base_box_length(d, n) > 2.2 * base_diameters(d, n).max()


def peak_memory_child(d, n):
    """Run in a subprocess: one full minimisation, report max RSS (MiB) as JSON."""
    x, D, L = start(d, n, seed=3)
    t0 = time.perf_counter()
    r = minimize(x, D, L, MinimizeOptions(tolerance=1e-10))
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        json.dumps(
            dict(
                rss_mib=rss,
                seconds=time.perf_counter() - t0,
                residual=r.residual,
                fire=r.fire_iterations,
                newton=r.newton_iterations,
            )
        )
    )


def bench_peak_memory(d, n, timeout):
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    cmd = [sys.executable, __file__, "--memory-child", str(d), str(n)]
    try:
        out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        print(f"peak memory d={d} N={n}: timed out after {timeout} s", flush=True)
        return
    if out.returncode != 0:
        print(out.stderr[-2000:], flush=True)
        return
    info = json.loads(out.stdout.strip().splitlines()[-1])
    record("memory", d, n, "peak_rss_minimize", info["rss_mib"], "MiB")
    record("memory", d, n, "seconds_minimize_from_random", info["seconds"], "s")
    record("memory", d, n, "fire_iterations_from_random", info["fire"], "iterations")
    record("memory", d, n, "newton_iterations_from_random", info["newton"], "iterations")


def run_peer(peer_python: str, d: int, n: int, iterations: int, out: Path) -> dict:
    """One run of benchmarks/peer_jaxmd.py in its own interpreter (jax-md's venv)."""
    script = Path(__file__).with_name("peer_jaxmd.py")
    cmd = [
        peer_python,
        str(script),
        "--cases",
        f"{d}:{n}",
        "--max-iterations",
        str(iterations),
        "--out",
        str(out.parent),
    ]
    subprocess.run(
        cmd, check=True, capture_output=True, text=True, env=dict(os.environ, NUMBA_NUM_THREADS="1")
    )
    return pd.read_csv(out.parent / "packings_peer.csv", comment="#").iloc[0].to_dict()


def bench_peer(peer_csv: Path, repeats, peer_python: str | None = None, cases=((3, 1024, 20_000),)):
    """Against jax-md's FIRE (benchmarks/peer_jaxmd.py): same start, same stopping rule,
    the same number of iterations; our per-iteration time and our time to the residual.

    With ``peer_python`` (the interpreter of a venv that has jax-md) the peer runs here,
    alternating with ours, ``repeats`` times each, and the medians are compared; without
    it the rows of ``peer_csv`` (an earlier peer run) are the baseline.
    """
    if peer_python:  # fresh peer runs; the CSV of the last one is kept at peer_csv
        peer = pd.DataFrame([dict(d=d, N=n, iterations=k, tolerance=1e-10) for d, n, k in cases])
    else:
        peer = pd.read_csv(peer_csv, comment="#")
    for row in peer.itertuples():
        d, n, iterations = int(row.d), int(row.N), int(row.iterations)
        x, D, L = start(d, n, seed=0)
        fire(x, D, L, 1e-30, 10)  # compile
        ours, peers, peer_rows = [], [], []
        for _ in range(repeats):
            if peer_python:
                peer_rows.append(run_peer(peer_python, d, n, iterations, peer_csv))
                peers.append(peer_rows[-1]["seconds_per_iteration"])
            # over the iterations the peer made (fewer than the budget if it converged)
            its_peer = int(peer_rows[-1]["iterations"]) if peer_rows else iterations
            t0 = time.perf_counter()
            _, its, _, _, _ = fire(x, D, L, 1e-30, its_peer)
            ours.append((time.perf_counter() - t0) / its)
        peer_row = peer_rows[-1] if peer_rows else row._asdict()
        peer_per_it = float(np.median(peers)) if peers else float(row.seconds_per_iteration)
        peer_seconds = float(
            np.median([r["seconds"] for r in peer_rows] if peer_rows else [row.seconds])
        )
        tolerance = float(peer_row["tolerance"])
        per_it = float(np.median(ours))
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            r = minimize(x, D, L, MinimizeOptions(tolerance=tolerance))
            times.append(time.perf_counter() - t0)
        to_tolerance = float(np.median(times))
        same_run = float(bool(peer_python))
        record("peer", d, n, "peer_measured_in_this_run", same_run, "bool")
        record("peer", d, n, "iterations_compared", its_peer, "iterations")
        record("peer", d, n, "jaxmd_seconds_per_iteration", peer_per_it, "s", len(peers) or 1)
        record("peer", d, n, "ours_seconds_per_iteration", per_it, "s", repeats)
        record("peer", d, n, "speedup_per_iteration", peer_per_it / per_it, "x", repeats)
        record("peer", d, n, "jaxmd_seconds_to_tolerance", peer_seconds, "s", len(peer_rows) or 1)
        record(
            "peer",
            d,
            n,
            "jaxmd_reached_tolerance",
            float(str(peer_row["reached"]) == "True"),
            "bool",
        )
        record("peer", d, n, "jaxmd_residual_reached", float(peer_row["residual"]), "1")
        record("peer", d, n, "ours_seconds_to_tolerance", to_tolerance, "s", repeats)
        record("peer", d, n, "ours_residual_reached", r.residual, "1")
        # a lower bound when jax-md did not get there within its budget
        record("peer", d, n, "speedup_to_tolerance", peer_seconds / to_tolerance, "x", repeats)


def _finish_axes(ax) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    else:  # a section not run: say so instead of an empty legend
        ax.text(
            0.5, 0.5, "not measured in this run", ha="center", va="center", transform=ax.transAxes
        )


def chart(frame, stem: Path) -> None:
    """Three panels: FIRE per iteration, pair rate (with the compute roofline), ladder step."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, (case, metric, label) in zip(
        axes,
        [
            ("fire", "seconds_per_iteration", "FIRE s / iteration"),
            ("forces", "pair_interactions_per_s", "pair interactions / s"),
            ("ladder", "seconds_per_step", "s / ladder step (20 per decade)"),
        ],
        strict=True,
    ):
        sub = frame[(frame.case == case) & (frame.metric == metric)]
        for d, g in sub.groupby("d"):
            ax.loglog(g["N"], g["value"], "o-", label=f"d={d}")
        if case == "forces" and len(sub):
            roof = frame[(frame.case == "roofline") & (frame.metric == "compute_ceiling_per_s")]
            for d, g in roof.groupby("d"):
                ax.axhline(g["value"].iloc[0], ls=":", lw=0.8, color=f"C{int(d) - 2}")
        ax.set_xlabel("N")
        ax.set_title(label)
        _finish_axes(ax)
    _save(fig, stem)


def peer_chart(frame, stem: Path) -> None:
    """Ours against jax-md's FIRE, per (d, N): seconds per iteration and to the tolerance."""
    import matplotlib.pyplot as plt

    peer = frame[frame.case == "peer"]
    systems = sorted({(int(d), int(n)) for d, n in zip(peer["d"], peer["N"], strict=True)})
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8))
    panels = [
        ("seconds_per_iteration", "s / FIRE iteration"),
        ("seconds_to_tolerance", "s to the residual"),
    ]
    for ax, (metric, label) in zip(axes, panels, strict=True):
        for shift, who, name, marker in (
            (-0.1, "ours", "jamming", "o"),
            (0.1, "jaxmd", "jax-md", "s"),
        ):
            values = [
                peer[(peer.d == d) & (peer.N == n) & (peer.metric == f"{who}_{metric}")]["value"]
                for d, n in systems
            ]
            heights = [float(v.iloc[0]) if len(v) else np.nan for v in values]
            ax.semilogy(np.arange(len(systems)) + shift, heights, marker, ms=8, label=name)
        ax.set_xticks(np.arange(len(systems)), [f"d={d}, N={n}" for d, n in systems])
        ax.set_xlim(-0.6, len(systems) - 0.4)
        ax.set_title(label)
        _finish_axes(ax)
    _save(fig, stem)


def _save(fig, stem: Path) -> None:
    fig.tight_layout()
    fig.savefig(stem.with_suffix(".png"), dpi=120)
    fig.savefig(stem.with_suffix(".pdf"))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help="smaller sizes, fewer repeats (a few minutes)"
    )
    parser.add_argument(
        "--out",
        default="results/benchmarks",
        type=Path,
        help="folder of the CSV and the chart (default results/benchmarks)",
    )
    parser.add_argument(
        "--peer",
        default=None,
        help="CSV from benchmarks/peer_jaxmd.py (default: packings_peer.csv in --out, if present)",
    )
    parser.add_argument(
        "--peer-python",
        default=None,
        help="interpreter of a venv with jax-md: run the peer here, alternating with ours",
    )
    parser.add_argument(
        "--peer-cases", default="3:1024:20000", help="d:N:iterations list for --peer-python"
    )
    parser.add_argument(
        "--no-memory", action="store_true", help="skip the N = 4096, d = 5 peak-memory run"
    )
    parser.add_argument(
        "--only",
        default=None,
        help="comma list of sections to run: fire, ladder, polish, memory, peer (default: all)",
    )
    parser.add_argument("--memory-child", nargs=2, type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.memory_child:
        peak_memory_child(*args.memory_child)
        return 0
    if args.out.suffix == ".csv":
        parser.error(
            f"--out {args.out}: expected a folder (the files are <folder>/packings.csv and .png)"
        )
    sections = (
        set(args.only.split(",")) if args.only else {"fire", "ladder", "polish", "memory", "peer"}
    )
    unknown = sections - {"fire", "ladder", "polish", "memory", "peer"}
    if unknown:
        parser.error(
            f"--only: unknown sections {sorted(unknown)}; expected fire, ladder, polish, memory, peer"
        )
    import matplotlib

    matplotlib.use("Agg")
    args.out.mkdir(parents=True, exist_ok=True)
    name = "packings_vs_jaxmd" if args.peer_python else "packings"
    dims = [2, 3, 4, 5]
    sizes = [64, 256, 1024] if args.quick else [64, 256, 1024, 4096]
    repeats = 3 if args.quick else 5
    t_all = time.perf_counter()
    clock, bandwidth = roofline()
    record("machine", 0, 0, "clock_ghz", clock, "GHz")
    record("machine", 0, 0, "stream_bandwidth", bandwidth, "B/s")
    for d in dims:
        best, compute, memory = pair_ceiling(d, clock, bandwidth)
        record("roofline", d, 0, "pair_ceiling_per_s", best, "1/s")
        record("roofline", d, 0, "compute_ceiling_per_s", compute, "1/s")
        record("roofline", d, 0, "memory_ceiling_per_s", memory, "1/s")
        for n in [n for n in sizes if fits(d, n) and "fire" in sections]:
            its = 2000 if n <= 1024 else 500
            _, rate = bench_fire_iterations(d, n, its, repeats)
            # positions of N <= 4096 fit in L2, so the compute side is the one that binds
            record("roofline", d, n, "fraction_of_compute_ceiling", rate / compute, "1")
            record("roofline", d, n, "fraction_of_memory_ceiling", rate / memory, "1")
    for d in dims if "ladder" in sections else []:
        for n in [n for n in ([64, 256] if args.quick else [64, 256, 1024]) if fits(d, n)]:
            bench_ladder_steps(d, n, 3 if args.quick else 5, 1)
    polish_cases = [(2, 256), (3, 256)] if args.quick else [(2, 1024), (3, 1024), (5, 1024)]
    for d, n in polish_cases if "polish" in sections else []:
        bench_newton_vs_fire(d, n, 1 if args.quick else 3, 100_000 if args.quick else 1_000_000)
    if not args.no_memory and "memory" in sections:
        bench_peak_memory(5, 4096, timeout=900 if args.quick else 1800)
    # a fresh peer run writes its rows to <out>/packings_peer.csv (peer_jaxmd.py --out)
    peer = Path(args.peer) if args.peer and not args.peer_python else args.out / "packings_peer.csv"
    if "peer" not in sections:
        pass
    elif args.peer_python:
        cases = [tuple(int(v) for v in c.split(":")) for c in args.peer_cases.split(",")]
        bench_peer(peer, 5, args.peer_python, cases)
    elif peer.exists():
        bench_peer(peer, 3)
    else:
        print(f"no peer timings at {peer} (run benchmarks/peer_jaxmd.py in its own venv)")
    record("total", 0, 0, "benchmark_seconds", time.perf_counter() - t_all, "s")
    frame = pd.DataFrame(ROWS)
    out = args.out / f"{name}.csv"
    record_ = provenance(
        None,
        None,
        machine=platform.processor() or platform.machine(),
        quick=args.quick,
        sections=",".join(sorted(sections)),
    )
    write_csv(out, frame, "benchmark", record_)
    if args.peer_python:
        peer_chart(frame, out.with_suffix(""))
    else:
        chart(frame, out.with_suffix(""))
    print(f"wrote {out} and {out.with_suffix('.png')} (+ .pdf)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
