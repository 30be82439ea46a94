# Local-pressure stage: for every ladder step of one series, n_clusters clusters (a
# particle and its m nearest neighbours), their local pressures with one kappa for the
# whole series, and the seeding particles (docs/science.md section 5). Science in
# jamming.localpressure; this rule only calls the CLI.


rule localpressure:
    input:
        "results/packings/d{d}/N{N}/seed{seed}.h5",
    output:
        "results/localpressure/d{d}/N{N}/seed{seed}.h5",
    log:
        "logs/localpressure/d{d}/N{N}/seed{seed}.log",
    priority: series_priority
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=mem_mb_for("localpressure"),
        runtime=runtime_for("localpressure"),
    params:
        m=config["localpressure"]["m"],
        n_clusters=config["localpressure"]["n_clusters"],
        reference_k=config["localpressure"]["reference_k"],
        config_hash=CONFIG_HASH,
    shell:
        "jamming localpressure --input {input} --output {output}"
        " --m {params.m} --n-clusters {params.n_clusters}"
        " --reference-k {params.reference_k}"
        " --config-hash {params.config_hash} --seed {wildcards.seed}"
        " > {log} 2>&1"
