# Figures stage: the paper's four figures, the Delta Z collapse and the entropy
# comparison, each as PDF and PNG and in the Snakemake report (captions in
# workflow/report/figure.rst), and the work-precision charts of the estimators.
# Science in jamming.figures.* and jamming.<stage>.workprecision; the rules only call the CLI.

import glob

FIG_FORMATS = list(config["figures"]["formats"])
FIG1 = config["figure1"]
MAIN = config["figures"]["main_system"]
SUMMARY = "results/tables/summary.csv"

# The inputs of every figure, by the `jamming figure <name>` option that takes them; the
# names are those of jamming.figures.FIGURES and of the output files.
FIGURE_INPUTS = {
    "fig1_method": {
        "packing": f"results/packings/d{FIG1['d']}/N{FIG1['N']}/seed{FIG1['seed']}.h5",
    },
    "fig2_force_volume": {
        "forcevolume": series_files("forcevolume", "csv", [(MAIN["d"], MAIN["N"])]),
        "summary": SUMMARY,
    },
    "fig3_angoricity": {
        "angoricity": system_files("angoricity", "csv"),
        "summary": SUMMARY,
    },
    "fig4_constants": {"summary": SUMMARY},
    "delta_z_collapse": {
        "rigidity": series_files("rigidity", "h5"),
        "summary": SUMMARY,
        "fits": "results/tables/summary_fits.json",
    },
    "entropy_comparison": {
        "entropy": "results/tables/entropy_comparison.csv",
        "summary": SUMMARY,
    },
}
# Files a figure reads without an option of their own: the fit beside each curve.
FIGURE_READS_TOO = {"fig3_angoricity": {"angoricity_fit": ANGORICITY_FITS}}
# Settings a figure takes as options.
FIGURE_SETTINGS = {
    "fig2_force_volume": f"--d {MAIN['d']} --N {MAIN['N']}",
    "fig3_angoricity": f"--estimator {config['angoricity']['main_estimator']}",
}
FIGURE_NAMES = list(FIGURE_INPUTS)


# results/figures/<name>.<fmt> per format; the PNG (else the first format) is in the report.
in_report = report  # a line starting with `report` would be the report: directive
FIG_SHOWN = "png" if "png" in FIG_FORMATS else FIG_FORMATS[0]


rule figure:
    input:
        unpack(inputs_by_option(FIGURE_INPUTS, FIGURE_READS_TOO)),
    output:
        [
            (
                in_report(
                    f"results/figures/{{name}}.{fmt}",
                    caption="../report/figure.rst",
                    category="Figures",
                )
                if fmt == FIG_SHOWN
                else f"results/figures/{{name}}.{fmt}"
            )
            for fmt in FIG_FORMATS
        ],
    log:
        "logs/figures/{name}.log",
    wildcard_constraints:
        name="|".join(FIGURE_NAMES),
    conda:
        ENV
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        stem=lambda wildcards, output: os.path.splitext(output[0])[0],
        options=options_of_inputs(FIGURE_INPUTS, FIGURE_SETTINGS),
        formats=" ".join(FIG_FORMATS),
        config_hash=CONFIG_HASH,
    shell:
        "jamming figure {wildcards.name} {params.options} --out {params.stem}"
        " --formats {params.formats} --config-hash {params.config_hash}"
        " > {log} 2>&1"


# Work-precision charts of the estimators on systems with known answers
# (jamming.testsystems, and for the force volume the reference packings in data/): the
# quick mode of `jamming work-precision`, about half a minute each.
REFERENCE_DIR = os.path.join(workflow.basedir, "data", "goodrich_packings")
REFERENCE_PACKINGS = sorted(glob.glob(os.path.join(REFERENCE_DIR, "*.nc")))
WORK_PRECISION_INPUTS = {"forcevolume": REFERENCE_PACKINGS, "angoricity": []}
WORK_PRECISION_OPTIONS = {
    "forcevolume": f"--references {REFERENCE_DIR}",
    "angoricity": "",
}


rule work_precision:
    input:
        references=lambda wildcards: WORK_PRECISION_INPUTS[wildcards.stage],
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
        table_dir=lambda wildcards, output: os.path.dirname(output.table),
        chart_dir=lambda wildcards, output: os.path.dirname(output.chart),
        options=lambda wildcards: WORK_PRECISION_OPTIONS[wildcards.stage],
        config_hash=CONFIG_HASH,
    shell:
        "NUMBA_NUM_THREADS={threads} jamming work-precision {wildcards.stage} --quick"
        " --out {params.table_dir} --figures {params.chart_dir} {params.options}"
        " --config-hash {params.config_hash} > {log} 2>&1"


ALL_TARGETS.extend(
    f"results/figures/{name}.{fmt}" for name in FIGURE_NAMES for fmt in FIG_FORMATS
)
if config["figures"]["work_precision"]:
    ALL_TARGETS.extend(
        f"results/figures/work_precision_{stage}.{fmt}"
        for stage in ("forcevolume", "angoricity")
        for fmt in ("pdf", "png")
    )
