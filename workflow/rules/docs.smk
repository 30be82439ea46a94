# Docs: copy the figures of the run into docs/figures/ and regenerate every number of
# README.md and docs/ from the run's outputs (`jamming docs`, module jamming.docs_pages).
# Not part of `rule all`: `make docs` runs the default scene, then this rule.

DOCS_FIGURES = [
    f"results/figures/{name}.png"
    for name in [
        "fig1_method",
        "fig2_force_volume",
        "fig3_angoricity",
        "fig4_constants",
        "delta_z_collapse",
        "entropy_comparison",
    ]
]
if config["figures"]["work_precision"]:
    DOCS_FIGURES += [
        f"results/figures/work_precision_{stage}.png"
        for stage in ("forcevolume", "angoricity")
    ]
if config["thinning"]["in_all"]:
    DOCS_FIGURES.append("results/thinning/thinning_P_c.png")


rule docs:
    input:
        summary="results/tables/summary.csv",
        figures=DOCS_FIGURES,
    log:
        "logs/docs/docs.log",
    conda:
        ENV
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        docs=f"{workflow.basedir}/docs",
        readme=f"{workflow.basedir}/README.md",
    shell:
        "mkdir -p {params.docs}/figures && cp {input.figures} {params.docs}/figures/"
        " && jamming docs --results results --docs {params.docs}"
        " --readme {params.readme} > {log} 2>&1"
