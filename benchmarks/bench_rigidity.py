"""Benchmark of the rigidity stage: the routes to the counting and the SSS basis side by
side on the same networks, written to ``DIR/rigidity.csv`` (with provenance) and a chart
``DIR/rigidity.png`` (+ ``.pdf``), ``--out DIR`` (default results/benchmarks).

Routes (``route`` column): ``dense`` (full SVD, the reference, where d N <= the dense
limit), ``multifrontal`` and ``superlu`` (the sparse route with either factor of K,
``jamming.rigidity.kernel.FACTORIZATIONS``), each with the basis (``basis`` True: counting,
singular values and F) and without (counting and singular values only, what a step above
``sss_max_delta_z`` costs). Measured alternatives that are not routes of the package:
``cholmod`` (CHOLMOD through the ``cholespy`` wheel, run only where it is importable; the
factor alone, ``basis`` False) and ``cg_jacobi`` (one conjugate-gradient solve of K x = b to
1e-12 with a block-Jacobi preconditioner: an iterative projector needs 3 (Delta Z + 5) of
them). ``part`` = ``fill`` rows give nnz(L) and the flops of a Cholesky of K for several
orderings (symbolic, exact): ``nd_geometric`` (the multifrontal route's), ``nd_bfs`` (its
fallback without positions), ``mmd`` (SuperLU's) and ``rcm``.

Networks (``source``): ``pruned`` (random positions at phi_J + 0.02, L-BFGS minimised, then
every diameter shrunk by one factor until Delta Z hits the target: jammed-like, not force
balanced, so the f* checks do not apply; cached in ``DIR/rigidity_networks/``) and
``ladder:<file>:k`` (steps of real packings series given with ``--ladder``; the f* checks
apply). Each measurement runs in a fresh subprocess (spawn) that reports CPU seconds
(``time.process_time``, median of its repeats) and its peak resident memory (ru_maxrss,
includes the ~150 MB interpreter baseline). Accuracy: ||R^T F||_2, max |F^T F - I|, the
projector distance to the dense basis (else to the SuperLU one: ``span_reference``) and the
largest relative difference of the singular values to the same reference.

Run: ``python benchmarks/bench_rigidity.py --quick`` (a few minutes) or without it (about
an hour on one core: d = 2..5, N = 256..4096). The CSV is rewritten after every row, so an
interrupted run keeps what it measured.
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


def pruned_network(d, n, target, cache):
    """(positions, diameters, box) pruned to Delta Z = target (or the next rigid 2^k target)."""
    from jamming import rigidity as rg

    positions, base, box = minimised_packing(d, n, seed=0, cache=cache)
    for attempt in (target, 2 * target, 4 * target):
        path = cache / f"d{d}_N{n}_seed0_dz{attempt}.npy"
        if path.exists():
            return positions, np.load(path), box
        try:
            trial = shrink_to_delta_z(positions, base, box, attempt, lowest=0.8)
        except ValueError as exc:
            print(f"skip d={d} N={n} dZ={attempt}: {exc}", flush=True)
            continue
        if rg.analyze(positions, trial, box, basis=False, method="sparse").counting_ok:
            np.save(path, trial)
            return positions, trial, box
        print(f"d={d} N={n}: pruned network at Delta Z = {attempt} is floppy", flush=True)
    return None


# --------------------------------------------------------------------------- symbolic fill


def _fill_counts(n, indptr, indices):
    """Column counts of the Cholesky factor of a symmetric pattern (row-subtree walk)."""
    parent = -np.ones(n, np.int64)
    ancestor = -np.ones(n, np.int64)
    for j in range(n):
        for q in range(indptr[j], indptr[j + 1]):
            i = indices[q]
            while i != -1 and i < j:
                following = ancestor[i]
                ancestor[i] = j
                if following == -1:
                    parent[i] = j
                i = following
    counts = np.ones(n, np.int64)
    mark = -np.ones(n, np.int64)
    for j in range(n):
        mark[j] = j
        for q in range(indptr[j], indptr[j + 1]):
            i = indices[q]
            while i < j and mark[i] != j:
                counts[i] += 1
                mark[i] = j
                i = parent[i]
    return counts


def symbolic_fill(K, order):
    """(nnz(L), flops) of a Cholesky of K eliminated in ``order`` (exact, structural)."""
    import numba
    import scipy.sparse as sp

    counts_kernel = numba.njit(cache=True)(_fill_counts)
    A = sp.csc_matrix(K)[order][:, order]
    A = sp.csc_matrix((np.ones(A.nnz, np.int8), A.indices, A.indptr), shape=A.shape)
    A.sort_indices()
    counts = counts_kernel(
        A.shape[0], A.indptr.astype(np.int64), A.indices.astype(np.int64)
    ).astype(float)
    return float(counts.sum()), float(np.sum(counts**2))


# --------------------------------------------------------------------------- one measurement


class _Cholmod:
    """CHOLMOD through cholespy (measured alternative, not a route of the package)."""

    def __init__(self, K):
        import cholespy

        K = K.tocsc()
        self._solver = cholespy.CholeskySolverD(
            K.shape[0],
            K.indptr.astype(np.int32).copy(),  # cholespy sorts its inputs in place
            K.indices.astype(np.int32).copy(),
            K.data.copy(),
            cholespy.MatrixType.CSC,
        )

    def solve(self, B):
        B = np.ascontiguousarray(B, dtype=np.float64)
        X = np.zeros_like(B)
        self._solver.solve(B, X)
        return X


def _cg_jacobi(R, d, rng):
    """One preconditioned CG solve of K x = b to 1e-12: (iterations, relative residual)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    Rp = R[:, d:].tocsc()
    K = (Rp.T @ Rp).tocsr()
    n = K.shape[0]
    blocks = np.linalg.inv(np.stack([K[i : i + d, i : i + d].toarray() for i in range(0, n, d)]))
    M = sp.block_diag(list(blocks), format="csr")
    b = rng.standard_normal(n)
    count = [0]

    def callback(_):
        count[0] += 1

    x, _ = spla.cg(K, b, rtol=1e-12, maxiter=20 * n, M=M, callback=callback)
    return count[0], float(np.linalg.norm(K @ x - b) / np.linalg.norm(b))


