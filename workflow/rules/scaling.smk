# Scaling stage: the fitted constants of every (d, N) with bootstrap errors over series
# (docs/science.md section 6): B, C, gamma, P_c, A, h_f, delta z_c, and the second h_f from
# matching the force-volume entropy to the integrated angoricity. Science in
# jamming.scaling; this rule only calls the CLI.


# The angoricity fit beside each curve (docs/contracts.md).
ANGORICITY_FITS = [f"results/angoricity/d{d}/N{n}_fit.json" for d, n in SYSTEMS]


rule scaling:
    input:
        rigidity=series_files("rigidity", "h5"),
        forcevolume=series_files("forcevolume", "csv"),
        angoricity=system_files("angoricity", "csv"),
        angoricity_fit=ANGORICITY_FITS,
    output:
        summary=report(
            "results/tables/summary.csv",
            caption="../report/summary.rst",
            category="Tables",
        ),
        fits="results/tables/summary_fits.json",
        entropy="results/tables/entropy_comparison.csv",
    log:
        "logs/scaling/scaling.log",
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        estimator=config["angoricity"]["main_estimator"],
        min_pn2=config["scaling"]["B_min_PN2"],
        max_P=config["scaling"]["B_max_P"],
        dz_min=config["scaling"]["fv_delta_z_min"],
        dz_max=(
            ""
            if config["scaling"]["fv_delta_z_max"] is None
            else f"--dz-max {config['scaling']['fv_delta_z_max']}"
        ),
        n_bootstrap=config["scaling"]["n_bootstrap"],
        m=config["localpressure"]["m"],
        config_hash=CONFIG_HASH,
    shell:
        "jamming scaling --rigidity {input.rigidity} --forcevolume {input.forcevolume}"
        " --angoricity {input.angoricity} --estimator {params.estimator}"
        " --min-pn2 {params.min_pn2} --B-max-P {params.max_P}"
        " --dz-min {params.dz_min} {params.dz_max}"
        " --n-bootstrap {params.n_bootstrap} --m {params.m} --seed 0"
        " --config-hash {params.config_hash} --out {output.summary}"
        " --fits-out {output.fits} --entropy-out {output.entropy} > {log} 2>&1"


ALL_TARGETS.append("results/tables/summary.csv")
