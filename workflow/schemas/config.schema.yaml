$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  Configuration of one scene of the jamming workflow. Every scene (config.yaml,
  configs/*.yaml) is validated against this schema before any job starts; defaults are
  filled in here. Checks that relate several keys (N against m and the box, pressure
  ordering) are done by jamming.config.check_scene right after.
type: object
additionalProperties: false
properties:
  scene:
    type: string
    description: Name of the scene (recorded in the report).
    default: default
  seeds:
    type: array
    description: Seeds of the independent ladder series for every (d, N).
    items: {type: integer, minimum: 0}
    minItems: 1
    uniqueItems: true
    default: [0, 1, 2, 3]
  systems:
    type: array
    description: The (d, N) combinations of the scene.
    minItems: 1
    items:
      type: object
      additionalProperties: false
      required: [d, N]
      properties:
        d: {type: integer, minimum: 2, maximum: 8, description: spatial dimension}
        N: {type: integer, minimum: 4, maximum: 65536, description: number of particles}
  packing:
    type: object
    additionalProperties: false
    default: {}
    properties:
      P_start:
        type: number
        exclusiveMinimum: 0
        default: 1.0e-2
        description: Pressure of the first packing, set from random positions.
      P_max:
        type: number
        exclusiveMinimum: 0
        default: 1.0e-1
        description: High end of the ladder (the paper goes to about 1).
      P_floor:
        type: number
        exclusiveMinimum: 0
        default: 1.0e-12
        description: >
          Safety stop on the way down: the low end is where Delta Z reaches 0, and a series
          that gets below P_floor without reaching it stops there with a warning.
      n_per_decade:
        type: integer
        minimum: 1
        default: 100
        description: Logarithmically spaced ladder steps per decade of pressure.
      P_tolerance:
        type: number
        exclusiveMinimum: 0
        maximum: 1.0e-2
        default: 1.0e-5
        description: Accept a step when |P/P_target - 1| <= P_tolerance.
      residual_tolerance:
        type: number
        exclusiveMinimum: 0
        maximum: 1.0e-4
        default: 1.0e-10
        description: Max net force on a non-rattler over mean contact force.
      max_adjustments:
        type: integer
        minimum: 1
        default: 30
        description: Secant density adjustments allowed per ladder step.
      plateau_decades:
        type: number
        exclusiveMinimum: 0
        default: 2.0
        description: >
          The low end is where Delta Z reaches 0, or where the contact network has not
          changed over this many decades of pressure (forces then only scale with P and
          Delta Z stays put as P -> 0).
      max_fire_iterations:
        type: integer
        minimum: 1
        default: 2000000
        description: >
          FIRE iteration budget of one minimisation (all retries together); a step that
          exceeds it stops the series with an error naming d, N, seed, target P and the
          residual reached.
  figure1:
    type: object
    additionalProperties: false
    default: {}
    description: The tiny 2D series of Figure 1, stopped at Delta Z = 1.
    properties:
      d: {type: integer, minimum: 2, maximum: 2, default: 2}
      N: {type: integer, minimum: 6, maximum: 256, default: 16}
      seed:
        type: integer
        minimum: 0
        default: 1
        description: >
          Seed of the Figure 1 series. Whether a 16-particle series passes through
          Delta Z = 1 depends on the seed: with the current ladder, seed 0 stays at
          Delta Z = 2 down to the floor, and seed 1 reaches Delta Z = 1 at 20, 40 and
          100 steps per decade.
  rigidity:
    type: object
    additionalProperties: false
    default: {}
    properties:
      sss_max_delta_z:
        type: integer
        minimum: 0
        default: 40
        description: Store the SSS basis F only for steps with Delta Z up to this.
  forcevolume:
    type: object
    additionalProperties: false
    default: {}
    properties:
      max_delta_z:
        type: integer
        minimum: 0
        default: 40
        description: Compute V_f for every ladder step with Delta Z up to this.
      method:
        type: string
        enum: [auto, exact, montecarlo, rare_event]
        default: auto
      exact_max_delta_z:
        type: integer
        minimum: 0
        maximum: 12
        default: 6
        description: Largest Delta Z for which 'auto' uses the exact (hull) method.
      n_runs:
        type: integer
        minimum: 2
        default: 4
        description: Independent rare-event repeats (the error bar comes from their spread).
      n_particles:
        type: integer
        minimum: 100
        default: 1000
        description: Population size of each rare-event run.
      exact_time_budget:
        type: number
        exclusiveMinimum: 0
        default: 120
        description: >-
          Seconds the exact (hull + triangulation) method may spend on one ladder step
          before it is refused and 'auto' falls back to the rare-event estimator.
  localpressure:
    type: object
    additionalProperties: false
    default: {}
    properties:
      m:
        type: integer
        minimum: 1
        default: 50
        description: Neighbours per cluster (a cluster is a particle and its m nearest).
      n_clusters:
        type: integer
        minimum: 10
        default: 2000
        description: >
          Clusters sampled per packing (distinct seeding particles while n_clusters <= N,
          drawn with replacement beyond; a packing has only N distinct clusters).
      reference_k:
        type: integer
        default: 0
        description: >
          Ladder step whose packing fraction is kappa, the one constant of the series in
          Pi = kappa G / (d (m + 1)) (0 = P_start; the nearest step if absent).
  angoricity:
    type: object
    additionalProperties: false
    default: {}
    properties:
      estimators:
        type: array
        items: {type: string, enum: [logistic, histogram, variance]}
        minItems: 1
        uniqueItems: true
        default: [logistic, histogram, variance]
      main_estimator:
        type: string
        enum: [logistic, histogram, variance]
        default: logistic
      histogram_bins:
        type: integer
        minimum: 3
        default: 10
      fit_P_min:
        type: [number, "null"]
        exclusiveMinimum: 0
        default: null
        description: Low end of the angoricity fit range (null = lowest pressure).
      fit_P_max:
        type: number
        exclusiveMinimum: 0
        default: 1.0e-1
        description: High end of the angoricity fit range.
      n_bootstrap:
        type: integer
        minimum: 10
        default: 200
        description: Bootstrap replicates over whole series (seeds).
      bridge_gaps:
        type: boolean
        default: false
        description: >
          A pair of neighbouring steps whose local pressures do not overlap stops the
          stage with an error naming both pressures (false), or is bridged by the variance
          estimator, which needs no overlap, and recorded as such in the curve (step_method)
          and the fit note (true). Only for ladders too coarse for their clusters (ci).
  scaling:
    type: object
    additionalProperties: false
    default: {}
    description: Fit ranges and bootstrap of the scaling stage (results/tables/summary.csv).
    properties:
      B_min_PN2:
        type: number
        exclusiveMinimum: 0
        default: 10
        description: >
          Fit Delta Z = B N sqrt(P) over the ladder steps with P N^2 >= this (the scaling
          regime P N^2 >> 1; below it Delta Z is O(1)).
      fv_delta_z_min:
        type: integer
        minimum: 0
        default: 1
        description: Smallest Delta Z of the V_f = C gamma^(Delta Z) fit (Delta Z = 0 has V_f = 1 exactly).
      fv_delta_z_max:
        type: [integer, "null"]
        minimum: 1
        default: null
        description: Largest Delta Z of the V_f fit (null = every Delta Z with a force volume).
      n_bootstrap:
        type: integer
        minimum: 0
        default: 200
        description: Bootstrap replicates over whole series (seeds) for every fitted constant.
  figures:
    type: object
    additionalProperties: false
    default: {}
    properties:
      main_system:
        type: object
        additionalProperties: false
        required: [d, N]
        description: The (d, N) of Figure 2 (the paper uses d = 3, N = 1024).
        properties:
          d: {type: integer, minimum: 2, maximum: 8}
          N: {type: integer, minimum: 4}
      formats:
        type: array
        items: {type: string, enum: [pdf, png]}
        default: [pdf, png]
      work_precision:
        type: boolean
        default: true
        description: >
          Also draw the work-precision charts of the force-volume and angoricity
          estimators (quick benchmarks, about a minute in all).
required: [systems]
