"""What each workflow job asks a cluster for: memory, walltime, and a scene's total cost.

The workflow's rules call these estimates (through the helpers in
``workflow/rules/common.smk``) for their ``resources:``, so that with the SLURM profile
(``profiles/slurm``) a job of a big (d, N) asks for more than a tiny one, and a retried
job (attempt 2, 3, ...) asks for more again. A job that still runs into the walltime is
not lost: the long stages checkpoint and resume, so the retry continues.

The cost of a job is its start-up (:data:`JOB_SECONDS`) plus (units of work it does) x
(CPU seconds per unit). The units follow from the scene: ladder steps (from P_max down to
P_min, or further to ``isostatic_decades`` below the isostatic point P = (B(d) N)^-2,
where Delta Z = B(d) N sqrt(P) reaches 0), the force-volume steps (at most
``max_per_delta_z`` per Delta Z up to ``max_delta_z``, rare-event ones weighted by their
Delta Z and population), clusters, bootstrap replicates. The seconds per unit are
*measured*: :data:`MEASURED` (in ``jamming.cluster_calibration``) holds CPU seconds per
unit at the (d, N) where a run or a benchmark measured them, each with its source, and
:func:`seconds_per_unit` goes through them (straight lines in log N - log t between the
measured N of a d; the exponent pooled over the d with two N where a d has one). Every
estimate says whether it is measured, interpolated or extrapolated in N
(:func:`basis`). ``jamming cluster-estimate --measured`` puts a model next to a run's
per-job CPU seconds (docs/cluster.md, "Calibration").

The refusal before allocation (the memory a job needs against what the machine offers)
is :mod:`jamming.memory`'s.

This module must not run, read or schedule anything: it is arithmetic on the config
(keys a partial config lacks take the schema's defaults) and on the measured numbers
of ``jamming.cluster_calibration``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

from jamming.cluster_calibration import (
    ASSUMED_N_EXPONENT,
    COMPILE_SECONDS,
    ISOSTATIC_RATIO,
    JOB_SECONDS,
    LADDER_DENSITY_EXPONENT,
    MEASURED,
    SCHEDULER_SECONDS_PER_JOB,
    Measured,
)
from jamming.config import default, system_packing

#: Delta Z = B(d) N sqrt(P), the paper's thermodynamic-limit fit (d = 2..5).
B_DELTA_Z = {2: 2.1, 3: 6.0, 4: 12.5, 5: 23.0}

#: Requested walltime and memory = estimate x SAFETY (the estimates are within ~30 %
#: on a quiet machine; a shared node or a slow file system can double a job).
SAFETY = 2.0

#: Minutes every job gets on top (Python start-up, Numba compilation, file I/O).
STARTUP_MINUTES = 5

#: Longest walltime asked for, minutes; a typical cluster limit. Override with the
#: environment variable JAMMING_MAX_RUNTIME_MIN (e.g. 2880 where 48 h are allowed).
DEFAULT_MAX_RUNTIME_MIN = 1440

#: The stages, their unit of work, and where a job's units come from.
UNITS = {
    "packings": "jammed ladder step (Delta Z > 0; one below the isostatic point: isostatic_ratio(d) of one)",
    "rigidity": "full ladder step (rank and singular values; the SSS basis at the basis steps), a counting-only one COUNTING_FRACTION of one",
    "forcevolume": "rare-event step, per Delta Z and per 1200 population points (n_runs x n_particles)",
    "localpressure": "ladder step, per 1000 clusters of m = 20 (x (m + 1) / 21)",
    "angoricity": "ladder step x series, per 200 bootstrap replicates",
    "scaling": "system, per 200 bootstrap replicates",
    "figures": "figure job",
    "work_precision": "job (the quick work-precision chart of one estimator)",
}


#: CPU time of a counting-only rigidity step (``analyze(..., rank=False)``: contacts, f*, R,
#: the force checks) over a full one without the basis (the factor of K and the block
#: subspace iteration). benchmarks/bench_rigidity_counting.py, results/benchmarks/
#: rigidity_counting.csv, 2026-12-15, median of 3 runs (5 at d = 2, 4 and N = 256) on
#: ladder steps at Delta Z ~ 20, 200, 2000: mean counting / mean full over the steps
#: 0.030 at d = 2, 3 (N = 1024; 0.026 at d = 3, N = 256), 0.016 at d = 3, N = 4096, 0.012
#: at d = 4, N = 1024, 0.010 at d = 5, N = 1024 and 0.0025 at d = 5, N = 4096 (a pruned
#: Delta Z = 20 network and a Delta Z = 9423 step). The counting is ~N, the factor of K
#: grows faster with N and d; the largest measured ratio is kept, an upper bound where
#: the cost lies.
COUNTING_FRACTION = 0.03


def isostatic_ratio(d: int) -> float:
    """:data:`ISOSTATIC_RATIO` at d (their mean outside the measured d)."""
    return ISOSTATIC_RATIO.get(d, sum(ISOSTATIC_RATIO.values()) / len(ISOSTATIC_RATIO))


#: Memory model: base + per particle x N x d, MB (requests, not the refusal bound).
MEMORY_REQUEST_MB = {
    "packings": (1000.0, 0.25),
    "rigidity": (1000.0, 0.1),
    "forcevolume": (1500.0, 0.1),
    "localpressure": (1000.0, 0.05),
    "angoricity": (2000.0, 0.0),
    "scaling": (2000.0, 0.0),
    "figures": (4000.0, 0.0),
    "work_precision": (2000.0, 0.0),
}

#: Stages whose units are per ladder step of one series (one job per (d, N, seed)).
SERIES_STAGES = ("packings", "rigidity", "forcevolume", "localpressure")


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


def _key(section: Mapping[str, Any], name: str, dotted: str):
    return section[name] if name in section and section[name] is not None else default(dotted)


# ------------------------------------------------------------------ units of work


def isostatic_pressure(d: int, N: int) -> float:
    """Pressure where Delta Z = B N sqrt(P) reaches 1: the ladder's isostatic end."""
    _check(d, N)
    return (1.0 / (_b(d) * N)) ** 2


