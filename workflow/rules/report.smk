# The Snakemake report: `snakemake --report results/report.html` after a run collects
# every output marked report(...) (figures, summary table) with its caption, under the
# front page workflow/report/workflow.rst, the work-precision charts included.


report: "../report/workflow.rst"
