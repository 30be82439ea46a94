"""Speed of the local-pressure sampling: N = 4096, d = 5, 10^4 clusters of m + 1 = 51.

Goal (issue 6): under 1 s per packing. The packing is random positions at phi = 0.33 with
unit diameters (overlapping, so every particle has contacts; speed does not depend on the
packing being minimised). Timed, medians of ``--repeats`` (single thread):

- ``contacts+moments``: jamming.packings.contacts.find_contacts and the per-particle g_i,
- ``clusters``: the periodic cKDTree neighbour query and the cluster sums,
- ``total``: jamming.localpressure.local_pressures (both of the above),
- baseline ``brute_force``: all-pairs minimum-image distances + argpartition per centre
  (NumPy), measured on 200 centres and scaled to the same number of distinct centres.

Writes ``DIR/localpressure.csv`` (with provenance) and ``DIR/localpressure.{png,pdf}``
(``--out DIR``, default results/benchmarks). ``--quick`` uses N = 1024 and 3 repeats.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from jamming import io
from jamming.localpressure import (
    cluster_force_moments,
    cluster_members,
    draw_centers,
    local_pressures,
    particle_force_moments,
)
from jamming.packings.space import minimum_image


def random_packing(n, d, phi, rng):
    vp = math.pi ** (d / 2) / math.gamma(d / 2 + 1) * 0.5**d
    box = (n * vp / phi) ** (1 / d)
    return rng.uniform(0, box, (n, d)), np.ones(n), box


def brute_force(pos, box, centers, g, m):
    out = np.empty(len(centers))
    for a, c in enumerate(centers):
        sep = minimum_image(pos - pos[c], box)
        r2 = np.einsum("ij,ij->i", sep, sep)
        out[a] = g[np.argpartition(r2, m)[: m + 1]].sum()
    return out


def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument(
        "--out", default="results/benchmarks", help="output folder (default: %(default)s)"
    )
    args = parser.parse_args(argv)
    n, d, m, n_clusters = (1024, 5, 50, 10_000) if args.quick else (4096, 5, 50, 10_000)
    repeats = 3 if args.quick else 7
    rng = np.random.default_rng(0)
    pos, diam, box = random_packing(n, d, 0.33, rng)
    centers = draw_centers(n, n_clusters, rng)
    unique = np.unique(centers)
    g = particle_force_moments(pos, diam, box)
    rows = [
        ("contacts+moments", median_time(lambda: particle_force_moments(pos, diam, box), repeats)),
        (
            "clusters",
            median_time(
                lambda: cluster_force_moments(g, cluster_members(pos, box, unique, m)), repeats
            ),
        ),
        ("total", median_time(lambda: local_pressures(pos, diam, box, m, 0.33, centers), repeats)),
    ]
    sub = unique[:200]
    # Check the two agree before timing the baseline.
    ref = brute_force(pos, box, sub, g, m)
    got = cluster_force_moments(g, cluster_members(pos, box, sub, m))
    assert np.allclose(ref, got, rtol=1e-12), "brute force and cKDTree clusters disagree"
    t_sub = median_time(lambda: brute_force(pos, box, sub, g, m), max(1, repeats // 2))
    rows.append(("brute_force (scaled)", t_sub * unique.size / sub.size))
    frame = pd.DataFrame(rows, columns=["part", "seconds_median"])
    frame["N"], frame["d"], frame["m"], frame["n_clusters"] = n, d, m, n_clusters
    frame["distinct_centres"] = unique.size
    frame["repeats"] = repeats
    total = frame.loc[frame.part == "total", "seconds_median"].item()
    base = frame.loc[frame.part == "brute_force (scaled)", "seconds_median"].item()
    frame["speedup_vs_brute_force"] = base / frame["seconds_median"]
    print(frame.to_string(index=False))
    print(
        f"total {total:.3f} s for {n_clusters} clusters (N={n}, d={d}, m={m}); goal < 1 s;"
        f" {base / total:.1f}x faster than brute force"
    )
    out = Path(args.out)
    io.write_csv(
        out / "localpressure.csv",
        frame,
        "benchmark",
        io.provenance(None, 0, benchmark="localpressure", quick=args.quick),
    )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.2), constrained_layout=True)
    ax.barh(frame["part"], frame["seconds_median"], color=["C0", "C0", "C1", "C7"])
    ax.axvline(1.0, color="r", ls="--", lw=1, label="goal: 1 s")
    ax.set_xscale("log")
    ax.set_xlabel("seconds (median, one thread)")
    ax.set_title(f"local pressures: N={n}, d={d}, m={m}, {n_clusters} clusters", fontsize=9)
    ax.legend(fontsize=8)
    for ext in ("png", "pdf"):
        fig.savefig(out / f"localpressure.{ext}", dpi=150)
    plt.close(fig)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
