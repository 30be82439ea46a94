"""Memory of a `jamming packings` job against the lower bound the refusals use.

The command line and the config validation refuse a job whose memory need exceeds what
the machine offers (:func:`jamming.memory.memory_need_mb`). For the packings stage the
need is ``BASE_MEMORY_MB + PACKINGS_BYTES_PER_PARTICLE_DIM * N * d``; this benchmark
measures the real thing: each (d, N) job runs for ``--seconds`` (long enough to be in its
first minimisation, whose arrays are those of every later step), its peak resident set
(VmHWM) is sampled every 0.5 s, then it is stopped. ``bytes_per_particle_dim`` is the
peak above ``BASE_MEMORY_MB`` per particle and dimension; the bound must stay below
every measured peak, or a job that would fit is refused (exit status 1 if not).

Writes ``DIR/memory.csv`` (d, N, seconds, peak_mb, bound_mb, bytes_per_particle_dim,
the bound's coefficient, bound_below_peak) with provenance and ``DIR/memory.{png,pdf}`` (``--out DIR``, default
results/benchmarks). ``--quick``: N = 65536 and 131072 for 30 s each.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from jamming import io
from jamming.memory import BASE_MEMORY_MB, MB, PACKINGS_BYTES_PER_PARTICLE_DIM, memory_need_mb

JAMMING = Path(sys.executable).parent / "jamming"


def peak_rss_mb(d: int, N: int, seconds: float) -> float:
    """Largest VmHWM of `jamming packings --d d --N N` within ``seconds``, MB."""
    with tempfile.TemporaryDirectory() as tmp:
        job = subprocess.Popen(
            [str(JAMMING), "packings", "--d", str(d), "--N", str(N), "--seed", "0",
             "--out", f"{tmp}/s.h5"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        peak, start = 0.0, time.monotonic()
        while time.monotonic() - start < seconds and job.poll() is None:
            try:
                with open(f"/proc/{job.pid}/status") as fh:
                    for line in fh:
                        if line.startswith("VmHWM"):
                            peak = max(peak, int(line.split()[1]) / 1024.0)
            except OSError:
                pass
            time.sleep(0.5)
        job.kill()
        job.wait()
    return peak


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--seconds", type=float, default=None)
    args = parser.parse_args(argv)
    sizes = (65536, 131072) if args.quick else (262144, 524288)
    seconds = args.seconds or (30.0 if args.quick else 150.0)
    rows = []
    for d in (2, 3):
        for N in sizes:
            peak = peak_rss_mb(d, N, seconds)
            rows.append(
                {"d": d, "N": N, "seconds": seconds, "peak_mb": peak,
                 "bound_mb": memory_need_mb("packings", d, N)}
            )  # fmt: skip
            print(rows[-1], flush=True)
    frame = pd.DataFrame(rows)
    above = (frame["peak_mb"] - BASE_MEMORY_MB) * MB
    frame["bytes_per_particle_dim"] = above / (frame["N"] * frame["d"])
    frame["bound_bytes_per_particle_dim"] = PACKINGS_BYTES_PER_PARTICLE_DIM
    frame["bound_below_peak"] = frame["bound_mb"] <= frame["peak_mb"]
    record = io.provenance(None, 0, benchmark="memory", quick=str(args.quick))
    io.write_csv(args.out / "memory.csv", frame, "benchmark", record)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 3.2))
    for d, group in frame.groupby("d"):
        ax.plot(group.N, group.peak_mb, "o-", label=f"measured peak, d={d}")
        ax.plot(group.N, group.bound_mb, "k--" if d == 2 else "k:", label=f"bound, d={d}")
    ax.set_xlabel("N")
    ax.set_ylabel("memory (MB)")
    ax.set_title(f"jamming packings, first {seconds:.0f} s", loc="left")
    ax.legend(frameon=False, fontsize=7)
    fig.tight_layout()
    for fmt in ("png", "pdf"):
        with io.atomic_path(args.out / f"memory.{fmt}", suffix=f".{fmt}") as tmp:
            fig.savefig(tmp, format=fmt, dpi=120)
    print(frame.to_string(index=False))
    return 0 if frame["bound_below_peak"].all() else 1


if __name__ == "__main__":
    sys.exit(main())
