"""The refusal before allocation: the memory one job needs, and what this machine offers.

:func:`memory_need_mb` is a lower bound of the memory one job needs (the arrays it cannot
do without, the ``*_BYTES_*`` constants below, each with where it comes from), and
:func:`memory_limit` what this machine or job may use (the smallest of physical memory,
the cgroup limit a batch system sets, ``RLIMIT_AS``, and ``JAMMING_MAX_MEMORY_MB``). The
config validation (:func:`scene_memory_problems`) and the commands refuse a job whose
need exceeds the limit, with both numbers, before any work.

This module must not allocate what it estimates or run anything: it is arithmetic on the
config (keys a partial config lacks take the schema's defaults) and a look at what the
operating system reports.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

from jamming.cluster import _check, ladder_steps
from jamming.config import default

MB = 1024.0 * 1024.0

#: Interpreter, NumPy, SciPy, Numba and their compiled kernels: measured peak RSS of a
#: `jamming packings` job at N = 64 is 300-375 MB; 250 MB is below every measurement.
BASE_MEMORY_MB = 250.0

#: Lower bounds of what one job must hold, in bytes, by stage; each says where it comes from.
#: packings: bytes per particle and dimension (positions, the double-double low words,
#: velocities, forces, cell and neighbour lists). benchmarks/bench_memory.py measures the
#: peak RSS of `jamming packings` in its first 150 s (its first minimisation, whose arrays
#: every later step reuses): at N = 262144 and 524288, 452 and 535 MB (d = 2), 526 and
#: 773 MB (d = 3) in one run, 528, 655, 643 and 890 MB in another (how far a job gets in
#: 150 s on a shared machine varies). Above BASE_MEMORY_MB that is at least 230 bytes
#: per particle and dimension; the bound takes 200.
PACKINGS_BYTES_PER_PARTICLE_DIM = 200.0
#: localpressure: every step keeps its n_clusters local pressures (float64) and seeding
#: particles (int64) until the file is written: 16 bytes per cluster and step.
LOCALPRESSURE_BYTES_PER_CLUSTER_STEP = 16.0
#: angoricity: the samples of every series and step of one (d, N) at once (float64).
ANGORICITY_BYTES_PER_SAMPLE = 8.0
#: forcevolume (rare event): the population of n_particles points times the contact
#: rows, float64, in at least two arrays at once (X @ B^T and the proposal's).
FORCEVOLUME_BYTES_PER_PARTICLE_CONTACT = 16.0


def memory_need_mb(
    stage: str,
    d: int,
    N: int,
    config: Mapping[str, Any] | None = None,
    *,
    steps: int | None = None,
    n_series: int | None = None,
) -> float:
    """Lower bound of the memory one ``stage`` job of (d, N) needs, MB.

    ``config`` gives the stage's settings (missing keys: the schema's defaults);
    ``steps`` the ladder steps of the series (default: :func:`ladder_steps` of the
    config), ``n_series`` the series of an angoricity job (default: the config's seeds).
    Stages without a model of their own need :data:`BASE_MEMORY_MB`.
    """
    _check(d, N)
    config = config or {}

    def key(section: str, name: str):
        value = config.get(section, {}).get(name)
        return default(f"{section}.{name}") if value is None else value

    def ladder() -> int:
        if steps is not None:
            return int(steps)
        packing = {k: key("packing", k) for k in ("P_floor", "P_max", "n_per_decade", "P_start")}
        return ladder_steps(d, N, packing)

    need = 0.0
    if stage == "packings":
        need = PACKINGS_BYTES_PER_PARTICLE_DIM * float(N) * d
    elif stage == "localpressure":
        need = LOCALPRESSURE_BYTES_PER_CLUSTER_STEP * float(key("localpressure", "n_clusters"))
        need *= ladder()
    elif stage == "angoricity":
        series = n_series if n_series is not None else len(config.get("seeds") or [0])
        need = ANGORICITY_BYTES_PER_SAMPLE * float(key("localpressure", "n_clusters"))
        need *= ladder() * series
    elif stage == "forcevolume":
        contacts = d * N / 2.0 + float(key("forcevolume", "max_delta_z"))
        need = FORCEVOLUME_BYTES_PER_PARTICLE_CONTACT * float(key("forcevolume", "n_particles"))
        need *= contacts
    return BASE_MEMORY_MB + need / MB


#: The config key that sets the memory of each modelled stage (named in refusals).
MEMORY_KEYS = {
    "packings": "systems[{index}].N",
    "localpressure": "localpressure.n_clusters",
    "angoricity": "localpressure.n_clusters",
    "forcevolume": "forcevolume.n_particles",
}


def _cgroup_limit_bytes() -> float:
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            with open(path) as fh:
                raw = fh.read().strip()
        except OSError:
            continue
        if raw.isdigit() and int(raw) < 2**60:
            return float(raw)
    return math.inf


def memory_limit() -> tuple[float, str]:
    """(MB a job may use here, where the number comes from).

    ``JAMMING_MAX_MEMORY_MB`` when set (e.g. the memory of a cluster's compute nodes,
    on a login node), else the smallest of the physical memory, the cgroup limit (a
    batch job's allocation) and ``RLIMIT_AS``.
    """
    raw = os.environ.get("JAMMING_MAX_MEMORY_MB", "")
    if raw:
        try:
            value = float(raw)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"JAMMING_MAX_MEMORY_MB={raw!r}: expected a positive number of MB")
        return value, f"JAMMING_MAX_MEMORY_MB={raw}"
    found: list[tuple[float, str]] = []
    try:
        found.append(
            (os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / MB, "physical memory")
        )
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        pass
    cgroup = _cgroup_limit_bytes()
    if math.isfinite(cgroup):
        found.append((cgroup / MB, "the cgroup memory limit"))
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        if soft != resource.RLIM_INFINITY:
            found.append((soft / MB, "RLIMIT_AS (ulimit -v)"))
    except (ImportError, ValueError, OSError):  # pragma: no cover - not POSIX
        pass
    if not found:  # pragma: no cover
        return math.inf, "no limit known"
    return min(found)


def format_mb(mb: float) -> str:
    """'512 MB', '3.4 GB', '1.2 TB'."""
    if mb >= 1024.0**2:
        return f"{mb / 1024.0**2:.3g} TB"
    if mb >= 1024.0:
        return f"{mb / 1024.0:.3g} GB"
    return f"{mb:.0f} MB"


def scene_memory_problems(config: Mapping[str, Any]) -> Sequence[tuple[str, str, float]]:
    """(config key, what, MB) of every job of a validated scene whose need exceeds the limit."""
    limit, _ = memory_limit()
    problems = []
    seeds = len(config.get("seeds") or [0])
    for index, system in enumerate(config["systems"]):
        d, N = int(system["d"]), int(system["N"])
        for stage, key in MEMORY_KEYS.items():
            need = memory_need_mb(stage, d, N, config, n_series=seeds)
            if need > limit:
                what = f"one {stage} job of (d={d}, N={N})"
                problems.append((key.format(index=index), what, need))
    return problems
