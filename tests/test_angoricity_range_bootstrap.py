"""The fit range's selection inside the error bars (jamming.angoricity.reselect, refit):
every bootstrap replicate re-finds its range; the leave-one-series-out check.

The synthetic case: scene-like series (jamming.testsystems.ladders) that follow the model
A (1/P + 1/sqrt(P_c P)) up to an onset of their own and leave it above (steps 70 %
smaller), so the range the data select moves with the series drawn. Kept fixed in the
replicates, the range's error bars undercover the truth; re-found, they cover it
(docs/stages/angoricity.md, "Error bars").
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from jamming.angoricity import (
    Ensemble,
    StepCovariance,
    analyze,
    angoricity_curve,
    find_fit_range,
)
from jamming.angoricity.fit import model, range_tops
from jamming.angoricity.reselect import RangeSelector
from jamming.testsystems.ladders import (
    gamma_ladder,
    ladder_alpha,
    ladder_pressures,
    scene_ladder_series,
)

A_TRUE, PC_TRUE = 42.0, 1e-3
P_LADDER = ladder_pressures(20, -6, 0.5)  # the default scene's 20 steps per decade
FAST = {"estimators": ["logistic"], "main_estimator": "logistic", "n_bootstrap": 200}
T95 = stats.t.ppf(0.975, 3)  # 4 series: t with 3 dof


def _leaves_the_model(P_on, delta=0.7):
    """The model up to P_on, then steps (1 - delta) times the model's."""
    truth = ladder_alpha(P_LADDER, A_TRUE, PC_TRUE)
    k = int(np.searchsorted(P_LADDER, P_on))
    out = truth.copy()
    out[k:] = truth[k - 1] + (1 - delta) * (truth[k:] - truth[k - 1])
    return out


def _series_with_onsets(seed, lo=3e-2, hi=1.0):
    """Four scene-like series (N = 256, m = 20, 1000 clusters), each leaving the model at
    its own onset, log-uniform in [lo, hi]."""
    rng = np.random.default_rng(seed)
    onsets = 10 ** rng.uniform(math.log10(lo), math.log10(hi), 4)
    out = []
    for s, P_on in enumerate(onsets):
        one = scene_ladder_series(
            rng, P_LADDER, _leaves_the_model(P_on), n_series=1, N=256, m=20, n_clusters=1000,
            shape=A_TRUE,
        )[0]  # fmt: skip
        one.attrs["seed"] = s
        out.append(one)
    return out


def _ln_Pc_z(doc, err):
    return abs(math.log(doc["P_c"] / PC_TRUE)) / (err / doc["P_c"])


# ------------------------------------------------------------------ the selection itself


def _model_then_bend(rng):
    P = np.logspace(-6, 0, 121)
    d_true = np.diff(model(P, 40.0, 1264.9))
    d_true[P[1:] > 1e-2] *= 0.7
    sigma = 0.02 * np.abs(d_true)
    d = d_true + sigma * rng.normal(size=d_true.size)
    alpha = np.concatenate([[0.0], np.cumsum(d)])
    boot = alpha + np.concatenate(
        [np.zeros((300, 1)), np.cumsum(sigma * rng.normal(size=(300, d.size)), axis=1)], axis=1
    )
    return P, alpha, StepCovariance(sigma), boot


def test_the_selector_on_the_data_is_find_fit_range():
    """Applied to the data, the vectorised selection is find_fit_range: its top, A, c1 and
    offset, with and without a bootstrap noise model; the tops tried are range_tops'."""
    rng = np.random.default_rng(31)
    P, alpha, cov, boot = _model_then_bend(rng)
    for b, n in ((None, 1), (boot, 4)):
        found = find_fit_range(P, alpha, cov, None, None, 0.5, 3.0, 2.0, b, n, 2.0)
        selector = RangeSelector(P, alpha, cov, None, None, 0.5, 3.0, 2.0, b, n, 2.0)
        sel = selector.select(alpha)
        assert found.holds and found.P_max < P[-1]
        assert sel.P_max[0] == found.P_max and not sel.no_range[0]
        assert selector.tops[selector.data_index] == found.P_max
        np.testing.assert_allclose(
            [sel.A[0], sel.c1[0], sel.offset[0]],
            [found.fit.A, found.fit.c1, found.fit.offset],
            rtol=1e-10,
        )
    tops = range_tops(P, P[0], P[-1], 0.5, 2.0)
    np.testing.assert_allclose(selector.tops, tops)
    assert tops[0] == P[-1] and math.log10(tops[-1] / P[0]) >= 2.0
    assert np.allclose(np.diff(np.log10(tops)), -0.25, atol=0.051)  # half a window down


def test_replicates_that_find_no_range_take_the_whole_one_and_are_counted():
    rng = np.random.default_rng(32)
    P, alpha, cov, boot = _model_then_bend(rng)
    selector = RangeSelector(P, alpha, cov, None, None, 0.5, 3.0, 2.0, boot, 4, 2.0)
    d = np.diff(alpha)
    d[P[1:] > 1e-5] *= 0.7  # leaves the model one decade above the lowest step
    broken = np.concatenate([[0.0], np.cumsum(d)])
    sel = selector.select(np.vstack([alpha, broken]))
    assert list(sel.no_range) == [False, True]
    assert sel.P_max[1] == P[-1] and sel.index[1] == 0