def lowest_pressure(d: int, N: int, packing: Mapping[str, Any]) -> float:
    """Lowest target of the way down: P_min, or ``isostatic_decades`` below the isostatic
    point when that is lower, never below P_floor."""
    p_floor = float(_key(packing, "P_floor", "packing.P_floor"))
    p_min = float(_key(packing, "P_min", "packing.P_min"))
    decades = float(_key(packing, "isostatic_decades", "packing.isostatic_decades"))
    return max(p_floor, min(p_min, isostatic_pressure(d, N) * 10.0 ** (-decades)))


def ladder_steps(d: int, N: int, packing: Mapping[str, Any]) -> int:
    """Expected ladder steps of one series: n_per_decade per decade, P_low .. P_max."""
    p_low = lowest_pressure(d, N, packing)
    decades = max(0.0, math.log10(float(packing["P_max"]) / p_low))
    return int(math.ceil(packing["n_per_decade"] * decades)) + 1


def isostatic_steps(d: int, N: int, packing: Mapping[str, Any]) -> int:
    """Expected ladder steps below the isostatic point (Delta Z = 0)."""
    p_low = lowest_pressure(d, N, packing)
    p_iso = min(isostatic_pressure(d, N), float(packing["P_max"]))
    return int(max(0.0, packing["n_per_decade"] * math.log10(p_iso / p_low)))


def steps_per_delta_z(z: int, d: int, N: int, packing: Mapping[str, Any]) -> float:
    """Expected ladder steps of one series whose Delta Z is z (>= 1): Delta Z = B N sqrt(P)
    spends 2 log10((z + 1) / z) decades of P at z; none above P_max."""
    if B_DELTA_Z.get(d, _b(d)) * N * math.sqrt(float(packing["P_max"])) < z:
        return 0.0
    return packing["n_per_decade"] * 2.0 * math.log10((z + 1.0) / z)


def small_delta_z_steps(d: int, N: int, packing: Mapping[str, Any], max_delta_z: int) -> int:
    """Expected ladder steps with 1 <= Delta Z <= max_delta_z, plus the first isostatic one."""
    total = sum(steps_per_delta_z(z, d, N, packing) for z in range(1, int(max_delta_z) + 1))
    return min(ladder_steps(d, N, packing), int(math.ceil(total)) + 1)


