# Rigidity stage: per ladder step, contacts among stable particles, the rigidity matrix,
# the Delta Z counting check and the SSS basis where Delta Z <= rigidity.sss_max_delta_z
# (docs/science.md section 3). Science in jamming.rigidity; this rule only calls the CLI.


rule rigidity:
    input:
        "results/packings/d{d}/N{N}/seed{seed}.h5",
    output:
        "results/rigidity/d{d}/N{N}/seed{seed}.h5",
    log:
        "logs/rigidity/d{d}/N{N}/seed{seed}.log",
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=mem_mb_for("rigidity"),
        runtime=runtime_for("rigidity"),
    params:
        sss_max_delta_z=config["rigidity"]["sss_max_delta_z"],
        factorization=config["rigidity"]["factorization"],
        config_hash=CONFIG_HASH,
    shell:
        "OMP_NUM_THREADS={threads} OPENBLAS_NUM_THREADS={threads}"
        " jamming rigidity {input} {output}"
        " --sss-max-delta-z {params.sss_max_delta_z}"
        " --factorization {params.factorization}"
        " --config-hash {params.config_hash} --seed {wildcards.seed}"
        " > {log} 2>&1"


ALL_TARGETS.extend(series_files("rigidity", "h5"))
