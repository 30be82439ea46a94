# The default scene: every figure with the paper's four dimensions, in <= 15 minutes on a
# 2-core laptop from a fresh clone (`make figures`; measured: docs/results.md).
scene: default
seeds: [0, 1, 2, 3]
systems:
  - {d: 2, N: 256}
  - {d: 3, N: 256}
  - {d: 4, N: 256}
  # d = 5 at N = 144: the particles grow with P, as (phi / phi_J)^(1/5), and in d = 5
  # phi doubles from jamming (0.31) to P_max = 0.316 (~0.68), so the box must be checked
  # at the top of the ladder: jamming.constants.smallest_n(5, 0.316) = 138 (N = 128 stopped
  # at its last step: "box_length 2.32487 is too small for diameters up to 1.16979", and
  # is refused now). 144 leaves room for the secant's trial steps. The physics needs no
  # more: Delta Z = 0 falls at P ~ (B N)^-2 ~ 1e-7, above P_min (docs/results.md).
  - {d: 5, N: 144}
packing:
  P_start: 1.0e-2
  # 0.316 is the first rung above 0.3 at 20 per decade
  P_max: 3.2e-1
  P_min: 1.0e-8
  # 20 per decade (the paper: 100): Fig. 3 and the collapse need the decades, not the
  # density; 150 steps per series from 1e-8 to 0.32.
  n_per_decade: 20
localpressure:
  # m = 20 (the paper: 50): A / (d m) depends on m (docs/results.md), and 1000 clusters
  # per step keep the local pressure a small part of the scene.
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
rigidity:
  # The SSS basis only where the force volume uses it (max_delta_z above); the counting
  # check runs at every step.
  sss_max_delta_z: 16
angoricity:
  # At 20 steps per decade the local pressures of the top rungs (P ~ 0.3) can fail to
  # overlap in d = 5, N = 144 (m = 20: a run at 174019b stopped at P = 0.28..0.32, the
  # run before it did not): the variance estimator bridges such a pair, recorded in the
  # curve's step_method, as in the medium scene.
  bridge_gaps: true
figures:
  main_system: {d: 3, N: 256}
thinning:
  # The work-precision tables and charts of the whole workflow (docs/stages/thinning.md)
  # are part of the default run: a refit per setting, about half a CPU-minute here.
  in_all: true
