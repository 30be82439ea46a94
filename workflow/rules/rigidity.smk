# Rigidity stage: per ladder step, contacts among stable particles, the rigidity matrix,
# the Delta Z counting, the SSS basis where Delta Z <= rigidity.sss_max_delta_z (at most
# rigidity.sss_max_per_delta_z steps of each Delta Z: those the force volume picks) and
# rank(R) there and at every rigidity.rank_every-th step (docs/science.md section 3,
# docs/stages/rigidity.md). Science in jamming.rigidity; this rule only calls the CLI.


rule rigidity:
    input:
        "results/packings/d{d}/N{N}/seed{seed}.h5",
    output:
        "results/rigidity/d{d}/N{N}/seed{seed}.h5",
    log:
        "logs/rigidity/d{d}/N{N}/seed{seed}.log",
    priority: series_priority
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=mem_mb_for("rigidity"),
        runtime=runtime_for("rigidity"),
    params:
        sss_max_delta_z=config["rigidity"]["sss_max_delta_z"],
        sss_max_per_delta_z=config["rigidity"]["sss_max_per_delta_z"],
        rank_every=config["rigidity"]["rank_every"],
        factorization=config["rigidity"]["factorization"],
        config_hash=CONFIG_HASH,
    shell:
        "OMP_NUM_THREADS={threads} OPENBLAS_NUM_THREADS={threads}"
        " jamming rigidity {input} {output}"
        " --sss-max-delta-z {params.sss_max_delta_z}"
        " --sss-max-per-delta-z {params.sss_max_per_delta_z}"
        " --rank-every {params.rank_every}"
        " --factorization {params.factorization}"
        " --config-hash {params.config_hash} --seed {wildcards.seed}"
        " > {log} 2>&1"


ALL_TARGETS.extend(series_files("rigidity", "h5"))
