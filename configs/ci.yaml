# A tiny scene for tests: every stage runs, in well under a minute.
scene: ci
seeds: [0, 1]
systems:
  - {d: 2, N: 32}
  - {d: 3, N: 32}
packing:
  P_start: 1.0e-2
  P_max: 3.0e-2
  # below the N = 32 isostatic point (~1e-3), so the isostatic continuation runs too
  P_min: 1.0e-5
  n_per_decade: 5
figure1: {d: 2, N: 12, seed: 0}
localpressure:
  m: 8
  n_clusters: 200
forcevolume:
  max_delta_z: 12
  max_per_delta_z: 2
  exact_max_delta_z: 5
  n_runs: 2
  n_particles: 200
angoricity:
  n_bootstrap: 20
  # 5 steps per decade is too coarse for N = 32 clusters to overlap at high P.
  bridge_gaps: true
scaling:
  B_min_PN2: 3
  n_bootstrap: 20
figures:
  work_precision: false
