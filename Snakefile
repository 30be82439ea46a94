# The jamming workflow: packings -> rigidity -> force volume, local pressure ->
# angoricity -> fits -> figures and report. Rules are thin; the science is in
# src/jamming. Run `make figures` (default scene) or see README.md.

from snakemake.utils import min_version

min_version("9.0")


# The default scene, unless another is given with --configfile: scene files are
# complete on their own, and merging them into config.yaml would leak its keys.
if not workflow.overwrite_configfiles:

    configfile: "config.yaml"


include: "workflow/rules/common.smk"


wildcard_constraints:
    d=r"\d+",
    N=r"\d+",
    seed=r"\d+",


include: "workflow/rules/packings.smk"
include: "workflow/rules/rigidity.smk"
include: "workflow/rules/forcevolume.smk"
include: "workflow/rules/localpressure.smk"
include: "workflow/rules/angoricity.smk"
include: "workflow/rules/scaling.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/thinning.smk"
include: "workflow/rules/docs.smk"
include: "workflow/rules/report.smk"


rule all:
    default_target: True
    input:
        ALL_TARGETS,
