# The default scene: small, every figure, minutes on a 2-core laptop (`make figures`).
scene: default
seeds: [0, 1, 2, 3]
systems:
  - {d: 2, N: 128}
  - {d: 2, N: 256}
  - {d: 3, N: 128}
  - {d: 3, N: 256}
packing:
  P_start: 1.0e-2
  # 0.316 is the first rung above 0.3 at 20 per decade
  P_max: 3.2e-1
  P_min: 1.0e-8
  n_per_decade: 20
localpressure:
  m: 20
  n_clusters: 1000
forcevolume:
  # Exact (hull) up to Delta Z = 6, rare-event beyond; 16 keeps the scene in minutes.
  # At most 2 steps per Delta Z per series: the fits of gamma and C do not move
  # (docs/stages/forcevolume.md, "Measured").
  max_delta_z: 16
  max_per_delta_z: 2
  exact_max_delta_z: 6
  n_runs: 3
  n_particles: 400
figures:
  main_system: {d: 3, N: 256}
