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
LADDER_BENCH = "ladder benchmark at 100 steps per decade"
MEDIUM_RUN = "medium scene run (partial, 063c0f5), results/benchmarks/cost_jobs.csv"
MEASURED: tuple[Measured, ...] = (
    # -- default scene run --
    Measured("angoricity", 2, 256, 0.002252, DEFAULT_RUN),  # 1 jobs
    Measured("angoricity", 3, 256, 0.001549, DEFAULT_RUN),  # 1 jobs
    Measured("angoricity", 4, 256, 0.001904, DEFAULT_RUN),  # 1 jobs
    Measured("angoricity", 5, 144, 0.002351, DEFAULT_RUN),  # 1 jobs
    Measured("forcevolume", 2, 256, 0.0884, DEFAULT_RUN),  # 4 jobs
    Measured("forcevolume", 3, 256, 0.0923, DEFAULT_RUN),  # 4 jobs
    Measured("forcevolume", 4, 256, 0.1132, DEFAULT_RUN),  # 4 jobs
    Measured("forcevolume", 5, 144, 0.08133, DEFAULT_RUN),  # 4 jobs
    Measured("localpressure", 2, 256, 0.002119, DEFAULT_RUN),  # 4 jobs
    Measured("localpressure", 3, 256, 0.004528, DEFAULT_RUN),  # 4 jobs
    Measured("localpressure", 4, 256, 0.004967, DEFAULT_RUN),  # 4 jobs
    Measured("localpressure", 5, 144, 0.005596, DEFAULT_RUN),  # 4 jobs
    Measured("packings", 2, 256, 0.05502, DEFAULT_RUN),  # 4 jobs
    Measured("packings", 3, 256, 0.1745, DEFAULT_RUN),  # 4 jobs
    Measured("packings", 4, 256, 0.3697, DEFAULT_RUN),  # 4 jobs
    Measured("packings", 5, 144, 0.2284, DEFAULT_RUN),  # 4 jobs
    Measured("rigidity", 2, 256, 0.04371, DEFAULT_RUN),  # 4 jobs
    Measured("rigidity", 3, 256, 0.07093, DEFAULT_RUN),  # 4 jobs
    Measured("rigidity", 4, 256, 0.1532, DEFAULT_RUN),  # 4 jobs
    Measured("rigidity", 5, 144, 0.1143, DEFAULT_RUN),  # 4 jobs
    Measured("figures", 0, 0, 1.845, DEFAULT_RUN),  # 6 jobs, median
    Measured("scaling", 0, 0, 0.0625, DEFAULT_RUN),  # 1 jobs, median
    Measured("work_precision", 0, 0, 10.16, DEFAULT_RUN),  # 2 jobs, median
    # -- end of the default scene run --
    # The medium scene at commit 063c0f5 (the multifrontal Newton factor for N = 1024 in
    # d >= 3), the N = 1024 jobs finished when the calibration was made (a partial run:
    # its small systems repeat the default scene's series bit for bit and are left out),
    # results/benchmarks/cost_jobs.csv. Medians over the jobs (one to three per system).
    Measured("localpressure", 2, 1024, 0.002318, MEDIUM_RUN),  # 1 job
    Measured("localpressure", 3, 1024, 0.005317, MEDIUM_RUN),  # 1 job
    Measured("packings", 2, 1024, 0.1763, MEDIUM_RUN),  # 1 job
    Measured("packings", 3, 1024, 1.279, MEDIUM_RUN),  # 3 jobs
    Measured("packings", 4, 1024, 3.109, MEDIUM_RUN),  # 3 jobs
    Measured("packings", 5, 1024, 8.9, MEDIUM_RUN),  # 1 job
    Measured("rigidity", 3, 1024, 0.2762, MEDIUM_RUN),  # 1 job
    Measured("rigidity", 4, 1024, 0.7785, MEDIUM_RUN),  # 2 jobs
    # The ladder at the paper's 100 steps per decade: the d = 3, N = 4096 series of the
    # ladder issue, the mean CPU seconds of its first 19 steps down from P = 1e-2 (from its
    # step store), measured before the multifrontal Newton factor (an upper bound now).
    # The d = 3 and d = 5, N = 1024 points of that benchmark are replaced by the medium run.
    Measured(
        "packings", 3, 4096, 36.3 * AT_100_PER_DECADE, LADDER_BENCH + ", d3 N4096 seed 0, 19 steps"
    ),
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
