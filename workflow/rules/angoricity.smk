# Angoricity stage: alpha(P) of one (d, N) from the local pressures of all its series
# (neighbouring ladder steps, samples pooled over series), error bars from a bootstrap
# over whole series that re-finds the fit range and refits A, P_c and the offset in every
# replicate, a leave-one-series-out check, and the fit
# alpha = A (1/P + 1/sqrt(P_c P)) + offset from fit_P_min up to where the residuals
# leave the model (at most fit_P_max) (docs/science.md sections 5 and 9; docs/stages/
# angoricity.md). Science in jamming.angoricity.


rule angoricity:
    input:
        lambda wildcards: [
            f"results/localpressure/d{wildcards.d}/N{wildcards.N}/seed{seed}.h5"
            for seed in SEEDS
        ],
    output:
        curve="results/angoricity/d{d}/N{N}.csv",
        fit="results/angoricity/d{d}/N{N}_fit.json",
    log:
        "logs/angoricity/d{d}/N{N}.log",
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=mem_mb_for("angoricity"),
        runtime=runtime_for("angoricity"),
    params:
        estimators=" ".join(config["angoricity"]["estimators"]),
        main=config["angoricity"]["main_estimator"],
        bins=config["angoricity"]["histogram_bins"],
        fit=angoricity_options(config["angoricity"]),
        n_bootstrap=config["angoricity"]["n_bootstrap"],
        bridge="--bridge-gaps" if config["angoricity"]["bridge_gaps"] else "",
        config_hash=CONFIG_HASH,
    shell:
        "jamming angoricity --inputs {input} --curve {output.curve} --fit {output.fit}"
        " --estimators {params.estimators} --main-estimator {params.main}"
        " --bins {params.bins} {params.fit} --n-bootstrap {params.n_bootstrap}"
        " {params.bridge}"
        " --seed 0 --config-hash {params.config_hash} > {log} 2>&1"


ALL_TARGETS.extend(system_files("angoricity", "csv"))
