# The Snakemake report: `snakemake --report results/report.html` after a run collects
# every output marked report(...) (figures, summary table) with its caption, under the
# front page workflow/report/workflow.rst. The work-precision charts of the forcevolume
# and angoricity stages are found by file name: when a rule of theirs outputs
# results/figures/work_precision_<stage>.png without report(...), a copy made here is.


report: "../report/workflow.rst"


# A stage whose rule makes the chart without report(...) gets it copied into the report.
WORK_PRECISION = [
    stage
    for stage in ("forcevolume", "angoricity")
    for r in workflow.rules
    if r.is_producer(f"results/figures/work_precision_{stage}.png")
    and not any(o.flags.get("report") for o in r.output)
]


rule report_work_precision:
    input:
        "results/figures/work_precision_{stage}.png",
    output:
        report(
            "results/report/work_precision_{stage}.png",
            caption="../report/work_precision.rst",
            category="Benchmarks",
        ),
    log:
        "logs/report/work_precision_{stage}.log",
    wildcard_constraints:
        stage="forcevolume|angoricity",
    conda:
        ENV
    resources:
        mem_mb=200,
        runtime=2,
    shell:
        "cp {input} {output} > {log} 2>&1"


ALL_TARGETS.extend(f"results/report/work_precision_{s}.png" for s in WORK_PRECISION)
