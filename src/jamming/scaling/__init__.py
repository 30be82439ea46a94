"""Fitted constants of the paper: B, C, gamma, P_c, A, h_f, delta z_c, and h_f from entropy.

One row of ``results/tables/summary.csv`` per (d, N), from the results files of the
earlier stages (docs/science.md section 6):

- ``B``: Delta Z = B N sqrt(P), least squares through the origin over the ladder steps with
  P N^2 >= ``min_pn2`` (the scaling regime) and P <= ``max_P`` (near jamming), all series
  pooled. ``B_d`` is the same fit
  pooled over every N of the dimension (the paper's B(d)).
- ``C``, ``gamma``: ln V_f = ln C + Delta Z ln gamma, ordinary least squares on the median
  ln V_f at each Delta Z (series pooled), Delta Z in [``dz_min``, ``dz_max``].
- ``P_c``, ``A``: taken from the angoricity stage's fit (``angoricity_fit`` JSON).
- ``h_f = gamma exp(-2 / (B N sqrt(P_c)))`` and ``dz_c = 2 B sqrt(P_c)``.
- ``h_f_entropy``: the second estimate, matching the force-volume entropy
  S_fv = ln P + ln V_f - Delta Z ln h_f to the integral of the measured angoricity.

Errors are bootstrap standard deviations over whole series (seeds).

Modules: :mod:`~jamming.scaling.fits` (the pure fits), :mod:`~jamming.scaling.system`
(one (d, N) with its bootstrap, B(d)), :mod:`~jamming.scaling.inputs` (reading the
earlier stages through their readers), :mod:`~jamming.scaling.summary` (the stage's
files: writer and readers). This package does not compute packings, SSS, force volumes
or angoricities; it only fits what those stages wrote.
"""

from jamming.scaling.fits import (
    LinearFit,
    angoricity_entropy,
    dz_c_from_pc,
    fit_B,
    fit_entropy_h_f,
    fit_force_volume,
    h_f_from_pc,
    median_log_vf,
)
from jamming.scaling.inputs import (
    AngoricityData,
    SeriesSteps,
    load_systems,
    read_angoricity,
    read_forcevolume,
    read_ladder,
)
from jamming.scaling.summary import (
    ENTROPY_KIND,
    FITS_KIND,
    SUMMARY_COLUMNS,
    SUMMARY_KIND,
    ScalingFile,
    load_entropy_curves,
    load_fits,
    load_summary,
    summarize,
    write_summary,
)
from jamming.scaling.system import (
    BootstrapEstimate,
    FitOptions,
    SystemData,
    entropy_curves,
    fit_B_dimension,
    fit_system,
)

__all__ = [
    "ENTROPY_KIND",
    "FITS_KIND",
    "SUMMARY_COLUMNS",
    "SUMMARY_KIND",
    "AngoricityData",
    "BootstrapEstimate",
    "FitOptions",
    "LinearFit",
    "ScalingFile",
    "SeriesSteps",
    "SystemData",
    "angoricity_entropy",
    "dz_c_from_pc",
    "entropy_curves",
    "fit_B",
    "fit_B_dimension",
    "fit_entropy_h_f",
    "fit_force_volume",
    "fit_system",
    "h_f_from_pc",
    "load_entropy_curves",
    "load_fits",
    "load_summary",
    "load_systems",
    "median_log_vf",
    "read_angoricity",
    "read_forcevolume",
    "read_ladder",
    "summarize",
    "write_summary",
]