def _measure(queue, positions, diameters, box, route, basis, repeats, keep):
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from jamming import rigidity as rg
    from jamming.rigidity import kernel

    cpu, wall, result, extra = [], [], None, {}
    rng = np.random.default_rng(0)
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        if route in ("dense", "multifrontal", "superlu"):
            result = rg.analyze(
                positions,
                diameters,
                box,
                basis=basis,
                method="dense" if route == "dense" else "sparse",
                factorization="superlu" if route == "superlu" else "multifrontal",
            )
        else:
            net = rg.contact_network(positions, diameters, box)
            R = rg.rigidity_matrix(net.pairs, net.normals, net.stable)
            d = positions.shape[1]
            if route == "cholmod":
                Rp = R[:, d:].tocsc()
                solver = _Cholmod((Rp.T @ Rp).tocsc())
                values, _ = kernel.smallest_singular(
                    R, solver, d, 10, rng, kernel.RANK_RTOL, 4.0 * math.sqrt(d)
                )
                extra = dict(sigma_min=float(values[0]), counting_ok=True)
            else:
                iterations, residual = _cg_jacobi(R, d, rng)
                extra = dict(cg_iterations=iterations, cg_residual=residual)
        cpu.append(time.process_time() - start_cpu)
        wall.append(time.perf_counter() - start)
    out = dict(
        cpu_seconds=float(np.median(cpu)),
        seconds=float(np.median(wall)),
        repeats=repeats,
        peak_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        **extra,
    )
    if result is not None:
        c = result.checks
        out.update(
            n_stable=result.n_stable,
            n_contacts=result.n_contacts,
            delta_z=result.delta_z,
            counting_ok=result.counting_ok,
            flag=result.flag,
            sigma_min=result.sigma_min,
            sss_gap=result.sss_gap,
            sss_residual=c.get("sss_residual", math.nan),
            orthonormality_error=c.get("orthonormality_error", math.nan),
            force_balance=c.get("force_balance", math.nan),
            span_error=c.get("span_error", math.nan),
            singular_values=result.singular_values,
            sss=result.sss if keep else None,
        )
    queue.put(out)


