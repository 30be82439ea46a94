"""Benchmark of the rigidity stage: seconds and peak memory of the SSS basis against N and d,
sparse route against dense SVD (speed and accuracy), written to ``DIR/rigidity.csv``
(with provenance) and a chart ``DIR/rigidity.png`` (+ ``.pdf``), ``--out DIR`` (default
results/benchmarks).

Test networks. Real ladder packings at N = 4096 take hours, so the networks here are
made cheaply and say so in the CSV (`source` column):

- ``pruned``: random positions at phi_J + 0.02, energy minimised with scipy L-BFGS
  (harmonic; the scene's diameters: 1 and 1.4 in 2D, 1 for d >= 3; 3000 iterations at
  most, so not to the ladder's precision), then every diameter shrunk by one
  common factor (positions fixed) until Delta Z hits the target: the weakest contacts
  go first, as on a decompression without re-minimisation. The rank of R is verified on
  every network (``counting_ok``); the contact forces of a pruned network are not
  balanced, so the f* checks are not reported for it.
- ``goodrich``: the real jammed packings of data/goodrich_packings (N = 64, 128), where the
  f* checks apply.

Each configuration runs in a fresh subprocess (spawn), which reports wall seconds and
its peak resident memory (ru_maxrss, includes the ~100 MB interpreter + numpy baseline).
Times are medians of ``--repeats`` runs. Run: ``python benchmarks/bench_rigidity.py
--quick`` (about a minute) or without ``--quick`` (tens of minutes: N up to 4096, d up
to 5, Delta Z up to 50; dense SVD only where d N <= --dense-max-columns). The networks
are cached in ``DIR/rigidity_networks/``.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

from jamming.constants import PHI_JAMMING, base_diameters, unit_ball_volume
from jamming.packings.contacts import shrink_to_delta_z
from jamming.packings.space import minimum_image

REPO = Path(__file__).resolve().parents[1]
GOODRICH = REPO / "data" / "goodrich_packings"


# --------------------------------------------------------------------------- networks


def _energy_gradient(x, n, d, box, diameters):
    from scipy.spatial import cKDTree

    x = x.reshape(n, d)
    wrapped = np.mod(x, box)
    wrapped[wrapped >= box] = 0.0
    pairs = cKDTree(wrapped, boxsize=box).query_pairs(diameters.max(), output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    sep = minimum_image(x[j] - x[i], box)
    r = np.sqrt(np.einsum("ij,ij->i", sep, sep))
    sigma = 0.5 * (diameters[i] + diameters[j])
    touching = r < sigma
    i, j, sep, r, sigma = i[touching], j[touching], sep[touching], r[touching], sigma[touching]
    overlap = 1.0 - r / sigma
    grad_j = -(2.0 * overlap / (sigma * r))[:, None] * sep
    g = np.stack(
        [np.bincount(j, grad_j[:, a], n) - np.bincount(i, grad_j[:, a], n) for a in range(d)],
        axis=1,
    )
    return float(np.sum(overlap**2)), g.ravel()


def minimised_packing(d: int, n: int, seed: int, cache: Path):
    """A random packing at phi_J + 0.02 minimised with L-BFGS (cached as .npz)."""
    import scipy.optimize

    diameters = base_diameters(d, n)
    path = cache / f"d{d}_N{n}_seed{seed}.npz"
    if path.exists():
        z = np.load(path)
        return z["positions"], diameters, float(z["box"])
    volume = unit_ball_volume(d) * np.sum((diameters / 2) ** d)
    box = (volume / (PHI_JAMMING[d] + 0.02)) ** (1 / d)
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(0, box, n * d)
    res = scipy.optimize.minimize(
        _energy_gradient,
        x0,
        args=(n, d, box, diameters),
        jac=True,
        method="L-BFGS-B",
        options=dict(maxiter=3000, gtol=1e-9, ftol=1e-30, maxcor=20),
    )
    positions = res.x.reshape(n, d)
    cache.mkdir(parents=True, exist_ok=True)
    np.savez(path, positions=positions, box=box)
    return positions, diameters, box


def goodrich_packings():
    from jamming.io import load_goodrich

    for name in sorted(GOODRICH.glob("*.nc")):
        packing = load_goodrich(name, 0)
        yield name.stem, packing.positions, packing.diameters, packing.box_length


# --------------------------------------------------------------------------- one measurement


def _measure(queue, positions, diameters, box, method, repeats, want_dense_basis):
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from jamming import rigidity as rg

    times, cpu = [], []
    result = None
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        result = rg.analyze(positions, diameters, box, method=method)
        times.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    queue.put(
        dict(
            seconds=float(np.median(times)),
            cpu_seconds=float(np.median(cpu)),
            peak_mb=peak_mb,
            n_stable=result.n_stable,
            n_contacts=result.n_contacts,
            delta_z=result.delta_z,
            counting_ok=result.counting_ok,
            flag=result.flag,
            sigma_min=result.sigma_min,
            sss_gap=result.sss_gap,
            sss_residual=result.checks.get("sss_residual", math.nan),
            orthonormality_error=result.checks.get("orthonormality_error", math.nan),
            force_balance=result.checks.get("force_balance", math.nan),
            span_error=result.checks.get("span_error", math.nan),
            singular_values=result.singular_values,
            sss=result.sss if want_dense_basis else None,
        )
    )


def measure(positions, diameters, box, method, repeats, keep_basis=False, timeout=1800):
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(
        target=_measure, args=(queue, positions, diameters, box, method, repeats, keep_basis)
    )
    proc.start()
    out = queue.get(timeout=timeout)
    proc.join()
    return out


# --------------------------------------------------------------------------- main


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small grid, about a minute")
    parser.add_argument("--repeats", type=int, default=None)
    parser.add_argument(
        "--dense-max-columns",
        type=int,
        default=None,
        help="run dense SVD only where d N_stable is at most this",
    )
    parser.add_argument(
        "--dims",
        type=int,
        nargs="*",
        default=None,
        help="only these d (rows of other d in an existing CSV are kept)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results/benchmarks"),
        help="output folder: DIR/rigidity.csv and .png/.pdf (default: %(default)s)",
    )
    args = parser.parse_args(argv)
    if args.out.suffix == ".csv":
        parser.error(
            f"--out {args.out}: expected a folder (the files are <folder>/rigidity.csv, .png)"
        )
    csv_path = args.out / "rigidity.csv"

    import pandas as pd

    from jamming import rigidity as rg
    from jamming.io import provenance, write_csv

    if args.quick:
        grid = [(2, 256, 10), (3, 256, 10), (3, 512, 20)]
        repeats = args.repeats or 3
        dense_max = args.dense_max_columns or 1600
    else:
        grid = [(d, n, dz) for d in (3, 5, 2, 4) for n in (256, 1024, 4096) for dz in (20, 50)]
        repeats = args.repeats or 3
        dense_max = args.dense_max_columns or 3200
    if args.dims:
        grid = [g for g in grid if g[0] in args.dims]
    cache = args.out / "rigidity_networks"
    rows = []

    def record_row(source, d, n, target, method, m, extra=None):
        row = dict(
            source=source,
            d=d,
            N=n,
            target_delta_z=target,
            method=method,
            **{k: v for k, v in m.items() if k not in ("singular_values", "sss")},
        )
        row.update(extra or {})
        rows.append(row)
        print(
            f"{source:>24s} d={d} N={n:5d} dZ={m['delta_z']:4d} {method:6s} {m['seconds']:8.3f}s (cpu {m['cpu_seconds']:.3f}s)"
            f" {m['peak_mb']:7.0f}MB residual={m['sss_residual']:.1e} gap={m['sss_gap']:.1e}"
            + (f" {extra}" if extra else ""),
            flush=True,
        )

    if GOODRICH.is_dir() and not args.dims:
        for name, positions, diameters, box in goodrich_packings():
            dense = measure(positions, diameters, box, "dense", repeats, keep_basis=True)
            sparse = measure(positions, diameters, box, "sparse", repeats, keep_basis=True)
            extra = dict(
                span_distance=rg.span_distance(sparse["sss"], dense["sss"]),
                sv_rel_diff=float(
                    np.max(np.abs(sparse["singular_values"] / dense["singular_values"] - 1))
                ),
            )
            record_row(
                f"goodrich:{name}",
                positions.shape[1],
                len(positions),
                dense["delta_z"],
                "dense",
                dense,
            )
            record_row(
                f"goodrich:{name}",
                positions.shape[1],
                len(positions),
                sparse["delta_z"],
                "sparse",
                sparse,
                extra,
            )

    for d, n, target in grid:
        start = time.perf_counter()
        positions, base, box = minimised_packing(d, n, seed=0, cache=cache)
        made = time.perf_counter() - start
        # Pruning can leave floppy modes (seen in 2D at N >= 1024 for Delta Z <= 50): then
        # the next larger Delta Z is tried, so that every timed network is rigid.
        diameters = None
        for attempt in (target, 2 * target, 4 * target, 8 * target):
            try:
                trial = shrink_to_delta_z(positions, base, box, attempt, lowest=0.8)
            except ValueError as exc:
                print(f"skip d={d} N={n} dZ={attempt}: {exc}", flush=True)
                continue
            if rg.analyze(positions, trial, box, basis=False, method="sparse").counting_ok:
                diameters = trial
                break
            print(f"d={d} N={n}: pruned network at Delta Z = {attempt} is floppy", flush=True)
        if diameters is None:
            continue
        # One run where a single one takes a minute or more (d N > 8192).
        sparse = measure(
            positions, diameters, box, "sparse", repeats if d * n <= 8192 else 1, keep_basis=True
        )
        record_row("pruned", d, n, target, "sparse", sparse, dict(network_seconds=made))
        if d * sparse["n_stable"] <= dense_max and (target == grid[0][2] or args.quick):
            dense = measure(positions, diameters, box, "dense", 1, keep_basis=True)
            extra = dict(
                span_distance=rg.span_distance(sparse["sss"], dense["sss"])
                if sparse["sss"] is not None and dense["sss"] is not None
                else math.nan,
                sv_rel_diff=float(
                    np.max(np.abs(sparse["singular_values"] / dense["singular_values"] - 1))
                ),
                speedup=dense["seconds"] / sparse["seconds"],
            )
            record_row("pruned", d, n, target, "dense", dense, extra)

    frame = pd.DataFrame(rows)
    if args.dims and csv_path.exists():
        from jamming.io import read_csv

        old, _ = read_csv(csv_path, "benchmark")
        keep = old[~((old["source"] == "pruned") & old["d"].isin(args.dims))]
        frame = pd.concat([keep, frame], ignore_index=True)
    record = provenance(None, 0, benchmark="rigidity", quick=bool(args.quick))
    write_csv(csv_path, frame, "benchmark", record)
    chart(frame, csv_path.with_suffix(".png"))
    print(f"wrote {csv_path} and {csv_path.with_suffix('.png')} (.pdf)")
    return 0


def chart(frame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pruned = frame[frame["source"] == "pruned"]
    colors = {2: "C0", 3: "C1", 4: "C2", 5: "C3"}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for (d, method, target), sub in pruned.groupby(["d", "method", "target_delta_z"]):
        sub = sub.sort_values("N")
        style = dict(
            color=colors.get(d, "k"),
            ls="-" if method == "sparse" else "--",
            marker="o" if target == pruned["target_delta_z"].min() else "^",
            label=f"{method} d={d} dZ~{target}",
        )
        axes[0].plot(sub["N"], sub["cpu_seconds"], **style)
        axes[1].plot(sub["N"], sub["peak_mb"], **style)
    for ax, label in zip(axes, ["CPU seconds (median of repeats)", "peak RSS (MB)"]):
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xlabel("N")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].axhline(10, color="grey", lw=0.8)
    axes[1].axhline(2048, color="grey", lw=0.8)
    axes[0].legend(fontsize=6, ncol=2)
    fig.suptitle("SSS basis: sparse (pin + SuperLU projector, solid) vs dense SVD (dashed)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    fig.savefig(path.with_suffix(".pdf"))
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
