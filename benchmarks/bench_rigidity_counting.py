"""Benchmark of a counting-only rigidity step against a full one (issue 15), written to
``DIR/rigidity_counting.csv`` (with provenance), ``--out DIR`` (default results/benchmarks).

The rigidity stage (``jamming.rigidity.series``) computes rank(R) and the smallest singular
values (the factorisation of K) only at the basis steps and every ``rigidity.rank_every``-th
step; the other steps get ``analyze(..., rank=False)``: contacts, rattlers, f*, R and the
force checks. The cost model (``jamming.cluster.COUNTING_FRACTION``) needs that step's CPU
time relative to a full step. Each packing is timed three ways, in one process, each
``--repeats`` times (CPU seconds, ``time.process_time``; the median is kept):

- ``counting``: ``analyze(..., rank=False)``;
- ``rank``: ``analyze(..., basis=False)``, what a step above ``sss_max_delta_z`` cost
  before the change (the factor of K and the block subspace iteration);
- ``basis``: ``analyze(...)`` with the SSS basis (only where Delta Z <= ``--basis-max``).

Packings (``source``): steps of real packings series (``--ladder FILE[:k,k,...]``; by
default the steps with Delta Z nearest to 20, 200 and 2000 of each file, the low, middle
and top of a ladder), step files of a packings step store (``--step FILE.h5``: one
``<series>.partial/k....h5``), and the pruned Delta Z = 20 networks of
``benchmarks/bench_rigidity.py`` (``--pruned d:N``, cached in ``DIR/rigidity_networks``;
jammed-like but not force balanced). Without any of them: the pruned networks of d = 3, 5
at N = 1024, 4096 (``--quick``: N = 256), so that ``make bench`` runs it too.

The numbers of docs/stages/rigidity.md (results/benchmarks/rigidity_counting.csv, the
rows of two runs, 2026-12-15)::

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_rigidity_counting.py \\
        --ladder /tmp/medium/results/packings/d3/N1024/seed0.h5 \\
                 /tmp/medium/results/packings/d5/N1024/seed0.h5 \\
                 /tmp/n4096run/results/packings/d3/N4096/seed0.h5 \\
        --step /tmp/n4096d5/d5N4096s0.h5.partial/k+0000.h5 --pruned 5:4096
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_rigidity_counting.py --repeats 5 \\
        --ladder /tmp/medium/results/packings/d3/N256/seed0.h5 \\
                 /tmp/medium/results/packings/d2/N1024/seed0.h5 \\
                 /tmp/medium/results/packings/d4/N1024/seed0.h5 --out OTHER_DIR

(about fifteen minutes on a shared machine; the medium scene's series and a d = 3,
N = 4096 ladder at its settings, and the first step of an unfinished d = 5, N = 4096 one).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

TARGETS = (20, 200, 2000)


def _ladder_packings(spec: str):
    from jamming.packings.series import load_series

    path, _, ks = spec.partition(":")
    series = load_series(path)
    table = series.table
    if ks:
        chosen = [int(k) for k in ks.split(",")]
    else:
        chosen = []
        for target in TARGETS:
            k = int(table.iloc[int(np.argmin(np.abs(table["delta_z"] - target)))]["k"])
            if k not in chosen:
                chosen.append(k)
    name = f"ladder:{Path(path).parent.parent.name}/{Path(path).parent.name}/{Path(path).stem}"
    for k in chosen:
        yield f"{name}:k{k:+d}", *series.packing_extended(k)


def _step_packing(path: str):
    import h5py

    from jamming.packings.minimize import extended_positions

    with h5py.File(path, "r") as f:
        x = extended_positions(f["positions"][()], f["positions_lo"][()])
        yield f"step:{path}", x, f["diameters"][()], float(f.attrs["box_length"])


def _pruned_packing(spec: str, cache: Path):
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_rigidity import pruned_network

    d, n = (int(v) for v in spec.split(":"))
    made = pruned_network(d, n, 20, cache)
    if made is not None:
        yield f"pruned:d{d}_N{n}_dz20", *made


def _time(fn, args, kwargs, repeats: int) -> tuple[float, object]:
    cpu, result = [], None
    for _ in range(repeats):
        start = time.process_time()
        result = fn(*args, **kwargs)
        cpu.append(time.process_time() - start)
    return float(np.median(cpu)), result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ladder", nargs="*", default=[], help="FILE or FILE:k,k,...")
    parser.add_argument("--step", nargs="*", default=[], help="packings step-store files")
    parser.add_argument("--pruned", nargs="*", default=[], help="d:N of a cached pruned network")
    parser.add_argument("--quick", action="store_true", help="without inputs: N = 256 only")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--basis-max", type=int, default=40, help="time the basis only up to this Delta Z"
    )
    parser.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")

    import pandas as pd

    from jamming import rigidity as rg
    from jamming.io import provenance, write_csv

    packings = []
    for spec in args.ladder:
        packings.extend(_ladder_packings(spec))
    for path in args.step:
        packings.extend(_step_packing(path))
    for spec in args.pruned:
        packings.extend(_pruned_packing(spec, args.out / "rigidity_networks"))
    if not (args.ladder or args.step or args.pruned):
        sizes = (256,) if args.quick else (1024, 4096)
        for d in (3, 5):
            for n in sizes:
                packings.extend(_pruned_packing(f"{d}:{n}", args.out / "rigidity_networks"))
    if not packings:
        parser.error("no packings: give --ladder, --step or --pruned")
    csv_path = args.out / "rigidity_counting.csv"
    record = provenance(None, 0, benchmark="rigidity_counting", repeats=str(args.repeats))
    rows = []
    for source, positions, diameters, box in packings:
        d, n = positions.shape[1], positions.shape[0]
        packing = (positions, diameters, box)
        count_s, counted = _time(rg.analyze, packing, {"rank": False}, args.repeats)
        rank_s, ranked = _time(rg.analyze, packing, {"basis": False}, args.repeats)
        basis_s = math.nan
        if 0 <= counted.delta_z <= args.basis_max:
            basis_s, _ = _time(rg.analyze, packing, {}, args.repeats)
        assert counted.delta_z == ranked.delta_z and counted.n_contacts == ranked.n_contacts
        row = dict(
            source=source,
            d=d,
            N=n,
            delta_z=counted.delta_z,
            n_contacts=counted.n_contacts,
            method=ranked.method,
            counting_cpu_s=count_s,
            rank_cpu_s=rank_s,
            basis_cpu_s=basis_s,
            counting_over_rank=count_s / rank_s,
            counting_over_basis=count_s / basis_s if math.isfinite(basis_s) else math.nan,
            repeats=args.repeats,
        )
        rows.append(row)
        print(
            f"{source}: d={d} N={n} Delta Z={counted.delta_z} counting {count_s:.3f}s"
            f" rank {rank_s:.3f}s basis {basis_s:.3f}s ratio {count_s / rank_s:.4f}",
            flush=True,
        )
        write_csv(csv_path, pd.DataFrame(rows), "benchmark", record)
    frame = pd.DataFrame(rows)
    summary = frame.groupby(["d", "N"])["counting_over_rank"].agg(["median", "max", "count"])
    print(summary.to_string())
    print(f"wrote {csv_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
