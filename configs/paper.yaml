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
  # d = 5, N = 256 stops at P = 0.5: the particles grow with P, and above P ~ 0.79 the
  # box (side 2.67 unscaled diameters) is no longer wider than two of them, which the
  # minimum-image pair potential needs (jamming.constants.box_is_wide_enough); 0.5
  # leaves room for the secant's trial steps.
  - {d: 5, N: 256, P_max: 0.5}
  - {d: 5, N: 1024}
  - {d: 5, N: 4096}
packing:
  P_start: 1.0e-2
  P_max: 1.0
  # Fig. 3 reaches x = P/P_c ~ 3e-5 at N = 256 (P ~ 1e-7) and ~1e-6 at N = 4096
  # (P ~ 5e-10), 1-2 decades below where Delta Z first reaches 0, which falls as 1/N^2
  # (~3e-6 at N = 256, d = 3; ~1e-8 at N = 4096): P_min = 1e-7 and 1.5 decades below
  # that point reach both (docs/stages/packings.md).
  P_min: 1.0e-7
  isostatic_decades: 1.5
  n_per_decade: 100
  P_tolerance: 1.0e-5
  residual_tolerance: 1.0e-10
localpressure:
  m: 50
  n_clusters: 10000
forcevolume:
  # What Fig. 2, the gamma/C fits and the entropy comparison need: every Delta Z up to 40
  # (40 e-folds of V_f), at most 2 packings per Delta Z per series (40 per Delta Z over the
  # 20 seeds), 4 runs of 250 particles. Delta Z = 100 is an option (max_delta_z here and
  # rigidity.sss_max_delta_z): its cost per step is in docs/stages/forcevolume.md.
  max_delta_z: 40
  max_per_delta_z: 2
  exact_max_delta_z: 6
  n_runs: 4
  n_particles: 250
rigidity:
  # The SSS basis only where the force volume uses it: Delta Z <= its max_delta_z, and
  # only the 2 steps per Delta Z it picks (sss_max_per_delta_z = forcevolume's
  # max_per_delta_z; the validation refuses any other value but 0). The Delta Z counting
  # runs at every step; rank(R) there only validates it (N_contact - rank(R) = Delta Z + 1),
  # so it runs at the basis steps and one step in ten, which keeps that check at every
  # part of the ladder (10 per decade) at a tenth of its cost (docs/stages/rigidity.md).
  sss_max_delta_z: 40
  sss_max_per_delta_z: 2
  rank_every: 10
angoricity:
  fit_P_max: 1.0e-1
  n_bootstrap: 1000
figures:
  main_system: {d: 3, N: 1024}
scaling:
  n_bootstrap: 1000
