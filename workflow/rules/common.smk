# Shared set-up of every stage: config validation (defaults from the JSON schema,
# then the cross-key checks), the scene's wildcards, and the list of final targets
# that each stage's .smk extends.

import os
import sys

from jamming.config import ConfigError, validate_scene
from jamming.io import config_hash

try:
    _validated = validate_scene(config)
except ConfigError as error:
    raise WorkflowError(f"invalid configuration: {error}") from None
config.clear()
config.update(_validated)

CONFIG_HASH = config_hash(config)
SEEDS = list(config["seeds"])
SYSTEMS = [(s["d"], s["N"]) for s in config["systems"]]
ENV = "../../envs/jamming.yaml"

# Numba's on-disk cache can race between parallel jobs; give each run its own.
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.abspath(".snakemake/numba_cache"))
# The `jamming` command of the environment snakemake runs in, also when that
# environment was not activated (a conda env of --sdm conda still comes first).
os.environ["PATH"] = (
    os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", "")
)
# One BLAS/OpenMP thread per job unless a rule asks for more: jobs already run in
# parallel, and oversubscribed BLAS threads made small solves ten times slower here.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

# Final targets; each stage's .smk appends what `rule all` must produce.
ALL_TARGETS = []


wildcard_constraints:
    d=r"\d+",
    N=r"\d+",
    seed=r"\d+",


def series_files(stage, ext, systems=None):
    """One file per (d, N, seed) of the scene, e.g. results/packings/d3/N256/seed0.h5."""
    return [
        f"results/{stage}/d{d}/N{n}/seed{seed}.{ext}"
        for d, n in (systems or SYSTEMS)
        for seed in SEEDS
    ]


def system_files(stage, ext, systems=None):
    """One file per (d, N) of the scene, e.g. results/angoricity/d3/N256.csv."""
    return [f"results/{stage}/d{d}/N{n}.{ext}" for d, n in (systems or SYSTEMS)]


# Cluster sizing (profiles/slurm, docs/readme/cluster.md): per-job memory and walltime
# from jamming.cluster, growing with the job's (d, N) and with the retry attempt. Use in
# a rule as `resources: mem_mb=mem_mb_for("<stage>"), runtime=runtime_for("<stage>")`;
# rules without d/N wildcards are sized for the scene's largest system.
def _job_system(wildcards):
    if hasattr(wildcards, "d") and hasattr(wildcards, "N"):
        return int(wildcards.d), int(wildcards.N)
    return max(SYSTEMS, key=lambda system: system[0] * system[1])


def mem_mb_for(stage):
    """resources: mem_mb of a `stage` job, MB (jamming.cluster.mem_mb)."""
    from jamming.cluster import mem_mb

    def mem_mb_of_job(wildcards, attempt):
        return mem_mb(stage, *_job_system(wildcards), attempt=attempt)

    return mem_mb_of_job


def within_walltime(minutes):
    """A runtime request capped at the cluster walltime (24 h, JAMMING_MAX_RUNTIME_MIN).

    For stages that checkpoint: a longer series resumes on the retry (profiles/slurm).
    """
    from jamming.cluster import max_runtime_minutes

    return int(min(max_runtime_minutes(), max(1, minutes)))


def runtime_for(stage):
    """resources: runtime of a `stage` job, minutes (jamming.cluster.runtime_minutes)."""
    from jamming.cluster import runtime_minutes

    def runtime_of_job(wildcards, attempt):
        return runtime_minutes(stage, *_job_system(wildcards), config, attempt=attempt)

    return runtime_of_job