def measure(positions, diameters, box, route, basis, repeats, keep=False, timeout=3600):
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    args = (queue, positions, diameters, box, route, basis, repeats, keep)
    proc = ctx.Process(target=_measure, args=args)
    proc.start()
    import queue as queues

    waited = 0.0
    while True:  # a child that dies (an error, the OOM killer) must not hang the run
        try:
            out = queue.get(timeout=10)
            break
        except queues.Empty:
            waited += 10
            if not proc.is_alive() or waited > timeout:
                proc.kill()
                raise RuntimeError(
                    f"{route} measurement died (exit code {proc.exitcode})"
                ) from None
    proc.join()
    return out


def fill_rows(positions, diameters, box):
    """nnz(L) and flops of K's Cholesky under each ordering (symbolic)."""
    import scipy.sparse.linalg as spla
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    from jamming import rigidity as rg
    from jamming.linalg.ordering import nested_dissection, particle_graph

    net = rg.contact_network(positions, diameters, box)
    R = rg.rigidity_matrix(net.pairs, net.normals, net.stable)
    d = positions.shape[1]
    Rp = R[:, d:].tocsc()
    K = (Rp.T @ Rp).tocsc()
    column = np.cumsum(net.stable) - 1
    graph = particle_graph(column[net.pairs], int(net.stable.sum()))
    coords = np.mod(positions[net.stable], box)
    orders = {}
    for name, dissection in (
        ("nd_geometric", nested_dissection(graph, coords, box)),
        ("nd_bfs", nested_dissection(graph)),
    ):
        dofs = (dissection.order[:, None] * d + np.arange(d)).ravel()
        orders[name] = dofs[dofs >= d] - d
    orders["rcm"] = reverse_cuthill_mckee(K, symmetric_mode=True)
    lu = spla.splu(
        K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
    )
    orders["mmd"] = np.argsort(lu.perm_c)
    del lu
    rows = []
    for name, order in orders.items():
        nnz, flops = symbolic_fill(K, order)
        rows.append(dict(ordering=name, nnz_L=nnz, flops=flops, n_dofs=K.shape[0]))
    return rows


# --------------------------------------------------------------------------- main


def ladder_steps(paths, per_file=2):
    """(label, positions, diameters, box) of the lowest-Delta Z steps of packings series."""
    from jamming.packings.series import load_series

    for path in paths:
        series = load_series(path)
        table = series.table[series.table["delta_z"] >= 0].sort_values("delta_z")
        loader = getattr(series, "packing_extended", series.packing)
        for k in table["k"].to_numpy()[:per_file]:
            positions, diameters, box = loader(int(k))
            yield (
                f"ladder:{Path(path).parent.name}/{Path(path).stem}:k{int(k)}",
                positions,
                diameters,
                box,
            )


