# Rigidity stage: per ladder step, contacts among stable particles, the rigidity matrix,
# the Delta Z counting check and the SSS basis where Delta Z <= rigidity.sss_max_delta_z
# (SCIENCE.md section 3). Science in jamming.rigidity; this rule only calls the CLI.


# Sparse route per ladder step at N = 4096 (seconds, peak MB), measured by
# benchmarks/bench_rigidity.py; the cost grows ~N^2 (fill of the SuperLU factor). The
# runtime (minutes) allows twice that for ~7 decades of ladder steps.
RIGIDITY_COST = {2: (1.0, 250), 3: (4.0, 250), 4: (32.0, 650), 5: (90.0, 1500)}
RIGIDITY_STEPS = 7 * config["packing"]["n_per_decade"]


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
        mem_mb=lambda wc: int(
            500
            + 2
            * RIGIDITY_COST.get(int(wc.d), (90.0, 2000))[1]
            * (int(wc.N) / 4096) ** 2
        ),
        runtime=lambda wc: int(
            10
            + 2
            * RIGIDITY_STEPS
            * RIGIDITY_COST.get(int(wc.d), (90.0, 2000))[0]
            * (int(wc.N) / 4096) ** 2
            / 60
        ),
    params:
        sss_max_delta_z=config["rigidity"]["sss_max_delta_z"],
        config_hash=CONFIG_HASH,
    shell:
        "OMP_NUM_THREADS={threads} OPENBLAS_NUM_THREADS={threads}"
        " jamming rigidity {input} {output}"
        " --sss-max-delta-z {params.sss_max_delta_z}"
        " --config-hash {params.config_hash} --seed {wildcards.seed}"
        " > {log} 2>&1"


ALL_TARGETS.extend(series_files("rigidity", "h5"))
