# Shared set-up of every stage: config validation (defaults from the JSON schema,
# then the cross-key checks), the scene's wildcards, and the list of final targets
# that each stage's .smk extends.

import os

from jamming.config import (
    ConfigError,
    prepare_job_environment,
    system_packing,
    validate_scene,
)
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

# Job environment: Numba cache per run, the `jamming` command on PATH, one BLAS thread.
prepare_job_environment()

# Final targets; each stage's .smk appends what `rule all` must produce.
ALL_TARGETS = []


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


# Cluster sizing (profiles/slurm; docs/cluster.md): per-job memory and walltime
# from jamming.cluster, growing with the job's (d, N) and with the retry attempt. Use in
# every per-series stage: `mem_mb=mem_mb_for("<stage>")`, `runtime=runtime_for("<stage>")`;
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


def runtime_for(stage):
    """resources: runtime of a `stage` job, minutes (jamming.cluster.runtime_minutes)."""
    from jamming.cluster import runtime_minutes

    def runtime_of_job(wildcards, attempt):
        return runtime_minutes(stage, *_job_system(wildcards), config, attempt=attempt)

    return runtime_of_job


def series_priority(wildcards):
    """priority of a per-series job: the expected CPU minutes of its (d, N)'s whole chain
    (ladder, rigidity, force volume, local pressure; jamming.cluster), so that the longest
    chains start first and a run does not end on one late ladder (the medium scene on
    2 cores: the four d = 5, N = 1024 ladders are half its CPU time). Scheduling only.
    """
    from jamming.cluster import SERIES_STAGES, estimated_minutes

    d, n = _job_system(wildcards)
    return round(sum(estimated_minutes(s, d, n, config) for s in SERIES_STAGES), 2)


# Inputs that depend on a {name} wildcard (the figures): `table`
# maps each name to {command-line option: file or files}; `reads_too` to further files
# the job reads without naming them (e.g. the fit beside each angoricity curve).
def inputs_by_option(table, reads_too=None):
    """Input function: every file of table[name] and reads_too[name], by name (unpack it)."""

    def inputs_of_name(wildcards):
        return {**table[wildcards.name], **(reads_too or {}).get(wildcards.name, {})}

    return inputs_of_name


def options_of_inputs(table, settings=None):
    """Params function: `--<option> <files>` for each entry of table[name], then settings[name]."""

    def options_of_name(wildcards, input):
        options = []
        for option in table[wildcards.name]:
            files = input[option]
            files = [files] if isinstance(files, str) else list(files)
            options.append(f"--{option} {' '.join(files)}")
        extra = (settings or {}).get(wildcards.name)
        return " ".join([*options, extra] if extra else options)

    return options_of_name


# Packings: the config's packing keys as command-line options.
PACKING_OPTIONS = {
    "P_start": "--P-start",
    "P_max": "--P-max",
    "P_min": "--P-min",
    "isostatic_decades": "--isostatic-decades",
    "P_floor": "--P-floor",
    "n_per_decade": "--n-per-decade",
    "P_tolerance": "--P-tolerance",
    "residual_tolerance": "--residual-tolerance",
    "max_adjustments": "--max-adjustments",
    "max_fire_iterations": "--max-fire-iterations",
    "protocol": "--protocol",
}
FIGURE1_SERIES = tuple(str(config["figure1"][key]) for key in ("d", "N", "seed"))
SCENE_SYSTEMS = {(str(s["d"]), str(s["N"])) for s in config["systems"]}


def packing_options(wildcards):
    """The config's packing keys as options, and the Figure 1 stop for its own series
    (not where that series is also one of the scene's, whose later stages need it all).
    """
    packing = system_packing(config, wildcards.d, wildcards.N)  # its own P_max, if any
    options = " ".join(
        f"{flag} {packing[key]}" for key, flag in PACKING_OPTIONS.items()
    )
    series = (wildcards.d, wildcards.N, wildcards.seed)
    if series == FIGURE1_SERIES and series[:2] not in SCENE_SYSTEMS:
        options += f" --stop-delta-z {config['figure1']['stop_delta_z']}"
    return options


# Settings passed as --key value, named as in the schema (one option each).
ANGORICITY_FIT_OPTIONS = (
    "fit_min_decades",
    "residual_window_decades",
    "residual_z_max",
    "noise_smoothing_decades",
    "low_branch_x_max",
    "crossover_x_min",
    "crossover_x_max",
    "collapse_P_max",
    "collapse_min_decades",
    "collapse_median_max",
    "collapse_p90_max",
)


def angoricity_options(section):
    """The command-line options of the fit settings; a null range end is left out."""
    opts = [
        f"--{key.replace('_', '-')} {section[key]}"
        for key in ("fit_P_min", "fit_P_max")
        if section[key] is not None
    ]
    opts += [
        f"--{key.replace('_', '-')} {section[key]}" for key in ANGORICITY_FIT_OPTIONS
    ]
    return " ".join(opts)


# Thinning: a knob list as an option.
def knob_option(flag, values):
    """`--flag v1 v2 ...`, or nothing for null (the scene's own choice, see the schema)."""
    return "" if values is None else f"{flag} {' '.join(str(v) for v in values)}"