def fit_rows(frame) -> list[dict]:
    """``part`` = ``fit`` rows: cpu_seconds ~ N^a and peak_mb ~ N^b per (d, route, basis),
    least squares in log-log over the pruned networks (at least 3 N values)."""
    rows = []
    routes = frame[(frame["part"] == "route") & (frame["source"] == "pruned")]
    for (d, route, basis), sub in routes.groupby(["d", "route", "basis"]):
        sub = sub.groupby("N")[["cpu_seconds", "peak_mb"]].median().reset_index()
        if len(sub) < 3:
            continue
        logn = np.log(sub["N"].to_numpy(float))
        a = np.polyfit(logn, np.log(sub["cpu_seconds"].to_numpy(float)), 1)[0]
        b = np.polyfit(logn, np.log(sub["peak_mb"].to_numpy(float)), 1)[0]
        rows.append(
            dict(
                part="fit",
                source="pruned",
                d=d,
                route=route,
                basis=bool(basis),
                N=int(sub["N"].max()),
                cpu_exponent=float(a),
                memory_exponent=float(b),
                n_points=len(sub),
            )
        )
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small grid, a few minutes")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--dims", type=int, nargs="*", default=None, help="only these d")
    parser.add_argument("--sizes", type=int, nargs="*", default=None, help="only these N")
    parser.add_argument(
        "--dense-max-columns", type=int, default=3200, help="dense SVD only up to d N columns"
    )
    parser.add_argument(
        "--superlu-max-columns",
        type=int,
        default=None,
        help="skip SuperLU above this many columns (default: no limit)",
    )
    parser.add_argument(
        "--ladder", type=Path, nargs="*", default=[], help="packings series files to add"
    )
    parser.add_argument("--no-fill", action="store_true", help="skip the symbolic fill rows")
    parser.add_argument(
        "--refit",
        action="store_true",
        help="only recompute the fit rows of an existing DIR/rigidity.csv (and its chart)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results/benchmarks"),
        help="output folder: DIR/rigidity.csv and .png/.pdf (default: %(default)s)",
    )
    args = parser.parse_args(argv)
    if args.out.suffix == ".csv":
        parser.error(f"--out {args.out}: expected a folder (files <folder>/rigidity.csv, .png)")
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    for path in args.ladder:
        if not path.exists():
            parser.error(f"--ladder {path}: no such packings series file")
    csv_path = args.out / "rigidity.csv"

    import importlib.util

    import pandas as pd

    from jamming import rigidity as rg
    from jamming.io import provenance, write_csv

    if args.refit:
        from jamming.io import read_csv

        frame, old_record = read_csv(csv_path, "benchmark")
        frame = frame[frame["part"] != "fit"]
        frame = pd.concat([frame, pd.DataFrame(fit_rows(frame))], ignore_index=True)
        record = provenance(None, 0, benchmark="rigidity", quick=old_record.get("quick", "false"))
        write_csv(csv_path, frame, "benchmark", record)
        chart(frame, csv_path.with_suffix(".png"))
        print(frame[frame["part"] == "fit"].to_string())
        return 0
    if args.quick:
        grid = [(3, 256, 20), (5, 256, 20), (3, 1024, 20)]
    else:  # the paper's corner first, then the sets for the N-exponent per d
        grid = [(5, 4096, 20)] + [
            (d, n, 20) for d in (5, 3, 4, 2) for n in (256, 1024, 4096) if (d, n) != (5, 4096)
        ]
    if args.dims:
        grid = [g for g in grid if g[0] in args.dims]
    if args.sizes:
        grid = [g for g in grid if g[1] in args.sizes]
    have_cholmod = importlib.util.find_spec("cholespy") is not None
    cache = args.out / "rigidity_networks"
    rows: list[dict] = []
    record = provenance(None, 0, benchmark="rigidity", quick=bool(args.quick))

    def flush():
        frame = pd.DataFrame(rows)
        write_csv(csv_path, frame, "benchmark", record)
        chart(frame, csv_path.with_suffix(".png"))

    def add(source, d, n, target, route, basis, m, reference=None, ref_name=""):
        row = dict(part="route", source=source, d=d, N=n, target_delta_z=target, route=route)
        row["basis"] = bool(basis)
        row.update({k: v for k, v in m.items() if k not in ("singular_values", "sss")})
        if reference is not None and m.get("sss") is not None and reference.get("sss") is not None:
            row["span_distance"] = rg.span_distance(m["sss"], reference["sss"])
            row["span_reference"] = ref_name
        if reference is not None and "singular_values" in m and m["singular_values"].size:
            ref_sv = reference["singular_values"]
            size = min(ref_sv.size, m["singular_values"].size)
            row["sv_rel_diff"] = float(
                np.max(np.abs(m["singular_values"][:size] / ref_sv[:size] - 1))
            )
        rows.append(row)
        print(
            f"{source:>28s} d={d} N={n:5d} {route:12s} basis={basis!s:5s}"
            f" cpu {m['cpu_seconds']:8.2f}s {m['peak_mb']:7.0f}MB"
            f" res={m.get('sss_residual', math.nan):.1e} span={row.get('span_distance', math.nan):.1e}"
            f" sv={row.get('sv_rel_diff', math.nan):.1e} ok={m.get('counting_ok')}",
            flush=True,
        )
        flush()

    networks = []
    for d, n, target in grid:
        made = pruned_network(d, n, target, cache)
        if made is not None:
            networks.append(("pruned", d, n, target, *made))
    for label, positions, diameters, box in ladder_steps(args.ladder):
        networks.append((label, positions.shape[1], len(positions), -1, positions, diameters, box))

    for source, d, n, target, positions, diameters, box in networks:
        cols = d * n
        repeats = args.repeats if cols <= 8192 else min(args.repeats, 2)
        runs = {}
        if cols <= args.dense_max_columns:
            runs["dense"] = measure(positions, diameters, box, "dense", True, 1, keep=True)
        if args.superlu_max_columns is None or cols <= args.superlu_max_columns:
            runs["superlu"] = measure(
                positions, diameters, box, "superlu", True, 1 if cols > 8192 else repeats, True
            )
        runs["multifrontal"] = measure(
            positions, diameters, box, "multifrontal", True, repeats, True
        )
        reference_name = "dense" if "dense" in runs else "superlu" if "superlu" in runs else ""
        reference = runs.get(reference_name)
        for route, m in runs.items():
            add(
                source,
                d,
                n,
                target,
                route,
                True,
                m,
                None if route == reference_name else reference,
                reference_name,
            )
        for route in ("multifrontal", "superlu"):
            if route in runs:
                m = measure(
                    positions,
                    diameters,
                    box,
                    route,
                    False,
                    1 if route == "superlu" and cols > 8192 else repeats,
                )
                add(source, d, n, target, route, False, m)
        if source == "pruned" and n >= 1024:
            add(
                source,
                d,
                n,
                target,
                "cg_jacobi",
                False,
                measure(positions, diameters, box, "cg_jacobi", False, 1),
            )
            if have_cholmod:
                add(
                    source,
                    d,
                    n,
                    target,
                    "cholmod",
                    False,
                    measure(positions, diameters, box, "cholmod", False, 1),
                )
        if source == "pruned" and n == 4096 and not args.no_fill:
            for fill in fill_rows(positions, diameters, box):
                rows.append(
                    dict(part="fill", source=source, d=d, N=n, target_delta_z=target, **fill)
                )
                print(f"fill d={d} N={n} {fill}", flush=True)
            flush()
    rows.extend(fit_rows(pd.DataFrame(rows)))
    flush()
    print(f"wrote {csv_path} and {csv_path.with_suffix('.png')} (.pdf)")
    return 0


