# Thinning: work-precision of the whole workflow (docs/stages/thinning.md). The finished
# series are thinned one knob at a time (every s-th ladder step, fewer seeds, clusters,
# force-volume runs or force volumes per Delta Z), the constants refitted with the
# angoricity and scaling stages' own fits and bootstrap errors, and every setting priced
# by the cost model (jamming.cluster). Nothing is recomputed. Science in jamming.thinning.
# Part of `rule all` only with thinning.in_all; else: target results/thinning/work_precision.csv.

THINNING = config["thinning"]
THINNING_CHARTS = [
    f"results/thinning/thinning_{name}.{fmt}"
    for name in ("B", "gamma", "C", "P_c", "A", "h_f", "dz_c")
    for fmt in config["figures"]["formats"]
]


rule thinning:
    input:
        rigidity=series_files("rigidity", "h5"),
        forcevolume=series_files("forcevolume", "csv"),
        localpressure=series_files("localpressure", "h5"),
        packings=series_files("packings", "h5"),
    output:
        table=report(
            "results/thinning/work_precision.csv",
            caption="../report/thinning.rst",
            category="Work-precision",
        ),
        cheapest=report(
            "results/benchmarks/thinning_cheapest.csv",
            caption="../report/thinning.rst",
            category="Work-precision",
        ),
        summary="results/benchmarks/thinning_summary.csv",
        charts=[
            (
                report(
                    path, caption="../report/thinning.rst", category="Work-precision"
                )
                if path.endswith(".png")
                else path
            )
            for path in THINNING_CHARTS
        ],
    log:
        "logs/thinning/thinning.log",
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=mem_mb_for("angoricity"),
        runtime=30,
    params:
        knobs=" ".join(
            [
                knob_option("--strides", THINNING["strides"]),
                knob_option("--seeds", THINNING["seeds"]),
                knob_option("--cluster-fractions", THINNING["cluster_fractions"]),
                knob_option("--fv-runs", THINNING["fv_runs"]),
                knob_option("--fv-per-delta-z", THINNING["fv_per_delta_z"]),
            ]
        ),
        angoricity=angoricity_options(config["angoricity"]),
        estimator=config["angoricity"]["main_estimator"],
        angoricity_bootstrap=config["angoricity"]["n_bootstrap"],
        bridge=(
            "--bridge-gaps"
            if config["angoricity"]["bridge_gaps"]
            else "--no-bridge-gaps"
        ),
        min_pn2=config["scaling"]["B_min_PN2"],
        max_P=config["scaling"]["B_max_P"],
        dz_min=config["scaling"]["fv_delta_z_min"],
        dz_max=(
            ""
            if config["scaling"]["fv_delta_z_max"] is None
            else f"--dz-max {config['scaling']['fv_delta_z_max']}"
        ),
        n_bootstrap=config["scaling"]["n_bootstrap"],
        formats=" ".join(config["figures"]["formats"]),
        config_hash=CONFIG_HASH,
    shell:
        "jamming thinning --rigidity {input.rigidity} --forcevolume {input.forcevolume}"
        " --localpressure {input.localpressure} --packings {input.packings}"
        " {params.knobs} --estimator {params.estimator}"
        " --angoricity-bootstrap {params.angoricity_bootstrap} {params.bridge}"
        " {params.angoricity} --min-pn2 {params.min_pn2} --B-max-P {params.max_P}"
        " --dz-min {params.dz_min}"
        " {params.dz_max} --n-bootstrap {params.n_bootstrap} --seed 0"
        " --config-hash {params.config_hash} --out {output.table}"
        " --cheapest-out {output.cheapest} --summary-out {output.summary}"
        " --figures results/thinning"
        " --formats {params.formats} > {log} 2>&1"


if THINNING["in_all"]:
    ALL_TARGETS.extend(["results/thinning/work_precision.csv", *THINNING_CHARTS])
