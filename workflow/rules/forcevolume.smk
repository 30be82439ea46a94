# Force-volume stage: V_f (solid angle of the SSS force cone) of the ladder steps with
# Delta Z <= forcevolume.max_delta_z, at most forcevolume.max_per_delta_z of each Delta Z
# (docs/science.md section 4): exact hull/triangulation where cheap, rare-event beyond. Science in jamming.forcevolume; this rule
# only calls the CLI.


rule forcevolume:
    input:
        "results/rigidity/d{d}/N{N}/seed{seed}.h5",
    output:
        "results/forcevolume/d{d}/N{N}/seed{seed}.csv",
    log:
        "logs/forcevolume/d{d}/N{N}/seed{seed}.log",
    priority: series_priority
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=mem_mb_for("forcevolume"),
        runtime=runtime_for("forcevolume"),
    params:
        max_delta_z=config["forcevolume"]["max_delta_z"],
        max_per_delta_z=config["forcevolume"]["max_per_delta_z"] or 0,
        method=config["forcevolume"]["method"],
        exact_max_delta_z=config["forcevolume"]["exact_max_delta_z"],
        exact_time_budget=config["forcevolume"]["exact_time_budget"],
        n_runs=config["forcevolume"]["n_runs"],
        n_particles=config["forcevolume"]["n_particles"],
        config_hash=CONFIG_HASH,
    shell:
        "jamming forcevolume {input} {output}"
        " --max-delta-z {params.max_delta_z} --max-per-delta-z {params.max_per_delta_z}"
        " --method {params.method}"
        " --exact-max-delta-z {params.exact_max_delta_z}"
        " --exact-time-budget {params.exact_time_budget}"
        " --n-runs {params.n_runs} --n-particles {params.n_particles}"
        " --config-hash {params.config_hash} --seed {wildcards.seed}"
        " > {log} 2>&1"


ALL_TARGETS.extend(series_files("forcevolume", "csv"))