def chart(frame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    routes = frame[(frame.get("part") == "route") & (frame["source"] == "pruned")]
    colors = {2: "C0", 3: "C1", 4: "C2", 5: "C3"}
    styles = {"multifrontal": "-", "superlu": "--", "dense": ":", "cholmod": "-.", "cg_jacobi": ""}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for (d, route, basis), sub in routes.groupby(["d", "route", "basis"]):
        if route == "cg_jacobi" or not basis and route not in ("multifrontal", "cholmod"):
            continue
        sub = sub.sort_values("N")
        style = dict(
            color=colors.get(d, "k"),
            ls=styles.get(route, "-"),
            marker="o" if basis else "x",
            label=f"{route}{'' if basis else ' (counting)'} d={d}",
        )
        axes[0].plot(sub["N"], sub["cpu_seconds"], **style)
        axes[1].plot(sub["N"], sub["peak_mb"], **style)
    for ax, label in zip(axes, ["CPU seconds per step (median)", "peak RSS (MB)"], strict=True):
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xlabel("N")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].axhline(10, color="grey", lw=0.8)
    axes[0].legend(fontsize=6, ncol=2)
    fig.suptitle("Rigidity per step: multifrontal (solid), SuperLU (dashed), dense SVD (dotted)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    fig.savefig(path.with_suffix(".pdf"))
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
