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
#: Newton work each). Measured at d = 3, N = 1024: 1.81 s per jammed step at 20 per
#: decade (the medium scene's seed 0) against 0.559 s at 100 (ladder_protocols.csv):
#: ln(1.81 / 0.559) / ln 5.
LADDER_DENSITY_EXPONENT = 0.73

#: A ladder point measured at 100 steps per decade, as seconds per unit at 20.
AT_100_PER_DECADE = 5.0**LADDER_DENSITY_EXPONENT


# The measured points. DEFAULT_RUN: the default scene (config.yaml) run from a fresh
# clone on a shared 2-core machine, per-job CPU seconds (utime + stime of each `jamming`
# process) over the units each job did (medians over the 4 seeds), minus JOB_SECONDS;
# results/benchmarks/cost_jobs.csv. The others are benchmark tables.
DEFAULT_RUN = "default scene run, results/benchmarks/cost_jobs.csv"
LARGE_SERIES = "a whole ladder at 20 steps per decade"
MEDIUM_RUN = "medium scene run, results/benchmarks/cost_jobs.csv"
MEASURED: tuple[Measured, ...] = (
    # -- default scene run --
    Measured("angoricity", 2, 256, 0.002252, DEFAULT_RUN),  # 1 jobs
    Measured("angoricity", 3, 256, 0.001549, DEFAULT_RUN),  # 1 jobs
    Measured("angoricity", 4, 256, 0.001904, DEFAULT_RUN),  # 1 jobs
    Measured("angoricity", 5, 144, 0.002351, DEFAULT_RUN),  # 1 jobs
    Measured("localpressure", 2, 256, 0.002119, DEFAULT_RUN),  # 4 jobs
    Measured("localpressure", 3, 256, 0.004528, DEFAULT_RUN),  # 4 jobs
    Measured("localpressure", 4, 256, 0.004967, DEFAULT_RUN),  # 4 jobs
    Measured("localpressure", 5, 144, 0.005596, DEFAULT_RUN),  # 4 jobs
    Measured("figures", 0, 0, 1.845, DEFAULT_RUN),  # 6 jobs, median
    Measured("scaling", 0, 0, 0.0625, DEFAULT_RUN),  # 1 jobs, median
    Measured("work_precision", 0, 0, 10.16, DEFAULT_RUN),  # 2 jobs, median
    # -- end of the default scene run --
    # The medium scene run to the end (most jobs at commit 063c0f5, the multifrontal
    # Newton factor for N = 1024 in d >= 3; two series and the stages after them at
    # a121065), its N = 1024 jobs: its small systems repeat the default scene's settings
    # and are left out. results/benchmarks/cost_jobs.csv, medians over the 4 seeds.
    # Its N <= 256 jobs stand for the ladder, rigidity and force volume there too: the
    # default run above predates changes to those stages (the rare-event schedule, the
    # continuation) and ran on a more loaded machine, ~30 % more CPU per unit.
    Measured("forcevolume", 2, 256, 0.03083, MEDIUM_RUN),  # 4 jobs
    Measured("forcevolume", 3, 256, 0.04702, MEDIUM_RUN),  # 4 jobs
    Measured("forcevolume", 4, 256, 0.05453, MEDIUM_RUN),  # 4 jobs
    Measured("forcevolume", 5, 144, 0.0405, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 2, 256, 0.03825, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 3, 256, 0.1116, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 4, 256, 0.2598, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 5, 144, 0.175, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 2, 256, 0.02934, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 3, 256, 0.05195, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 4, 256, 0.112, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 5, 144, 0.08745, MEDIUM_RUN),  # 4 jobs
    Measured("angoricity", 2, 1024, 0.001672, MEDIUM_RUN),  # 1 job
    Measured("angoricity", 3, 1024, 0.003146, MEDIUM_RUN),  # 1 job
    Measured("angoricity", 4, 1024, 0.01662, MEDIUM_RUN),  # 1 job
    Measured("angoricity", 5, 1024, 0.006358, MEDIUM_RUN),  # 1 job
    Measured("forcevolume", 2, 1024, 0.03985, MEDIUM_RUN),  # 4 jobs
    Measured("forcevolume", 3, 1024, 0.05669, MEDIUM_RUN),  # 4 jobs
    Measured("forcevolume", 4, 1024, 0.07657, MEDIUM_RUN),  # 4 jobs
    Measured("forcevolume", 5, 1024, 0.08522, MEDIUM_RUN),  # 4 jobs
    Measured("localpressure", 2, 1024, 0.00225, MEDIUM_RUN),  # 4 jobs
    Measured("localpressure", 3, 1024, 0.005236, MEDIUM_RUN),  # 4 jobs
    Measured("localpressure", 4, 1024, 0.009721, MEDIUM_RUN),  # 4 jobs
    Measured("localpressure", 5, 1024, 0.01602, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 2, 1024, 0.1787, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 3, 1024, 1.26, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 4, 1024, 2.991, MEDIUM_RUN),  # 4 jobs
    Measured("packings", 5, 1024, 8.963, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 2, 1024, 0.09877, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 3, 1024, 0.2683, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 4, 1024, 0.7847, MEDIUM_RUN),  # 4 jobs
    Measured("rigidity", 5, 1024, 1.933, MEDIUM_RUN),  # 4 jobs
    # A whole d = 3, N = 4096 ladder at the medium scene's settings (seed 0, 20 per
    # decade, 1e-8..0.316, 151 steps, commit 095579d): 2160 s CPU over
    # its 148.4 units, as `jamming cluster-estimate --measured` counts them
    # (results/benchmarks/ladder_scale.csv has its steps). It replaces 19 steps at 100
    # per decade measured before the multifrontal factor, which put 118 s here.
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
