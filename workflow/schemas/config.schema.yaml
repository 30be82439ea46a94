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
        P_max:
          type: number
          exclusiveMinimum: 0
          description: >
            The top of this system's ladder where it must lie below packing.P_max: a
            small box in high d (the particles grow with P, and the box must stay wider
            than two diameters, jamming.constants.box_is_wide_enough). Default:
            packing.P_max.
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
        default: 1.0
        description: >
          High end of the ladder: the last target at or below P_max (the paper goes to
          about 1).
      P_min:
        type: number
        exclusiveMinimum: 0
        default: 1.0e-8
        description: >
          Low end of the ladder: the way down goes on to the last target at or above
          P_min (and at least isostatic_decades below the first step with Delta Z = 0),
          following the isostatic network below Delta Z = 0. A P_min below what
          double-double positions resolve at residual_tolerance is refused.
      isostatic_decades:
        type: number
        minimum: 0
        default: 0.0
        description: >
          The way down goes on at least this many decades of P below the first step
          with Delta Z = 0, even past P_min (that step's P falls as 1/N^2, so at large N
          a fixed P_min alone would end close to it). With a value > 0 the way down
          goes on until Delta Z = 0 is reached (down to P_floor at most).
      P_floor:
        type: number
        exclusiveMinimum: 0
        default: 1.0e-12
        description: >
          No target below P_floor, whatever P_min and isostatic_decades ask for (a bound
          on the cost of the isostatic_decades rule; P_floor <= P_min).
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
      protocol:
        type: string
        enum: [continuation, secant]
        default: continuation
        description: >
          How a ladder step reaches its target: "continuation" (linear-response
          predictor, Newton corrector, the secant and FIRE only where the prediction
          fails) or "secant" (every secant trial a FIRE + Newton minimisation; the
          protocol before continuation, kept for comparison).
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
      stop_delta_z:
        type: integer
        minimum: 0
        default: 1
        description: >
          The way down of the Figure 1 series (rule packings, for figure1's d, N, seed)
          stops at its first step with Delta Z <= this; Figure 1 needs a Delta Z = 1
          state and nothing below it.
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
      sss_max_per_delta_z:
        type: integer
        minimum: 0
        default: 0
        description: >-
          The SSS basis only at the steps the force volume can use: at most this many
          steps of each Delta Z <= sss_max_delta_z, chosen as the force volume stage
          chooses them (jamming.forcevolume.series.select_steps), so it must be 0 or
          forcevolume.max_per_delta_z. 0 = every step with Delta Z <= sss_max_delta_z
          (the basis is most of a step's cost at small Delta Z; docs/stages/rigidity.md).
      rank_every:
        type: integer
        minimum: 1
        default: 1
        description: >-
          rank(R) and the smallest singular values (the factorisation of K) at every step
          that gets the basis and at every step with k % rank_every == 0; the other steps
          get the Delta Z counting and the force checks alone (method "counting", rank -1).
          The rank only validates the counting, which a sample of the ladder does
          (docs/stages/rigidity.md); 1 = at every step.
      factorization:
        type: string
        enum: [multifrontal, superlu]
        default: multifrontal
        description: >-
          Factor of K = R'^T R' in the sparse route: multifrontal Cholesky over a nested
          dissection (LAPACK fronts) or scipy's SuperLU (kept for comparison;
          docs/stages/rigidity.md).
  forcevolume:
    type: object
    additionalProperties: false
    default: {}
    properties:
      max_delta_z:
        type: integer
        minimum: 0
        default: 40
        description: Compute V_f for ladder steps with Delta Z up to this.
      max_per_delta_z:
        type: [integer, "null"]
        minimum: 0
        default: 2
        description: >-
          At most this many steps of each Delta Z per series, spread evenly in P (the
          figures need V_f at each Delta Z over series, not every rung); 0 or null =
          every step with Delta Z <= max_delta_z. Left-out steps are not rows of the file
          (its header line `selection` names them; a failed step is a NaN row).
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
        default: 250
        description: >-
          Population size of each rare-event run (the pilot that fixes the schedule has
          half as many). What it buys at Delta Z ~ 100: the speed table of
          docs/stages/forcevolume.md.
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
        type: [number, "null"]
        exclusiveMinimum: 0
        default: null
        description: >
          Cap of the angoricity fit range (null = the top of the ladder). The top of the
          range is found from the data below it: where the residuals leave the model
          (residual_window_decades, residual_z_max).
      fit_min_decades:
        type: number
        exclusiveMinimum: 0
        default: 2.0
        description: >
          Shortest fit range, in decades of P. The top of the range is lowered no further;
          if the model fails on every range of this span, the fit uses the whole range and
          warns that the model does not hold.
      residual_window_decades:
        type: number
        exclusiveMinimum: 0
        default: 0.5
        description: >
          Width, in decades of P, of the windows of whitened difference residuals whose
          sums test the model along the ladder.
      residual_z_max:
        type: number
        exclusiveMinimum: 0
        default: 3.0
        description: >
          A window of residuals summing to more than this many standard deviations means
          the data leave the model there: the top of the fit range moves below it. The
          threshold is family-wise: the chance that any window of a range passes it by
          noise alone equals that of one two-sided test at this many sigma.
      noise_smoothing_decades:
        type: number
        exclusiveMinimum: 0
        default: 2.0
        description: >
          Width, in decades of P, of the window over which the series bootstrap's SDs of
          the differences and of the residuals are averaged (root mean square). With a few
          series they scatter like chi with n-1 degrees of freedom, and together along a
          ladder (one packing per series), so only a wide window averages that out.
      low_branch_x_max:
        type: number
        exclusiveMinimum: 0
        default: 1.0e-2
        description: >
          The 1/P branch: A refitted from the steps with P / P_c below this alone, and
          compared with the whole fit's A.
      crossover_x_min:
        type: number
        exclusiveMinimum: 0
        default: 1.0e-2
        description: Low end, in P / P_c, of the crossover decades that P_c is refitted from.
      crossover_x_max:
        type: number
        exclusiveMinimum: 0
        default: 1.0e+2
        description: High end, in P / P_c, of the crossover decades that P_c is refitted from.
      collapse_P_max:
        type: number
        exclusiveMinimum: 0
        default: 3.0e-2
        description: >
          The collapse diagnostics (decades spanned, median and 90th-percentile deviation
          from x^-1 + x^-1/2, hidden points) are taken over the steps with P up to this.
      collapse_min_decades:
        type: number
        exclusiveMinimum: 0
        default: 5.0
        description: The collapse should span at least this many decades of P (a check, reported).
      collapse_median_max:
        type: number
        exclusiveMinimum: 0
        default: 0.15
        description: Largest median deviation of the collapse that passes its check (reported).
      collapse_p90_max:
        type: number
        exclusiveMinimum: 0
        default: 0.5
        description: Largest 90th-percentile deviation that passes the collapse check (reported).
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
          and the fit note (true). For ladders too coarse for their clusters: the ci
          scene's 5 steps per decade, and the top rungs (P ~ 0.3) of the default and
          medium scenes' 20, where the distributions narrow.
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
      B_max_P:
        type: number
        exclusiveMinimum: 0
        default: 0.1
        description: >
          Fit Delta Z = B N sqrt(P) only over the ladder steps with P <= this (as well as
          P N^2 >= B_min_PN2): the relation is the leading order near jamming, and above
          P ~ 0.1 the contacts saturate and the local exponent d ln(Delta Z) / d ln P falls
          below 1/2. The fit through the origin is dominated by the largest Delta Z, so
          without this bound those steps pull B low.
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
  thinning:
    type: object
    additionalProperties: false
    default: {}
    description: >
      Work-precision of the whole workflow (results/thinning/work_precision.csv,
      docs/stages/thinning.md): the finished scene thinned one knob at a time, the
      constants refitted, each setting priced by the cost model. Nothing is recomputed.
    properties:
      in_all:
        type: boolean
        default: false
        description: >
          Make the thinning tables and charts part of `snakemake` without a target (a
          refit of every system per setting: seconds to minutes). Off: build them with
          the target results/thinning/work_precision.csv.
      strides:
        type: [array, "null"]
        items: {type: integer, minimum: 1}
        default: null
        description: >
          Keep every s-th ladder step: n_per_decade / s steps per decade (s must divide
          the finished scene's n_per_decade; the thinned targets are the coarser
          ladder's exactly). null: every divisor s > 1 that leaves at least 2 steps per
          decade and 6 steps per series (for 20 per decade: 2, 4, 5, 10).
      seeds:
        type: [array, "null"]
        items: {type: integer, minimum: 2}
        default: null
        description: >
          Keep the first n seeds (at least 2, since the errors are bootstraps over
          series). null: 2, n/4, n/2 and 3n/4 of the scene's n seeds, those below n.
      cluster_fractions:
        type: array
        items: {type: number, exclusiveMinimum: 0, maximum: 1}
        default: [0.5, 0.25, 0.1]
        description: Keep this fraction of the local-pressure clusters of every step.
      fv_runs:
        type: array
        items: {type: integer, minimum: 2}
        default: [2]
        description: >
          Rare-event runs per force volume, fewer than forcevolume.n_runs (emulated from
          the recorded error bars: the runs are not in the files).
      fv_per_delta_z:
        type: array
        items: {type: integer, minimum: 1}
        default: [1, 2]
        description: >
          At most this many force-volume steps per Delta Z per series (values at or
          above the scene's own forcevolume.max_per_delta_z are the full setting again).
required: [systems]