def forcevolume_steps(d: int, N: int, config: Mapping[str, Any]) -> dict[str, float]:
    """Expected force-volume steps of one series: 'exact' (Delta Z <= exact_max_delta_z),
    'rare_event' and 'rare_event_units' (sum of Delta Z x population / 1200 over them).

    Each Delta Z is computed at most ``max_per_delta_z`` times per series (the stage's cap,
    spread evenly in P); Delta Z = 0 has V_f = 1 and costs nothing.
    """
    fv, packing = config.get("forcevolume", {}), config["packing"]
    max_dz = int(_key(fv, "max_delta_z", "forcevolume.max_delta_z"))
    cap = int(_key(fv, "max_per_delta_z", "forcevolume.max_per_delta_z"))
    exact_max = int(_key(fv, "exact_max_delta_z", "forcevolume.exact_max_delta_z"))
    population = int(_key(fv, "n_runs", "forcevolume.n_runs")) * int(
        _key(fv, "n_particles", "forcevolume.n_particles")
    )
    cap = cap if cap > 0 else math.inf
    out = {"exact": 0.0, "rare_event": 0.0, "rare_event_units": 0.0}
    for z in range(1, max_dz + 1):
        n = min(cap, steps_per_delta_z(z, d, N, packing))
        if z <= exact_max:
            out["exact"] += n
        else:
            out["rare_event"] += n
            out["rare_event_units"] += n * z * population / 1200.0
    return out


def rigidity_steps(d: int, N: int, config: Mapping[str, Any]) -> dict[str, float]:
    """Expected steps of one rigidity series by what they get (``jamming.rigidity.series``).

    'basis': the steps with the SSS basis (rank and singular values too): with a cap
    ``sss_max_per_delta_z`` = c > 0 at most c steps of each Delta Z = 1 .. sss_max_delta_z
    (as :func:`forcevolume_steps` counts them) and c of the Delta Z = 0 steps, without one
    every step with Delta Z <= sss_max_delta_z (:func:`small_delta_z_steps` and
    :func:`isostatic_steps`). 'full': those and every ``rank_every``-th other step (rank
    without the basis). 'counting': the calls of the counting alone: the counting-only
    steps, and the stage's first pass (every step with a cap; without one every step
    that is not a rank step) and its recount of the steps in range the choice left out.
    With the defaults (no cap, rank_every 1) 'full' is every ladder step, 'counting' 0.
    """
    rig = config.get("rigidity", {})
    packing = system_packing(config, d, N)
    sss_max = int(_key(rig, "sss_max_delta_z", "rigidity.sss_max_delta_z"))
    cap = int(_key(rig, "sss_max_per_delta_z", "rigidity.sss_max_per_delta_z"))
    every = int(_key(rig, "rank_every", "rigidity.rank_every"))
    total = float(ladder_steps(d, N, packing))
    iso = float(isostatic_steps(d, N, packing))
    in_range = min(total, small_delta_z_steps(d, N, packing, sss_max) + iso)
    if cap > 0:
        per_delta_z = sum(
            min(cap, steps_per_delta_z(z, d, N, packing)) for z in range(1, sss_max + 1)
        )
        basis = min(in_range, min(cap, iso + 1.0) + per_delta_z)
        counting = total + (in_range - basis) * (1.0 - 1.0 / every)
    else:
        basis = in_range
        counting = total * (1.0 - 1.0 / every)
    return {
        "total": total,
        "basis": basis,
        "full": basis + (total - basis) / every,
        "counting": counting,
    }


def units(stage: str, d: int, N: int, config: Mapping[str, Any], n_series: int = 1) -> float:
    """Units of work (:data:`UNITS`) of one ``stage`` job of (d, N)."""
    _stage(stage)
    _check(d, N)
    packing = system_packing(config, d, N)
    density = (float(packing["n_per_decade"]) / 20.0) ** (-LADDER_DENSITY_EXPONENT)
    if stage == "packings":
        iso = isostatic_steps(d, N, packing)
        jammed = ladder_steps(d, N, packing) - iso
        return density * (jammed + isostatic_ratio(d) * iso)
    if stage == "rigidity":
        steps = rigidity_steps(d, N, config)
        return steps["full"] + COUNTING_FRACTION * steps["counting"]
    if stage == "forcevolume":
        return forcevolume_steps(d, N, config)["rare_event_units"]
    lp = config.get("localpressure", {})
    if stage == "localpressure":
        m = int(_key(lp, "m", "localpressure.m"))
        clusters = int(_key(lp, "n_clusters", "localpressure.n_clusters"))
        return ladder_steps(d, N, packing) * clusters / 1000.0 * (m + 1) / 21.0
    if stage == "angoricity":
        boot = int(_key(config.get("angoricity", {}), "n_bootstrap", "angoricity.n_bootstrap"))
        return ladder_steps(d, N, packing) * n_series * boot / 200.0
    if stage == "scaling":
        boot = int(_key(config.get("scaling", {}), "n_bootstrap", "scaling.n_bootstrap"))
        return len(config.get("systems") or [None]) * boot / 200.0
    return 1.0


