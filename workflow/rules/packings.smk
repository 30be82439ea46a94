# Packings stage: one pressure ladder per (d, N, seed): random start, P = P_start, then
# n_per_decade steps per decade down to Delta Z = 0 and up to P_max (docs/science.md section 2).
# Science in jamming.packings.ladder; this rule only calls the CLI. The job checkpoints every
# step into <output>.partial/ and a rerun resumes from there.


rule packings:
    output:
        "results/packings/d{d}/N{N}/seed{seed}.h5",
    log:
        "logs/packings/d{d}/N{N}/seed{seed}.log",
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=mem_mb_for("packings"),
        runtime=runtime_for("packings"),
    params:
        P_start=config["packing"]["P_start"],
        P_max=config["packing"]["P_max"],
        P_floor=config["packing"]["P_floor"],
        n_per_decade=config["packing"]["n_per_decade"],
        P_tolerance=config["packing"]["P_tolerance"],
        residual_tolerance=config["packing"]["residual_tolerance"],
        max_adjustments=config["packing"]["max_adjustments"],
        max_fire_iterations=config["packing"]["max_fire_iterations"],
        plateau_decades=config["packing"]["plateau_decades"],
        config_hash=CONFIG_HASH,
    shell:
        "NUMBA_NUM_THREADS={threads} jamming packings --d {wildcards.d} --N {wildcards.N}"
        " --seed {wildcards.seed} --out {output}"
        " --P-start {params.P_start} --P-max {params.P_max} --P-floor {params.P_floor}"
        " --n-per-decade {params.n_per_decade} --P-tolerance {params.P_tolerance}"
        " --residual-tolerance {params.residual_tolerance}"
        " --max-adjustments {params.max_adjustments}"
        " --max-fire-iterations {params.max_fire_iterations}"
        " --plateau-decades {params.plateau_decades}"
        " --config-hash {params.config_hash} > {log} 2>&1"


ALL_TARGETS.extend(series_files("packings", "h5"))
