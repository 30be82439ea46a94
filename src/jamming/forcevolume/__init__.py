"""Force volume V_f: the solid angle of a polyhedral cone, by several honest methods.

V_f (docs/science.md section 4) is the area on the unit sphere S^(k-1) of the cone
``K = {x in R^k : C x >= 0}``; for the force volume C = F, an orthonormal basis of the
states of self stress (k = Delta Z + 1). Equivalently ``V = |S^(k-1)| Prob(C z >= 0)``
for z ~ N(0, I_k). Everything is computed and returned in log space, because V_f is
exponentially small in Delta Z (e^-80 at Delta Z ~ 12 for pinched cones). Which method
works where, and why, is docs/science.md section 8.

The modules, in the order a cone goes through them:

- ``result``: :class:`SolidAngleResult` (a ``jamming.estimate.Estimate``) and the refusals;
- ``cone``: preparation and reduction to the irredundant constraints;
- ``exact``: closed forms (arc, Van Oosterom-Strackee fan, simplicial cones via Botev);
- ``orthant``: Botev's minimax-tilted Gaussian orthant probabilities;
- ``cubature``: triangulation + Grundmann-Moeller cubature, Qhull in a guarded child;
- ``rare_event`` (with ``gaussian_fit`` and ``rare_event_kernels``): tempered SMC for
  exponentially small probabilities;
- ``solid_angle``: the dispatcher, ``solid_angle`` and ``force_volume``;
- ``series``: every ladder step of a rigidity series, and the ``forcevolume_series`` file;
- ``workprecision``: the work-precision benchmark the workflow draws.

This package must not touch files except through ``series`` and ``workprecision``.
"""

from jamming.forcevolume.cone import (
    Cone,
    ReducedCone,
    interior_direction,
    prepare_cone,
    reduce_cone,
    reduce_constraints,
    slice_coordinates,
)
from jamming.forcevolume.cubature import grundmann_moeller_rule
from jamming.forcevolume.exact import van_oosterom_strackee
from jamming.forcevolume.orthant import OrthantResult, orthant_probability
from jamming.forcevolume.result import (
    ExactRefused,
    InsufficientHits,
    SolidAngleError,
    SolidAngleResult,
    log_sphere_area,
)
from jamming.forcevolume.series import (
    COLUMNS,
    KIND,
    ForceVolumeSeries,
    SeriesSettings,
    force_volume_row,
    forcevolume_series,
    load_forcevolume,
    rigidity_steps,
    source_identity,
    step_rng,
    write_forcevolume,
)
from jamming.forcevolume.solid_angle import METHODS, force_volume, solid_angle

__all__ = [
    "COLUMNS",
    "KIND",
    "METHODS",
    "Cone",
    "ExactRefused",
    "ForceVolumeSeries",
    "InsufficientHits",
    "OrthantResult",
    "ReducedCone",
    "SeriesSettings",
    "SolidAngleError",
    "SolidAngleResult",
    "force_volume",
    "force_volume_row",
    "forcevolume_series",
    "grundmann_moeller_rule",
    "interior_direction",
    "load_forcevolume",
    "log_sphere_area",
    "orthant_probability",
    "prepare_cone",
    "reduce_cone",
    "reduce_constraints",
    "rigidity_steps",
    "slice_coordinates",
    "solid_angle",
    "source_identity",
    "step_rng",
    "van_oosterom_strackee",
    "write_forcevolume",
]