def test_jackknife_curves_are_the_curves_without_each_series():
    """Variance estimator (replicates exact from per-series sums): the leave-one-out curve
    of series i is the curve of the other series, to rounding."""
    rng = np.random.default_rng(33)
    P = np.logspace(-4, -2, 11)
    samples = [gamma_ladder(rng, P, 300) for _ in range(4)]
    curve = angoricity_curve(Ensemble(np.arange(11), P, samples), "variance", n_bootstrap=20)
    assert curve.jack_alpha.shape == (4, 11)
    for i in range(4):
        rest = Ensemble(np.arange(11), P, samples[:i] + samples[i + 1 :])
        alone = angoricity_curve(rest, "variance", n_bootstrap=0)
        np.testing.assert_allclose(curve.jack_alpha[i], alone.alpha, rtol=1e-9, atol=1e-9)


# ------------------------------------------------------------------ end to end


def test_a_seed_dependent_onset_moves_the_range_and_the_errors_hold_it():
    """One scene-like case where the range the data find (P_max = 0.56) is one of many the
    replicates find: the fixed-range interval of P_c misses the truth by 6 errors, the
    re-found one holds it; the fit JSON shows the spread and the jackknife."""
    _, doc = analyze(_series_with_onsets(5001), **FAST, collapse_P_max=1.0)
    rng_doc, fixed = doc["fit_range"], doc["errors_fixed_range"]
    assert doc["fit_range"]["holds"] and doc["fit_P_max"] < 1.0
    assert rng_doc["replicates_refound"]
    assert rng_doc["replicate_other_top"] > 0.5
    q = rng_doc["replicate_P_max"]
    assert q["q05"] < q["q95"]
    assert rng_doc["replicate_no_range"] == 0
    assert doc["P_c_err"] > 2 * fixed["P_c_err"] and doc["A_err"] >= fixed["A_err"]
    assert _ln_Pc_z(doc, fixed["P_c_err"]) > T95  # the old error bar: truth outside
    assert doc["P_c_ci"][0] < PC_TRUE < doc["P_c_ci"][1]  # re-found: inside
    assert "re-found in every replicate" in doc["note"]
    jk = doc["jackknife"]
    assert len(jk["series"]) == 4 and all(r["A"] > 0 for r in jk["series"])
    assert jk["P_c_sd"] > 0 and jk["A_sd"] > 0
    assert jk["P_c_sd_over_err"] == pytest.approx(jk["P_c_sd"] / doc["P_c_err"])


def test_model_ladders_keep_their_error_bars():
    """On series that follow the model, re-finding the range costs next to nothing: few
    replicates move, the errors stay near the fixed-range ones, no jackknife warning."""
    rng = np.random.default_rng(34)
    P = ladder_pressures(20, -6, 0.5)
    series = scene_ladder_series(rng, P, ladder_alpha(P, A_TRUE, PC_TRUE), shape=A_TRUE)
    _, doc = analyze(series, **FAST, collapse_P_max=1.0)
    assert doc["fit_P_max"] == pytest.approx(P[-1])
    assert doc["fit_range"]["replicate_other_top"] < 0.1
    assert doc["A_err"] < 1.3 * doc["errors_fixed_range"]["A_err"]
    assert not any("one series dominates" in w for w in doc["warnings"])
    assert doc["jackknife"]["A_sd_over_err"] < 2.0


def test_one_series_moving_the_range_is_warned_by_the_jackknife():
    """Three series leave the model near P = 0.03, one at 0.07: which of them are drawn
    moves the range, and leaving one out moves P_c by more than twice the bootstrap
    error: the jackknife says so, with its SD by its definition."""
    _, doc = analyze(_series_with_onsets(5006, 1e-2, 1e-1), **FAST, collapse_P_max=1.0)
    jk = doc["jackknife"]
    Pc_left = np.array([r["P_c"] for r in jk["series"]])
    assert jk["P_c_sd"] == pytest.approx(
        math.sqrt(3 / 4 * np.sum((Pc_left - Pc_left.mean()) ** 2)), rel=1e-12
    )
    assert len({r["fit_P_max"] for r in jk["series"]}) > 1  # the range moves
    assert jk["P_c_sd_over_err"] > 2.0
    assert any("leaving one series out moves P_c" in w for w in doc["warnings"])


@pytest.mark.slow
def test_re_found_range_errors_cover_where_fixed_range_errors_do_not():
    """40 repeats with seed-dependent onsets (log-uniform in [0.03, 1]). Where the data
    find the departure (the range stops below the top), the 95 % interval of P_c with the
    range re-found in every replicate covers the truth at about the nominal rate, the
    fixed-range one does not. Where the departure is not found (the fit absorbs it into
    P_c, docs: "Where it fails"), no error bar covers: that is counted, not asserted away."""
    refound, fixed, undetected = [], [], 0
    for r in range(40):
        _, doc = analyze(_series_with_onsets(5000 + r), **FAST, collapse_P_max=1.0)
        if doc["fit_P_max"] >= P_LADDER[-1] * (1 - 1e-9):
            undetected += 1
            continue
        refound.append(_ln_Pc_z(doc, doc["P_c_err"]) < T95)
        fixed.append(_ln_Pc_z(doc, doc["errors_fixed_range"]["P_c_err"]) < T95)
    assert len(refound) >= 20 and undetected <= 20
    assert np.mean(refound) >= 0.9
    assert np.mean(fixed) <= np.mean(refound) - 0.1
