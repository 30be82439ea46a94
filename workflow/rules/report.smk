# The Snakemake report: `snakemake --report results/report.html` after a run collects
# every output marked report(...) (figures, summary table) with its caption, under the
# front page workflow/report/workflow.rst. The work-precision charts of the forcevolume
# and angoricity stages are found by file name (results/figures/work_precision_<stage>.png)
# and copied into results/report/ so that the report holds them.


report: "../report/workflow.rst"


# The charts come from benchmarks/bench_<stage>.py (already on disk) or from a rule of
# that stage; one that is not already marked report(...) by its own rule is copied in.
WORK_PRECISION = [
    stage
    for stage in ("forcevolume", "angoricity")
    if not any(
        r.is_producer(f"results/figures/work_precision_{stage}.png")
        and any(o.flags.get("report") for o in r.output)
        for r in workflow.rules
    )
    and (
        os.path.exists(f"results/figures/work_precision_{stage}.png")
        or any(
            r.is_producer(f"results/figures/work_precision_{stage}.png")
            for r in workflow.rules
        )
    )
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
