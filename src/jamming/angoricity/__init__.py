"""Angoricity alpha(P) from local-pressure samples of neighbouring ladder steps.

Model (docs/science.md section 5): at ladder step k the local pressures follow
p_k(Pi) = Omega(Pi) exp(-alpha_k Pi) / Z_k, so ln(p_j / p_i) = -(alpha_j - alpha_i) Pi + c.
Only differences are identifiable; chaining neighbouring differences gives alpha(P) up to
an additive constant (zero here at the lowest pressure that every series reached, so that
the error bars of the series bootstrap are defined everywhere). The estimators and their
validation (cases T1-T9) are in docs/science.md section 9; the work-precision chart is
drawn by :func:`jamming.angoricity.workprecision.work_precision`.

Modules, in the order of the computation:

- :mod:`~jamming.angoricity.pairs`: one difference alpha_j - alpha_i
  (:func:`pair_difference`; estimators ``"logistic"`` (main), ``"histogram"`` (the
  paper's, biased low), ``"variance"`` (cross-check)), its diagnostics and the shape test;
  :mod:`~jamming.angoricity.logistic` holds its Numba Newton kernel;
- :mod:`~jamming.angoricity.chain`: chaining along a ladder (:func:`chain`) and the fit
  alpha = A (1/P + 1/sqrt(P_c P)) + offset (:func:`fit_angoricity`);
- :mod:`~jamming.angoricity.bootstrap`: several independent series (:class:`Ensemble`)
  and alpha(P) with the bootstrap over whole series (:func:`angoricity_curve`);
- :mod:`~jamming.angoricity.analysis`: the stage on one (d, N) (:func:`analyze`,
  :class:`AngoricitySettings`);
- :mod:`~jamming.angoricity.files`: the ``angoricity_curve`` CSV and ``angoricity_fit``
  JSON, writers and readers (:func:`load_curve`, :func:`load_fit`);
- :mod:`~jamming.angoricity.workprecision`: the estimators' work-precision benchmark on
  synthetic gamma ladders (:mod:`jamming.testsystems.ladders`).

Uncertainties: in code ``.stderr`` (a :class:`PairDifference` is a
:class:`jamming.estimate.Estimate`; its stderr is the iid one, valid only for
independent samples), in files ``<quantity>_err``. The error bars of alpha(P), A and P_c
are bootstrap SDs over whole series (seeds), never over clusters; with one series none
is given (null + a note).

This package must not read packings or compute local pressures
(:mod:`jamming.localpressure` does).
"""

from jamming.angoricity.analysis import (
    SINGLE_SERIES_NOTE,
    AngoricitySettings,
    analyze,
    curve_frame,
    fit_curve,
    ladder_diagnostics,
    system_of,
)
from jamming.angoricity.bootstrap import CurveResult, Ensemble, angoricity_curve, bootstrap_pair
from jamming.angoricity.chain import AngoricityFit, Ladder, chain, fit_angoricity
from jamming.angoricity.files import (
    CURVE_KIND,
    FIT_KIND,
    CurveFile,
    fit_constant,
    fit_path_for,
    load_curve,
    load_fit,
    write_curve,
    write_fit,
)
from jamming.angoricity.logistic import logistic_newton
from jamming.angoricity.pairs import (
    METHODS,
    SEPARATION_LIMIT,
    SHAPE_Z_LIMIT,
    OverlapError,
    PairDiagnostics,
    PairDifference,
    pair_difference,
)

__all__ = [
    "CURVE_KIND",
    "FIT_KIND",
    "METHODS",
    "SEPARATION_LIMIT",
    "SHAPE_Z_LIMIT",
    "SINGLE_SERIES_NOTE",
    "AngoricityFit",
    "AngoricitySettings",
    "CurveFile",
    "CurveResult",
    "Ensemble",
    "Ladder",
    "OverlapError",
    "PairDiagnostics",
    "PairDifference",
    "analyze",
    "angoricity_curve",
    "bootstrap_pair",
    "chain",
    "curve_frame",
    "fit_angoricity",
    "fit_constant",
    "fit_curve",
    "fit_path_for",
    "ladder_diagnostics",
    "load_curve",
    "load_fit",
    "logistic_newton",
    "pair_difference",
    "system_of",
    "write_curve",
    "write_fit",
]
