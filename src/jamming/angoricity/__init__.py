"""Angoricity alpha(P) from local-pressure samples of neighbouring ladder steps.

Model (docs/science.md section 5): at ladder step k the local pressures follow
p_k(Pi) = Omega(Pi) exp(-alpha_k Pi) / Z_k, so ln(p_j / p_i) = -(alpha_j - alpha_i) Pi + c.
Only differences are identifiable; chaining neighbouring differences gives alpha(P) up to
an additive constant (zero here at the lowest pressure that every series reached, so that
the error bars of the series bootstrap are defined everywhere). The estimators and their
validation (cases T1-T9; the fit T10-T13) are in docs/science.md section 9; the work-precision chart is
drawn by :func:`jamming.angoricity.workprecision.work_precision`.

Modules, in the order of the computation:

- :mod:`~jamming.angoricity.pairs`: one difference alpha_j - alpha_i
  (:func:`pair_difference`; estimators ``"logistic"`` (main), ``"histogram"`` (the
  paper's, biased low), ``"variance"`` (cross-check)), its diagnostics and the shape test;
  :mod:`~jamming.angoricity.logistic` holds its Numba Newton kernel;
- :mod:`~jamming.angoricity.chain`: chaining along a ladder (:func:`chain`);
- :mod:`~jamming.angoricity.bootstrap`: several independent series (:class:`Ensemble`)
  and alpha(P) with the bootstrap over whole series (:func:`angoricity_curve`);
- :mod:`~jamming.angoricity.fit`: the fit alpha = A (1/P + 1/sqrt(P_c P)) + offset, GLS
  on the differences (:func:`fit_angoricity`), and the fit range found from the data
  (:func:`find_fit_range`);
- :mod:`~jamming.angoricity.refit`: one estimator's fit with errors from refitting every
  bootstrap replicate, the paper's two branches and the warnings (:func:`fit_curve`);
- :mod:`~jamming.angoricity.collapse`: the scaled points of Fig. 3 and the collapse
  numbers (:func:`scaled_points`, :func:`collapse_stats`);
- :mod:`~jamming.angoricity.draws`: draws of the scaled curve for downstream bootstraps
  (:func:`draw_scaled_curves`);
- :mod:`~jamming.angoricity.settings` and :mod:`~jamming.angoricity.analysis`: the
  stage on one (d, N) (:class:`AngoricitySettings`, :func:`analyze`);
- :mod:`~jamming.angoricity.files`: the ``angoricity_curve`` CSV and ``angoricity_fit``
  JSON, writers and readers (:func:`load_curve`, :func:`load_fit`);
- benchmarks, not used by the stage: :mod:`~jamming.angoricity.workprecision` (the
  estimators' work-precision on synthetic gamma ladders, :mod:`jamming.testsystems.ladders`),
  :mod:`~jamming.angoricity.fitcheck` (the fit's coverage, bias and warnings over repeats
  of scene-like ladders) and :mod:`~jamming.angoricity.evidence` (a scene's data against
  the model: m = 20 against m = 50, histogram against binless).

Uncertainties: in code ``.stderr`` (a :class:`PairDifference` is a
:class:`jamming.estimate.Estimate`; its stderr is the iid one, valid only for
independent samples), in files ``<quantity>_err``. The error bars of alpha - offset, A
and P_c come from the bootstrap over whole series (seeds), never over clusters, with A,
c1 and the offset refitted in every replicate; with one series none is given (null + a
note).

This package must not read packings or compute local pressures
(:mod:`jamming.localpressure` does).
"""

from jamming.angoricity.analysis import analyze, curve_frame, ladder_diagnostics, system_of
from jamming.angoricity.bootstrap import CurveResult, Ensemble, angoricity_curve, bootstrap_pair
from jamming.angoricity.chain import Ladder, chain
from jamming.angoricity.collapse import collapse_stats, master_curve, scaled_points
from jamming.angoricity.draws import ScaledCurveDraws, draw_scaled_curves, has_curve_draws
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
from jamming.angoricity.fit import (
    AngoricityFit,
    FitRange,
    ResidualNoise,
    StepCovariance,
    find_fit_range,
    fit_angoricity,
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
from jamming.angoricity.refit import SINGLE_SERIES_NOTE, FitOutput, fit_curve, step_covariance
from jamming.angoricity.reselect import RangeSelector, Selection
from jamming.angoricity.settings import AngoricitySettings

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
    "FitOutput",
    "FitRange",
    "Ladder",
    "OverlapError",
    "PairDiagnostics",
    "PairDifference",
    "RangeSelector",
    "ResidualNoise",
    "ScaledCurveDraws",
    "Selection",
    "StepCovariance",
    "analyze",
    "angoricity_curve",
    "bootstrap_pair",
    "chain",
    "collapse_stats",
    "curve_frame",
    "draw_scaled_curves",
    "find_fit_range",
    "fit_angoricity",
    "fit_constant",
    "fit_curve",
    "fit_path_for",
    "has_curve_draws",
    "ladder_diagnostics",
    "load_curve",
    "load_fit",
    "logistic_newton",
    "master_curve",
    "pair_difference",
    "scaled_points",
    "step_covariance",
    "system_of",
    "write_curve",
    "write_fit",
]