# ------------------------------------------------------------------ seconds per unit


def _stage(stage: str) -> str:
    if stage not in UNITS:
        raise ValueError(f"stage={stage!r}: expected one of {sorted(UNITS)}")
    return stage


def _curve(points: Sequence[Measured]) -> list[tuple[float, float]]:
    """(log N, log seconds) per measured N, the geometric mean where N repeats, by N."""
    by_n: dict[int, list[float]] = {}
    for p in points:
        by_n.setdefault(p.N, []).append(math.log(p.seconds))
    return [(math.log(n), sum(v) / len(v)) for n, v in sorted(by_n.items())]


def n_exponent(stage: str, d: int) -> tuple[float, str]:
    """The N exponent of ``stage`` at d (smallest to largest measured N) and its origin."""
    points = [p for p in MEASURED if p.stage == _stage(stage)]

    def slope(dd):
        curve = _curve([p for p in points if p.d == dd])
        if len(curve) < 2:
            return None
        (x0, y0), (x1, y1) = curve[0], curve[-1]
        return (y1 - y0) / (x1 - x0)

    own = slope(d)
    if own is not None:
        return own, f"fitted on d = {d}"
    slopes = [b for dd in sorted({p.d for p in points}) if (b := slope(dd)) is not None]
    if slopes:
        return sum(slopes) / len(slopes), "pooled over the d with two N"
    return ASSUMED_N_EXPONENT.get(stage, 0.0), "assumed"


def seconds_per_unit(stage: str, d: int, N: int) -> float:
    """CPU seconds per unit of work of ``stage`` at (d, N), from :data:`MEASURED`.

    Through the measured points of d (straight lines in log N - log t between them; the
    nearest line beyond them); a d with one measured N scales it with the pooled
    exponent (:func:`n_exponent`); a d without points takes the ratio of the two nearest
    measured d per dimension.
    """
    _check(d, N)
    _stage(stage)
    points = [p for p in MEASURED if p.stage == stage]
    if not points:
        return 0.0
    if stage not in SERIES_STAGES and stage != "angoricity":
        # fits and figures: no (d, N) of their own
        return math.exp(sum(math.log(p.seconds) for p in points) / len(points))
    dims = sorted({p.d for p in points})
    if d not in dims:
        near = min(dims, key=lambda x: abs(x - d))
        ratio = 1.0
        if len(dims) > 1:
            a, b = (dims[-2], dims[-1]) if d > dims[-1] else (dims[1], dims[0])
            ratio = (seconds_per_unit(stage, b, N) / seconds_per_unit(stage, a, N)) ** abs(d - near)
        return seconds_per_unit(stage, near, N) * ratio
    curve = _curve([p for p in points if p.d == d])
    x = math.log(N)
    if len(curve) == 1:
        slope, _ = n_exponent(stage, d)
        return math.exp(curve[0][1] + slope * (x - curve[0][0]))
    i = 1
    while i < len(curve) - 1 and x > curve[i][0]:
        i += 1
    (x0, y0), (x1, y1) = curve[i - 1], curve[i]
    return math.exp(y0 + (y1 - y0) / (x1 - x0) * (x - x0))


def basis(stage: str, d: int, N: int) -> str:
    """'measured', 'interpolated' or 'extrapolated' (in N or d) for the model at (d, N)."""
    if stage not in SERIES_STAGES and stage != "angoricity":
        return "measured" if any(p.stage == stage for p in MEASURED) else "assumed"
    own = sorted({p.N for p in MEASURED if p.stage == stage and p.d == d})
    if not own:
        return "extrapolated"
    if N in own:
        return "measured"
    return "interpolated" if own[0] < N < own[-1] else "extrapolated"


# ------------------------------------------------------------------ jobs and scenes


def estimated_seconds(
    stage: str, d: int, N: int, config: Mapping[str, Any], n_series: int = 1
) -> float:
    """Expected CPU seconds of one job of ``stage`` for (d, N), without safety."""
    work = units(stage, d, N, config, n_series)
    return JOB_SECONDS + work * seconds_per_unit(stage, d, N)


