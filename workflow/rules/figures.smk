# Figures stage: the paper's four figures, the Delta Z collapse and the entropy
# comparison, each as PDF and PNG and in the Snakemake report (captions in
# workflow/report/). Science in jamming.figures.*; each rule only calls the CLI.

FIG_FORMATS = list(config["figures"]["formats"])
FIG1 = config["figure1"]
FIG1_PACKING = f"results/packings/d{FIG1['d']}/N{FIG1['N']}/seed{FIG1['seed']}.h5"
MAIN = config["figures"]["main_system"]


FIGURE_NAMES = [
    "fig1_method",
    "fig2_force_volume",
    "fig3_angoricity",
    "fig4_constants",
    "delta_z_collapse",
    "entropy_comparison",
]
# results/figures/<name>.<fmt> per format; the PNG (else the first format) is in the report.
in_report = report  # a line starting with `report` would be the report: directive
FIG_SHOWN = "png" if "png" in FIG_FORMATS else FIG_FORMATS[0]
FIGURE_OUTPUTS = {
    name: [
        (
            in_report(
                f"results/figures/{name}.{fmt}",
                caption=f"../report/{name}.rst",
                category="Figures",
            )
            if fmt == FIG_SHOWN
            else f"results/figures/{name}.{fmt}"
        )
        for fmt in FIG_FORMATS
    ]
    for name in FIGURE_NAMES
}


rule figure_fig1:
    input:
        FIG1_PACKING,
    output:
        FIGURE_OUTPUTS["fig1_method"],
    log:
        "logs/figures/fig1_method.log",
    conda:
        ENV
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        stem=lambda w, output: os.path.splitext(output[0])[0],
        formats=" ".join(FIG_FORMATS),
        config_hash=CONFIG_HASH,
    shell:
        "jamming figure fig1 --packing {input} --out {params.stem}"
        " --formats {params.formats} --config-hash {params.config_hash}"
        " > {log} 2>&1"


rule figure_fig2:
    input:
        forcevolume=series_files("forcevolume", "csv", [(MAIN["d"], MAIN["N"])]),
        summary="results/tables/summary.csv",
    output:
        FIGURE_OUTPUTS["fig2_force_volume"],
    log:
        "logs/figures/fig2_force_volume.log",
    conda:
        ENV
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        stem=lambda w, output: os.path.splitext(output[0])[0],
        formats=" ".join(FIG_FORMATS),
        config_hash=CONFIG_HASH,
        d=MAIN["d"],
        N=MAIN["N"],
    shell:
        "jamming figure fig2 --forcevolume {input.forcevolume} --summary {input.summary}"
        " --d {params.d} --N {params.N} --out {params.stem}"
        " --formats {params.formats} --config-hash {params.config_hash}"
        " > {log} 2>&1"


rule figure_fig3:
    input:
        angoricity=system_files("angoricity", "csv"),
        angoricity_fit=ANGORICITY_FITS,
        summary="results/tables/summary.csv",
    output:
        FIGURE_OUTPUTS["fig3_angoricity"],
    log:
        "logs/figures/fig3_angoricity.log",
    conda:
        ENV
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        stem=lambda w, output: os.path.splitext(output[0])[0],
        formats=" ".join(FIG_FORMATS),
        config_hash=CONFIG_HASH,
        estimator=config["angoricity"]["main_estimator"],
    shell:
        "jamming figure fig3 --angoricity {input.angoricity} --summary {input.summary}"
        " --estimator {params.estimator} --out {params.stem}"
        " --formats {params.formats} --config-hash {params.config_hash}"
        " > {log} 2>&1"


rule figure_fig4:
    input:
        summary="results/tables/summary.csv",
    output:
        FIGURE_OUTPUTS["fig4_constants"],
    log:
        "logs/figures/fig4_constants.log",
    conda:
        ENV
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        stem=lambda w, output: os.path.splitext(output[0])[0],
        formats=" ".join(FIG_FORMATS),
        config_hash=CONFIG_HASH,
    shell:
        "jamming figure fig4 --summary {input.summary} --out {params.stem}"
        " --formats {params.formats} --config-hash {params.config_hash}"
        " > {log} 2>&1"


rule figure_delta_z_collapse:
    input:
        rigidity=series_files("rigidity", "h5"),
        summary="results/tables/summary.csv",
        fits="results/tables/summary_fits.json",
    output:
        FIGURE_OUTPUTS["delta_z_collapse"],
    log:
        "logs/figures/delta_z_collapse.log",
    conda:
        ENV
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        stem=lambda w, output: os.path.splitext(output[0])[0],
        formats=" ".join(FIG_FORMATS),
        config_hash=CONFIG_HASH,
    shell:
        "jamming figure delta_z_collapse --rigidity {input.rigidity}"
        " --summary {input.summary} --fits {input.fits} --out {params.stem}"
        " --formats {params.formats} --config-hash {params.config_hash}"
        " > {log} 2>&1"


rule figure_entropy_comparison:
    input:
        entropy="results/tables/entropy_comparison.csv",
        summary="results/tables/summary.csv",
    output:
        FIGURE_OUTPUTS["entropy_comparison"],
    log:
        "logs/figures/entropy_comparison.log",
    conda:
        ENV
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        stem=lambda w, output: os.path.splitext(output[0])[0],
        formats=" ".join(FIG_FORMATS),
        config_hash=CONFIG_HASH,
    shell:
        "jamming figure entropy_comparison --entropy {input.entropy}"
        " --summary {input.summary} --out {params.stem}"
        " --formats {params.formats} --config-hash {params.config_hash}"
        " > {log} 2>&1"


# Work-precision charts of the estimators (synthetic and fixture cones / ladders with
# known answers): the quick modes of the stage benchmarks, about half a minute each.
rule work_precision:
    output:
        chart=in_report(
            "results/figures/work_precision_{stage}.png",
            caption="../report/work_precision.rst",
            category="Benchmarks",
        ),
        pdf="results/figures/work_precision_{stage}.pdf",
        table="results/benchmarks/{stage}.csv",
    log:
        "logs/figures/work_precision_{stage}.log",
    wildcard_constraints:
        stage="forcevolume|angoricity",
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    params:
        script=lambda wildcards: f"{workflow.basedir}/benchmarks/bench_{wildcards.stage}.py",
        args=lambda wildcards, output: (
            f"--out {output.table} --figure {output.pdf}"
            if wildcards.stage == "forcevolume"
            else "--out results"
        ),
    shell:
        "NUMBA_NUM_THREADS={threads} python {params.script} --quick {params.args} > {log} 2>&1"


ALL_TARGETS.extend(
    f"results/figures/{name}.{fmt}" for name in FIGURE_NAMES for fmt in FIG_FORMATS
)
if config["figures"]["work_precision"]:
    ALL_TARGETS.extend(
        f"results/figures/work_precision_{stage}.{fmt}"
        for stage in ("forcevolume", "angoricity")
        for fmt in ("pdf", "png")
    )
