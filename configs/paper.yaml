# The paper's scale (Sartor & Corwin): d = 2..5, N = 256, 1024, 4096, 100 steps per
# decade from the isostatic end up to P ~ 1, m = 50. Meant for a cluster:
#   snakemake --configfile configs/paper.yaml --workflow-profile profiles/slurm
scene: paper
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
systems:
  - {d: 2, N: 256}
  - {d: 2, N: 1024}
  - {d: 2, N: 4096}
  - {d: 3, N: 256}
  - {d: 3, N: 1024}
  - {d: 3, N: 4096}
  - {d: 4, N: 256}
  - {d: 4, N: 1024}
  - {d: 4, N: 4096}
  - {d: 5, N: 256}
  - {d: 5, N: 1024}
  - {d: 5, N: 4096}
packing:
  P_start: 1.0e-2
  P_max: 1.0
  n_per_decade: 100
  P_tolerance: 1.0e-5
  residual_tolerance: 1.0e-10
localpressure:
  m: 50
  n_clusters: 10000
forcevolume:
  max_delta_z: 100
  exact_max_delta_z: 6
  n_runs: 4
  n_particles: 2000
rigidity:
  sss_max_delta_z: 100
angoricity:
  fit_P_max: 1.0e-1
  n_bootstrap: 1000
figures:
  main_system: {d: 3, N: 1024}
scaling:
  n_bootstrap: 1000