def estimated_minutes(stage: str, d: int, N: int, config: Mapping[str, Any]) -> float:
    """Expected walltime of one job of ``stage`` for (d, N), minutes, without safety."""
    n_series = len(config.get("seeds") or [0])
    return estimated_seconds(stage, d, N, config, n_series) / 60.0


def runtime_minutes(stage: str, d: int, N: int, config: Mapping[str, Any], attempt: int = 1) -> int:
    """Walltime to request, minutes: estimate x SAFETY + start-up, x attempt, capped."""
    if int(attempt) != attempt or attempt < 1:
        raise ValueError(f"attempt={attempt!r}: expected 1, 2, ...")
    want = (STARTUP_MINUTES + SAFETY * estimated_minutes(stage, d, N, config)) * attempt
    return int(min(max_runtime_minutes(), math.ceil(want)))


def attempts_needed(stage: str, d: int, N: int, config: Mapping[str, Any]) -> int:
    """Jobs of at most the walltime cap that one ``stage`` job of (d, N) needs end to end,
    each resuming from the step store of the last (start-up counted in every one)."""
    cap = max_runtime_minutes() - STARTUP_MINUTES
    return max(1, math.ceil(SAFETY * estimated_minutes(stage, d, N, config) / cap))


def mem_mb(stage: str, d: int, N: int, attempt: int = 1) -> int:
    """Memory to request, MB: base + per particle x N x d, and 50 % more per retry."""
    if int(attempt) != attempt or attempt < 1:
        raise ValueError(f"attempt={attempt!r}: expected 1, 2, ...")
    base_mb, per_particle = MEMORY_REQUEST_MB[_stage(stage)]
    _check(d, N)
    return int(math.ceil((base_mb + per_particle * N * d) * (1.0 + 0.5 * (attempt - 1))))


def scene_jobs(config: Mapping[str, Any]) -> list[tuple[str, int, int, int]]:
    """(stage, d, N, jobs) of a validated scene: the per-series stages once per (d, N,
    seed), angoricity once per (d, N), the fits once, a figure job per figure, the
    work-precision charts when ``figures.work_precision``."""
    systems = [(int(s["d"]), int(s["N"])) for s in config["systems"]]
    seeds = len(config["seeds"])
    big = max(systems, key=lambda s: s[0] * s[1])
    rows = [(stage, d, n, seeds) for stage in SERIES_STAGES for d, n in systems]
    fig1 = {**{k: default(f"figure1.{k}") for k in ("d", "N", "seed")}, **config.get("figure1", {})}
    if (fig1["d"], fig1["N"]) not in systems or fig1["seed"] not in config["seeds"]:
        rows.append(("packings", int(fig1["d"]), int(fig1["N"]), 1))  # the Figure 1 series
    rows += [("angoricity", d, n, 1) for d, n in systems]
    rows += [("scaling", *big, 1), ("figures", *big, 6)]
    if config.get("figures", {}).get("work_precision", default("figures.work_precision")):
        rows.append(("work_precision", *big, 2))
    return rows


def scene_estimate(config: Mapping[str, Any]) -> dict[str, dict[str, float]]:
    """Jobs, expected core-hours and requested core-hours per stage for a validated scene.

    Every job is single-threaded; the one-off Numba compilation of each stage
    (:data:`COMPILE_SECONDS`) is added once.
    """
    seeds = len(config["seeds"])
    out: dict[str, dict[str, float]] = {}
    for stage, d, n, jobs in scene_jobs(config):
        row = out.setdefault(
            stage,
            {
                "jobs": 0,
                "core_hours": COMPILE_SECONDS.get(stage, 0.0) / 3600,
                "requested_core_hours": 0.0,
            },
        )
        row["jobs"] += jobs
        row["core_hours"] += jobs * estimated_seconds(stage, d, n, config, seeds) / 3600
        row["requested_core_hours"] += jobs * runtime_minutes(stage, d, n, config) / 60
    n_jobs = sum(row["jobs"] for row in out.values())
    out["snakemake"] = {
        "jobs": 0,
        "core_hours": n_jobs * SCHEDULER_SECONDS_PER_JOB / 3600,
        "requested_core_hours": 0.0,
    }
    return out
