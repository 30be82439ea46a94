"""What each workflow job asks a cluster for: memory, walltime, and a scene's total cost.

The workflow's rules call these estimates (through the helpers in
``workflow/rules/common.smk``) for their ``resources:``, so that with the SLURM profile
(``profiles/slurm``) a job of a big (d, N) asks for more than a tiny one, and a retried
job (attempt 2, 3, ...) asks for more again. A job that still runs into the walltime is
not lost: the long stages checkpoint and resume, so the retry continues.

The cost of a per-series job is (number of ladder steps it handles) x (seconds per step),
with seconds per step = ``t0 * (N / 256) ** n_exponent * d_factor ** (d - 3)``. The step
counts follow from the scene and the paper's Delta Z = B(d) N sqrt(P) (the ladder ends
where Delta Z reaches 0, the force volume runs where Delta Z <= ``max_delta_z``); the
per-step coefficients are in :data:`STAGE_COSTS` with where each number comes from.
Requests are the estimate times :data:`SAFETY`, plus a start-up allowance.

The second half is the refusal before allocation: :func:`memory_need_mb` is a lower
bound of the memory one job needs (the arrays it cannot do without, see
:data:`MEMORY_NEEDS`), and :func:`memory_limit` what this machine or job may use (the
smallest of physical memory, the cgroup limit a batch system sets, ``RLIMIT_AS``, and
``JAMMING_MAX_MEMORY_MB``). The config validation and the commands refuse a job whose
need exceeds the limit, with both numbers, before any work.

This module must not run, read or schedule anything: it is arithmetic on the config
(keys a partial config lacks take the schema's defaults) and, for the limit, a look at
what the operating system reports.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from jamming.config import default

#: Delta Z = B(d) N sqrt(P), the paper's thermodynamic-limit fit (d = 2..5).
B_DELTA_Z = {2: 2.1, 3: 6.0, 4: 12.5, 5: 23.0}

#: Requested walltime and memory = estimate x SAFETY (the estimates are rough).
SAFETY = 2.0

#: Minutes every job gets on top (Python start-up, Numba compilation, file I/O).
STARTUP_MINUTES = 5

#: Longest walltime asked for, minutes; a typical cluster limit. Override with the
#: environment variable JAMMING_MAX_RUNTIME_MIN (e.g. 2880 where 48 h are allowed).
DEFAULT_MAX_RUNTIME_MIN = 1440


@dataclass(frozen=True)
class StageCost:
    """Per-step cost model of one stage; ``steps`` is 'ladder', 'small_dz' or 'none'.

    ``t0``: seconds per step at d = 3, N = 256; ``fixed_minutes``: work per job that does
    not scale with steps; ``mem_base_mb`` + ``mem_per_particle_mb`` x N x d: memory.
    ``basis`` says where the numbers come from.
    """

    steps: str
    t0: float
    n_exponent: float
    d_factor: float
    fixed_minutes: float
    mem_base_mb: float
    mem_per_particle_mb: float
    basis: str


STAGE_COSTS: dict[str, StageCost] = {
    "packings": StageCost(
        "ladder",
        0.3,
        1.5,
        2.5,
        0.0,
        1000.0,
        0.25,
        "benchmarks/bench_packings.py: 0.27 s per ladder step at d=3, N=256 and 0.05 s at "
        "d=2 (one core); FIRE cost per iteration ~N (measured to N=1024) times iterations "
        "~N^0.5 (assumed, near jamming); x2.5 per dimension (d=2 -> 3: x5, d=3 -> 4 at N=64: x1.9)",
    ),
    "rigidity": StageCost(
        "ladder",
        0.016,
        2.0,
        4.5,
        0.0,
        1000.0,
        0.1,
        "benchmarks/bench_rigidity.py (sparse route, N=4096): 1, 4, 32, 90 s per step for "
        "d=2..5, ~N^2 (fill of the SuperLU factor)",
    ),
    "forcevolume": StageCost(
        "small_dz",
        10.0,
        1.0,
        1.5,
        0.0,
        1500.0,
        0.1,
        "docs/science.md section 8: row reduction 1-30 s for 20000 rows, rare-event about "
        "1-4 s per run at k <= 12 (x n_runs = 4), growing with k and the contact count ~dN "
        "(no benchmark on real series at k ~ 100 yet)",
    ),
    "localpressure": StageCost(
        "ladder",
        0.2,
        1.0,
        1.5,
        0.0,
        1000.0,
        0.05,
        "k-nearest-neighbour clusters per step, linear in N (estimate)",
    ),
    "angoricity": StageCost(
        "none",
        0.0,
        0.0,
        1.0,
        20.0,
        2000.0,
        0.0,
        "bootstrap over whole series of one (d, N) (estimate)",
    ),
    "scaling": StageCost("none", 0.0, 0.0, 1.0, 10.0, 2000.0, 0.0, "fits of tables (estimate)"),
    "figures": StageCost("none", 0.0, 0.0, 1.0, 10.0, 4000.0, 0.0, "matplotlib (estimate)"),
}


def max_runtime_minutes() -> int:
    """The walltime cap in minutes (JAMMING_MAX_RUNTIME_MIN or 24 h)."""
    raw = os.environ.get("JAMMING_MAX_RUNTIME_MIN", "")
    if not raw:
        return DEFAULT_MAX_RUNTIME_MIN
    try:
        value = int(raw)
    except ValueError:
        raise ValueError(
            f"JAMMING_MAX_RUNTIME_MIN={raw!r}: expected whole minutes, e.g. 1440"
        ) from None
    if value < STARTUP_MINUTES + 1:
        raise ValueError(
            f"JAMMING_MAX_RUNTIME_MIN={value}: expected at least {STARTUP_MINUTES + 1} minutes"
        )
    return value


def _b(d: int) -> float:
    if d in B_DELTA_Z:
        return B_DELTA_Z[d]
    # Beyond the paper's range B roughly doubles per dimension (23/12.5 ~ 1.8).
    return B_DELTA_Z[5] * 2.0 ** (d - 5)


def _check(d: int, N: int) -> None:
    if int(d) != d or d < 2:
        raise ValueError(f"d={d!r}: expected an integer dimension >= 2")
    if int(N) != N or N < 2:
        raise ValueError(f"N={N!r}: expected an integer number of particles >= 2")


def lowest_pressure(d: int, N: int, packing: Mapping[str, Any]) -> float:
    """Pressure where Delta Z = B N sqrt(P) reaches 1, the expected end of the ladder."""
    _check(d, N)
    p_floor = packing["P_floor"] if "P_floor" in packing else default("packing.P_floor")
    return max(float(p_floor), (1.0 / (_b(d) * N)) ** 2)


def ladder_steps(d: int, N: int, packing: Mapping[str, Any]) -> int:
    """Expected ladder steps of one series: n_per_decade per decade, P_low .. P_max."""
    p_low = lowest_pressure(d, N, packing)
    p_max = float(packing["P_max"])
    decades = max(0.0, math.log10(p_max / p_low))
    return int(math.ceil(packing["n_per_decade"] * decades)) + 1


def small_delta_z_steps(d: int, N: int, packing: Mapping[str, Any], max_delta_z: int) -> int:
    """Expected ladder steps with Delta Z <= max_delta_z (where the force volume runs)."""
    p_low = lowest_pressure(d, N, packing)
    p_dz = min(float(packing["P_max"]), ((max_delta_z + 1) / (_b(d) * N)) ** 2)
    decades = max(0.0, math.log10(p_dz / p_low))
    return min(ladder_steps(d, N, packing), int(math.ceil(packing["n_per_decade"] * decades)) + 1)


def _stage(stage: str) -> StageCost:
    try:
        return STAGE_COSTS[stage]
    except KeyError:
        raise ValueError(f"stage={stage!r}: expected one of {sorted(STAGE_COSTS)}") from None


def estimated_minutes(stage: str, d: int, N: int, config: Mapping[str, Any]) -> float:
    """Expected walltime of one job of ``stage`` for (d, N), minutes, without safety."""
    cost = _stage(stage)
    _check(d, N)
    if cost.steps == "ladder":
        steps = ladder_steps(d, N, config["packing"])
    elif cost.steps == "small_dz":
        fv = config.get("forcevolume", {})
        max_dz = int(
            fv["max_delta_z"] if "max_delta_z" in fv else default("forcevolume.max_delta_z")
        )
        steps = small_delta_z_steps(d, N, config["packing"], max_dz)
    else:
        steps = 0
    per_step = cost.t0 * (N / 256.0) ** cost.n_exponent * cost.d_factor ** (d - 3)
    return cost.fixed_minutes + steps * per_step / 60.0


def runtime_minutes(stage: str, d: int, N: int, config: Mapping[str, Any], attempt: int = 1) -> int:
    """Walltime to request, minutes: estimate x SAFETY + start-up, x attempt, capped."""
    if int(attempt) != attempt or attempt < 1:
        raise ValueError(f"attempt={attempt!r}: expected 1, 2, ...")
    want = (STARTUP_MINUTES + SAFETY * estimated_minutes(stage, d, N, config)) * attempt
    return int(min(max_runtime_minutes(), math.ceil(want)))


def mem_mb(stage: str, d: int, N: int, attempt: int = 1) -> int:
    """Memory to request, MB: base + per particle x N x d, and 50 % more per retry."""
    if int(attempt) != attempt or attempt < 1:
        raise ValueError(f"attempt={attempt!r}: expected 1, 2, ...")
    cost = _stage(stage)
    _check(d, N)
    base = cost.mem_base_mb + cost.mem_per_particle_mb * N * d
    return int(math.ceil(base * (1.0 + 0.5 * (attempt - 1))))


def scene_estimate(config: Mapping[str, Any]) -> dict[str, dict[str, float]]:
    """Jobs, expected core-hours and requested core-hours per stage for a validated scene.

    Per-series stages run once per (d, N, seed), angoricity once per (d, N), scaling and
    figures once; every job is single-threaded.
    """
    systems = [(int(s["d"]), int(s["N"])) for s in config["systems"]]
    n_seeds = len(config["seeds"])
    out: dict[str, dict[str, float]] = {}
    for stage, cost in STAGE_COSTS.items():
        if cost.steps != "none":
            runs = [(d, N, n_seeds) for d, N in systems]
        elif stage == "angoricity":
            runs = [(d, N, 1) for d, N in systems]
        else:
            d, N = max(systems, key=lambda s: s[0] * s[1])
            runs = [(d, N, 1)]
        jobs = sum(count for _, _, count in runs)
        expected = sum(count * estimated_minutes(stage, d, N, config) for d, N, count in runs) / 60
        requested = sum(count * runtime_minutes(stage, d, N, config) for d, N, count in runs) / 60
        out[stage] = {"jobs": jobs, "core_hours": expected, "requested_core_hours": requested}
    return out


# ------------------------------------------------------------------ memory before allocation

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
