# SLURM execution profile of the jamming workflow (snakemake-executor-plugin-slurm).
# Opt in explicitly; a plain `snakemake` stays local (this folder is not picked up on
# its own: Snakemake only reads profiles/default or a --workflow-profile it is given):
#
#   snakemake --workflow-profile profiles/slurm --configfile configs/paper.yaml \
#       --default-resources slurm_account=<account> slurm_partition=<partition>
#
# No account or partition is named here: they belong to you, in your own profile
# (~/.config/snakemake/<name>/config.yaml, used with --profile <name>) or on the
# command line as above. See docs/cluster.md.
#
# Per-job mem_mb, runtime (minutes) and threads come from the rules themselves
# (workflow/rules/*.smk; the scaling helpers are in workflow/rules/common.smk): they
# grow with N and d, and with the attempt number, so a retried job asks for more.
# The values below are only the fallback for a rule that declares nothing.

executor: slurm
# Jobs queued or running at once (the paper scene has ~1000 jobs; see cluster.md).
jobs: 200
max-jobs-per-second: 5
max-status-checks-per-second: 1
# The plugin polls adaptively: first check after this many seconds, then 10 s longer
# after each check that saw no job finish (up to 180 s), back to this after one did.
slurm-init-seconds-before-status-checks: 40
# Shared file systems can show a finished job's output late.
latency-wait: 60

# Fault tolerance. A failed or timed-out job is resubmitted (with more runtime and
# memory: the rules scale both with `attempt`, up to the 24 h cap); a per-series job
# resumes from its step store `<output>.partial/`, so finished steps are kept. 20
# retries because the slowest job of the paper scene (the d = 5, N = 4096 ladder) is
# estimated at about 8 days of CPU, i.e. 17 attempts at 24 h with the model's safety
# factor of 2 (`jamming cluster-estimate configs/paper.yaml --out DIR`, column
# attempts_at_cap; tests/test_cluster_cost.py checks it). A job that fails for another
# reason fails again at once on resume, so the retries cost little there.
# `slurm-requeue` lets SLURM itself requeue jobs hit by a node failure or preemption.
# After an interrupted Snakemake run, outputs it had marked incomplete are recomputed.
retries: 20
rerun-incomplete: true
keep-going: true
slurm-requeue: true

# Job status from squeue, which works without an accounting database (sacct needs
# slurmdbd). Needs MinJobAge (slurm.conf, default 300 s) above ~3 status intervals;
# on a cluster with accounting, `--slurm-status-command sacct` gives failure reasons.
slurm-status-command: squeue

printshellcmds: true
show-failed-logs: true

default-resources:
  mem_mb: 2000
  runtime: 60
