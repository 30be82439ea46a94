# The medium scene: the paper's four dimensions at two sizes, m = 50 as in the paper.
#   make figures SCENE=configs/medium.yaml
# Meant for 90 minutes on 2 cores; `jamming cluster-estimate configs/medium.yaml` gives the
# calibrated cost model's core-hours (docs/cluster.md), most of them the four d = 5,
# N = 1024 ladders.
# Two N per d give the claims in N: P_c and delta z_c independent of N (a slope in ln N),
# gamma and h_f falling with N.
scene: medium
seeds: [0, 1, 2, 3]
systems:
  - {d: 2, N: 256}
  - {d: 2, N: 1024}
  - {d: 3, N: 256}
  - {d: 3, N: 1024}
  - {d: 4, N: 256}
  - {d: 4, N: 1024}
  # d = 5 at N = 144 as in the default scene (the smallest N whose box stays wider than
  # two diameters up to P_max; config.yaml), and at N = 1024.
  - {d: 5, N: 144}
  - {d: 5, N: 1024}
packing:
  P_start: 1.0e-2
  # 0.316 is the first rung above 0.3 at 20 per decade
  P_max: 3.2e-1
  P_min: 1.0e-8
  n_per_decade: 20
localpressure:
  # the paper's cluster size; 1000 clusters per step as in the default scene
  m: 50
  n_clusters: 1000
forcevolume:
  # As the default scene: every Delta Z up to 16, at most 2 steps per Delta Z per series.
  max_delta_z: 16
  max_per_delta_z: 2
  exact_max_delta_z: 6
  n_runs: 3
  n_particles: 400
angoricity:
  # At m = 50 and 20 steps per decade the local pressures of neighbouring steps above
  # P ~ 0.2 no longer overlap (their distributions narrow as 1 / sqrt(m) and with P):
  # the first run of this scene stopped there in d = 3, N = 256 and d = 4, 5, N = 1024.
  # The variance estimator bridges such a pair (recorded in the curve's step_method);
  # elsewhere nothing changes. The other way is 40 steps per decade, at twice the cost.
  bridge_gaps: true
rigidity:
  # As the paper scene: the SSS basis only at the steps the force volume uses (Delta Z <= 16,
  # 2 per Delta Z), and rank(R), which only validates the Delta Z counting, at those steps
  # and every 10th (twice a decade); the counting and f* checks run at every step.
  sss_max_delta_z: 16
  sss_max_per_delta_z: 2
  rank_every: 10
figures:
  main_system: {d: 3, N: 256}
