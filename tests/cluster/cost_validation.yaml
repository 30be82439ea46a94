# The scene that validates the cost model (docs/cluster.md, "Calibration"): not fitted
# on, and unlike the default scene in every setting the model scales: other seeds,
# 10 steps per decade, m = 50 with 500 clusters, the force volume at most once per
# Delta Z with 4 runs of 300, no work-precision charts. d = 4 and 5 as the issue's check.
#   snakemake --cores 2 --configfile tests/cluster/cost_validation.yaml
scene: cost_validation
seeds: [4, 5]
systems:
  - {d: 4, N: 256}
  - {d: 5, N: 144}
packing:
  P_start: 1.0e-2
  P_max: 3.2e-1
  P_min: 1.0e-8
  n_per_decade: 10
localpressure:
  m: 50
  n_clusters: 500
forcevolume:
  max_delta_z: 16
  max_per_delta_z: 1
  exact_max_delta_z: 6
  n_runs: 4
  n_particles: 300
rigidity:
  sss_max_delta_z: 16
angoricity:
  # 10 steps per decade can leave neighbouring steps without overlap at high P
  bridge_gaps: true
figures:
  main_system: {d: 4, N: 256}
  work_precision: false
