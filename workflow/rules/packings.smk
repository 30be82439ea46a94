# Packings stage: one pressure ladder per (d, N, seed): random start, P = P_start, then
# n_per_decade steps per decade down to the low end (P_min, and isostatic_decades below the
# first Delta Z = 0, on the isostatic network) and up to P_max (docs/science.md section 2).
# Science in jamming.packings.ladder; this rule only calls the CLI. The job checkpoints every
# step into <output>.partial/ and a rerun resumes from there. The Figure 1 series
# (figure1.d, N, seed) is built by this rule too and stops at Delta Z <= figure1.stop_delta_z.


rule packings:
    output:
        "results/packings/d{d}/N{N}/seed{seed}.h5",
    log:
        "logs/packings/d{d}/N{N}/seed{seed}.log",
    priority: series_priority
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=mem_mb_for("packings"),
        runtime=runtime_for("packings"),
    params:
        options=packing_options,
        config_hash=CONFIG_HASH,
    shell:
        "NUMBA_NUM_THREADS={threads} OMP_NUM_THREADS={threads} OPENBLAS_NUM_THREADS={threads}"
        " jamming packings --d {wildcards.d} --N {wildcards.N}"
        " --seed {wildcards.seed} --out {output} {params.options}"
        " --config-hash {params.config_hash} > {log} 2>&1"


ALL_TARGETS.extend(series_files("packings", "h5"))
