"""The measured numbers of the cost model (jamming.cluster): CPU seconds per unit of work
at the (d, N) where a run or a benchmark measured them, each with its source, and the
constants calibrated on the same runs (start-up, scheduler, compilation, the isostatic
steps). How they are made: docs/cluster.md, "Calibration" (`jamming cluster-estimate
--measured ...` writes results/benchmarks/cost_jobs.csv; the medians per (d, N) of its
seconds per unit are the scene points below).

Data only (one conversion of units), nothing read.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Measured:
    """CPU seconds per unit of ``stage`` measured at (d, N); ``source`` says where."""

    stage: str
    d: int
    N: int
    seconds: float
    source: str


#: Per-step cost of the ladder at n_per_decade relative to 20 per decade:
#: (n_per_decade / 20) ** -LADDER_DENSITY_EXPONENT (larger steps need more secant and
#: Newton work each, and rearrange more often). Measured at d = 3, N = 1024, seed 0, on
#: the way down from P = 1e-2 to the first Delta Z = 0, at a81b53f: 0.630 s per step at
#: 20 per decade (the medium scene's run) against 0.315 s at 100
#: (ladder_protocols.csv, the continuation): ln(0.630 / 0.315) / ln 5.
LADDER_DENSITY_EXPONENT = 0.43

#: A ladder point measured at 100 steps per decade, as seconds per unit at 20.
AT_100_PER_DECADE = 5.0**LADDER_DENSITY_EXPONENT


# The measured points, from two runs of fresh clones at one commit (a81b53f) on one
# 2-core machine, per-job CPU seconds (utime + stime of each `jamming` process, polled
# twice a second) over the units each job did, medians over the 4 seeds, minus
# JOB_SECONDS; results/benchmarks/cost_jobs.csv. MEDIUM_RUN: the medium scene, every
# series stage at both N, and the local pressure and angoricity at N <= 256 too (its
# jobs there last longer than the default scene's, whose shortest ones the polling
# resolves poorly, and its ladders run on a warm compile cache). DEFAULT_RUN: the
# default scene, for the stages without loops (figures, scaling, the work-precision
# charts) and the one angoricity job the medium run's polling missed. The others are
# benchmark tables.
DEFAULT_RUN = "default scene run, results/benchmarks/cost_jobs.csv"
LARGE_SERIES = "a whole ladder at 20 steps per decade"
MEDIUM_RUN = "medium scene run, results/benchmarks/cost_jobs.csv"
MEASURED: tuple[Measured, ...] = (
    # -- N <= 256, and the stages without loops --
    Measured("angoricity", 2, 256, 0.001175, DEFAULT_RUN),  # 1 job
    Measured("angoricity", 3, 256, 0.00149, MEDIUM_RUN),  # 1 job
    Measured("angoricity", 4, 256, 0.001573, MEDIUM_RUN),  # 1 job
    Measured("angoricity", 5, 144, 0.001589, MEDIUM_RUN),  # 1 job
    Measured("localpressure", 2, 256, 0.0007226, MEDIUM_RUN),  # 4 jobs
    Measured("localpressure", 3, 256, 0.001704, MEDIUM_RUN),  # 4 jobs
    Measured("localpressure", 4, 256, 0.001991, MEDIUM_RUN),  # 4 jobs
    Measured("localpressure", 5, 144, 0.0008999, MEDIUM_RUN),  # 4 jobs
    Measured("figures", 0, 0, 1.49, DEFAULT_RUN),  # 6 jobs, median
    Measured("scaling", 0, 0, 0.09, DEFAULT_RUN),  # 1 job
    Measured("work_precision", 0, 0, 4.345, DEFAULT_RUN),  # 2 jobs, median
    Measured("forcevolume", 2, 256, 0.04502, MEDIUM_RUN),  # 4 jobs
    Measured("forcevolume", 3, 256, 0.04621, MEDIUM_RUN),  # 4 jobs
    Measured("forcevolume", 4, 256, 0.06342, MEDIUM_RUN),  # 4 jobs
    Measured("forcevolume", 5, 144, 0.04281, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 2, 256, 0.04258, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 3, 256, 0.07789, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 4, 256, 0.1594, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 5, 144, 0.1305, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 2, 256, 0.07536, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 3, 256, 0.08688, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 4, 256, 0.1204, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 5, 144, 0.1045, MEDIUM_RUN),  # 4 jobs
    # -- N = 1024 --
    Measured("angoricity", 2, 1024, 0.003907, MEDIUM_RUN),  # 1 job
    Measured("angoricity", 3, 1024, 0.0147, MEDIUM_RUN),  # 1 job
    Measured("angoricity", 4, 1024, 0.004636, MEDIUM_RUN),  # 1 job
    Measured("angoricity", 5, 1024, 0.003808, MEDIUM_RUN),  # 1 job
    Measured("forcevolume", 2, 1024, 0.0743, MEDIUM_RUN),  # 4 jobs
    Measured("forcevolume", 3, 1024, 0.0716, MEDIUM_RUN),  # 4 jobs
    Measured("forcevolume", 4, 1024, 0.08558, MEDIUM_RUN),  # 4 jobs
    Measured("forcevolume", 5, 1024, 0.09341, MEDIUM_RUN),  # 4 jobs
    Measured("localpressure", 2, 1024, 0.0036, MEDIUM_RUN),  # 4 jobs
    Measured("localpressure", 3, 1024, 0.006163, MEDIUM_RUN),  # 4 jobs
    Measured("localpressure", 4, 1024, 0.01353, MEDIUM_RUN),  # 4 jobs
    Measured("localpressure", 5, 1024, 0.02132, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 2, 1024, 0.1513, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 3, 1024, 0.6088, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 4, 1024, 2.055, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 5, 1024, 5.515, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 2, 1024, 0.147, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 3, 1024, 0.2509, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 4, 1024, 0.5383, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 5, 1024, 1.236, MEDIUM_RUN),  # 4 jobs
    # A whole d = 3, N = 4096 ladder at the medium scene's settings (seed 0, 20 per
    # decade, 1e-8..0.316, 151 steps, commit 095579d): 2160 s CPU over
    # its 148.4 units, as `jamming cluster-estimate --measured` counts them
    # (results/benchmarks/ladder_scale.csv has its steps). It replaces 19 steps at 100
    # per decade measured before the multifrontal factor, which put 118 s here. A rerun
    # at a81b53f (the cheaper rearranging steps) took 873 s for its first 111 steps, the
    # way down to P = 3e-8, and was stopped there: likely high now, not replaced by a
    # guess at its 30 dear steps up.
    Measured("packings", 3, 4096, 14.54, LARGE_SERIES + ", d3 N4096 seed 0, 151 steps"),
    # results/benchmarks/rigidity.csv: the multifrontal factor at d = 5, N = 4096 (a
    # Delta Z = 20 network): 13.2 s for the counting alone, 14.7 s with the SSS basis;
    # the basis is computed at <= 2 log10(41) x 100 ~ 160 of ~1000 steps, so 13.4 per step.
    Measured("rigidity", 5, 4096, 13.4, "results/benchmarks/rigidity.csv, multifrontal"),
)

#: CPU seconds of a job that does no work (interpreter, imports, Numba cache loads),
#: measured as the smallest per-job CPU of the stages without loops in the default run.
JOB_SECONDS = 2.0

#: CPU seconds of Snakemake itself per job (planning, scheduling, its own start-up), and
#: what per-job accounting misses: the default run's total CPU (/usr/bin/time) less the
#: sum of its jobs, over its jobs.
SCHEDULER_SECONDS_PER_JOB = 1.0

#: One-off Numba compilation of a fresh cache, CPU seconds per stage: the first ladder
#: jobs of the default run took 23 s more than the median of their system, and the
#: first two start together on 2 cores (each compiles). The other stages showed no
#: excess beyond their scatter. Counted once per scene.
COMPILE_SECONDS: dict[str, float] = {"packings": 46.0}

#: Cost of a ladder step below the isostatic point relative to one above it, by d (mean
#: CPU seconds per step of the two regimes over the default run's series, from the
#: ``cpu_seconds`` of their tables): below, no re-jamming and a few Newton steps.
ISOSTATIC_RATIO = {2: 0.32, 3: 0.12, 4: 0.27, 5: 0.14}


#: N exponent used where no d has two measured N (an assumption, shown as such).
ASSUMED_N_EXPONENT = {
    "packings": 1.5,
    "rigidity": 2.0,
    "forcevolume": 1.0,
    "localpressure": 0.2,
    "angoricity": 0.0,
}
