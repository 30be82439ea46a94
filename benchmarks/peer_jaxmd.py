"""Peer benchmark: jax-md's FIRE on CPU, same start and same stopping rule as ours.

Runs in its own virtual environment (never the project's), e.g.

    python -m venv /tmp/jaxmd-venv && /tmp/jaxmd-venv/bin/pip install jax jax-md numpy
    /tmp/jaxmd-venv/bin/python benchmarks/peer_jaxmd.py --out results/benchmarks

and writes ``DIR/packings_peer.csv``, one CSV row per (d, N): seconds per FIRE iteration (float64, neighbour list
updated every step as jax-md recommends), iterations and seconds to the residual
max|F_i| / mean contact force <= tolerance (or the residual reached when the budget runs
out). ``benchmarks/bench_packings.py`` reads that file, when present, and reports our
FIRE's per-iteration time and time-to-tolerance against it, measured in its own run.
This script runs in jax-md's venv, without the jamming package, so it writes its CSV
itself, in the same layout as ``jamming.io.write_csv`` (``# key: value`` provenance lines).

The start is the one bench_packings uses: numpy default_rng(seed) uniform positions in
the box that puts the unscaled diameters at phi_J, diameters scaled to 1.03 phi_J.
Energy: jax-md's soft_sphere (U = eps/2 (1 - r/s)^2) with eps = 2, i.e. the paper's.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import platform
import time
from datetime import UTC, datetime

os.environ.setdefault("JAX_ENABLE_X64", "1")
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import numpy as np  # noqa: E402

PHI_J = {2: 0.84, 3: 0.64, 4: 0.46, 5: 0.31}


def start(d, n, seed=0, above=1.03):
    diam = np.where(np.arange(n) < n // 2, 1.0, 1.4) if d == 2 else np.ones(n)
    ball = math.pi ** (d / 2) / math.gamma(d / 2 + 1)
    vp = ball * np.mean((0.5 * diam) ** d)
    box = (n * vp / PHI_J[d]) ** (1 / d)
    rng = np.random.default_rng(seed)
    return rng.uniform(0, box, (n, d)), diam * above ** (1 / d), box


def run(d, n, tolerance, max_iterations, chunk, seed=0):
    import jax
    import jax.numpy as jnp
    from jax import lax
    from jax_md import energy, minimize, space

    jax.config.update("jax_enable_x64", True)
    x, diam, box = start(d, n, seed)
    displacement, shift = space.periodic(box)
    sigma = 0.5 * (diam[:, None] + diam[None, :])
    if d == 2:  # two species, small first (as in jamming.constants.base_diameters)
        species = jnp.array((np.arange(n) >= n // 2).astype(np.int32))
        sizes = np.array([diam[0], diam[-1]])
        kw = dict(species=species, sigma=jnp.array(0.5 * (sizes[:, None] + sizes[None, :])))
    else:
        kw = dict(sigma=float(diam[0]))
    neighbor_fn, energy_fn = energy.soft_sphere_neighbor_list(
        displacement,
        box,
        epsilon=2.0,
        alpha=2.0,
        dr_threshold=0.15,
        capacity_multiplier=1.5,
        fractional_coordinates=False,
        **kw,
    )
    R = jnp.array(x)
    nbrs = neighbor_fn.allocate(R)
    dt = 0.1 * float(diam.min())
    # jax-md's defaults are dt_start = 0.1, dt_max = 0.4 (diameter units): keep them
    init, apply = minimize.fire_descent(energy_fn, shift, dt_start=dt, dt_max=4 * dt)
    state = init(R, neighbor=nbrs)

    @jax.jit
    def steps(state, nbrs):
        def body(_, carry):
            state, nbrs = carry
            nbrs = nbrs.update(state.position)
            return apply(state, neighbor=nbrs), nbrs

        return lax.fori_loop(0, chunk, body, (state, nbrs))

    def residual(R):
        dr = np.asarray(R)[None, :, :] - np.asarray(R)[:, None, :]
        dr -= box * np.round(dr / box)
        r = np.sqrt((dr**2).sum(-1))
        np.fill_diagonal(r, np.inf)
        overlap = np.clip(1 - r / sigma, 0, None)
        f = 2 * overlap / sigma
        forces = ((f / r)[..., None] * dr).sum(0)  # dr[i, j] = x_j - x_i: force on j
        contacts = f[np.triu_indices(n, 1)]
        contacts = contacts[contacts > 0]
        return np.sqrt((forces**2).sum(1)).max() / contacts.mean()

    state, nbrs = steps(state, nbrs)  # compile
    jax.block_until_ready(state.position)
    state = init(R, neighbor=nbrs)
    its = 0
    res = residual(state.position)
    seconds = 0.0  # time in FIRE only (the O(N^2) residual check is not counted)
    while its < max_iterations and res > tolerance:
        t0 = time.perf_counter()
        state, nbrs = steps(state, nbrs)
        jax.block_until_ready(state.position)
        seconds += time.perf_counter() - t0
        its += chunk
        if nbrs.did_buffer_overflow:
            nbrs = neighbor_fn.allocate(state.position)
        res = residual(state.position)
    t_per = seconds / its
    return dict(
        d=d,
        N=n,
        seconds_per_iteration=t_per,
        iterations=its,
        seconds=seconds,
        residual=res,
        tolerance=tolerance,
        reached=bool(res <= tolerance),
    )


def main():
    parser = argparse.ArgumentParser(description="jax-md FIRE peer benchmark (CPU, float64)")
    parser.add_argument(
        "--out",
        default="results/benchmarks",
        help="folder of packings_peer.csv (default results/benchmarks)",
    )
    parser.add_argument("--cases", default="3:1024,2:1024,5:1024", help="d:N list")
    parser.add_argument("--tolerance", type=float, default=1e-10)
    parser.add_argument("--max-iterations", type=int, default=200_000)
    parser.add_argument("--chunk", type=int, default=500)
    args = parser.parse_args()
    rows = []
    for case in args.cases.split(","):
        d, n = (int(v) for v in case.split(":"))
        row = run(d, n, args.tolerance, args.max_iterations, args.chunk)
        print(row, flush=True)
        rows.append(row)
    if args.out.endswith(".csv"):
        parser.error(
            f"--out {args.out}: expected a folder (the file is <folder>/packings_peer.csv)"
        )
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "packings_peer.csv")
    tmp = f"{path}.tmp"
    with open(tmp, "w", newline="") as fh:
        fh.write("# jamming_kind: benchmark_peer\n")
        for key, value in provenance().items():
            fh.write(f"# {key}: {value}\n")
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, path)
    print(f"wrote {path}")


def provenance() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    record = {
        "peer": "jax-md FIRE (CPU, float64)",
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": platform.processor() or platform.machine(),
        "python": platform.python_version(),
    }
    for package in ("jax", "jaxlib", "jax-md", "numpy"):
        try:
            record[package] = version(package)
        except PackageNotFoundError:
            record[package] = "not installed"
    return record


if __name__ == "__main__":
    main()
