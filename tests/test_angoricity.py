"""Angoricity estimators on synthetic data with known answers (docs/science.md section 9,
cases T1-T9).

Gamma-distributed local pressures Pi ~ Gamma(k, rate alpha) are exactly of the form
Omega(Pi) exp(-alpha Pi) with Omega = Pi^(k-1): the rate is the angoricity (the ladders
are in jamming.testsystems.ladders).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from jamming import io
from jamming.angoricity import (
    METHODS,
    Ensemble,
    OverlapError,
    analyze,
    angoricity_curve,
    chain,
    fit_angoricity,
    load_curve,
    load_fit,
    logistic_newton,
    pair_difference,
    write_fit,
)
from jamming.estimate import Estimate
from jamming.testsystems.ladders import (
    LADDER_A,
    LADDER_P_C,
    LADDER_SHAPE,
    SyntheticSeries,
    gamma_ladder,
    gamma_pair_sd,
    gaussian_tail_samples,
    ladder_alpha,
    lattice_cluster_samples,
)

K, A_TRUE, PC_TRUE = LADDER_SHAPE, LADDER_A, LADDER_P_C  # A = 0.7 d m with d = 2, m = 50


# ------------------------------------------------------------------ logistic kernel


def test_logistic_newton_matches_numpy_reference():
    """The Numba Newton kernel against a plain-NumPy IRLS written independently."""
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(0, 1, 400), rng.normal(0.7, 1.2, 300)])
    y = np.concatenate([np.zeros(400), np.ones(300)])
    w = rng.integers(1, 4, x.size).astype(float)
    X = np.column_stack([np.ones_like(x), x, x**2])
    beta, cov, ok, _ = logistic_newton(X, y, w, np.zeros(3))
    ref = np.zeros(3)
    for _ in range(50):
        p = 1 / (1 + np.exp(-X @ ref))
        H = X.T @ (X * (w * p * (1 - p))[:, None])
        ref = ref + np.linalg.solve(H, X.T @ (w * (y - p)))
    p = 1 / (1 + np.exp(-X @ ref))
    H = X.T @ (X * (w * p * (1 - p))[:, None])
    assert ok
    np.testing.assert_allclose(beta, ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cov, np.linalg.inv(H), rtol=1e-8)


# ------------------------------------------------------------------ T1 one pair


@pytest.mark.parametrize("method", METHODS)
def test_pair_recovers_difference_within_stated_uncertainty(method):
    rng = np.random.default_rng(11)
    n, a1, a2 = 5000, 70.0, 70.0 / 1.023
    r = pair_difference(rng.gamma(K, 1 / a1, n), rng.gamma(K, 1 / a2, n), method)
    sd = gamma_pair_sd(n)
    assert abs(r.value - (a2 - a1)) < 4 * sd
    # The stated (iid) stderr is the Cramer-Rao one for these independent samples.
    assert r.stderr == pytest.approx(sd, rel=0.15)
    assert r.diagnostics.separation == pytest.approx(0.023 * math.sqrt(K), rel=0.3)
    assert not r.diagnostics.shape_changed
    # One estimate shape: value, stderr, converged, diagnostics.
    assert isinstance(r, Estimate) and r.converged and r.method == method


@pytest.mark.slow
def test_pair_logistic_unbiased_and_stderr_honest_over_seeds():
    n, a1, a2 = 1000, 70.0, 70.0 / 1.023
    values, errs = [], []
    for seed in range(200):
        rng = np.random.default_rng(1000 + seed)
        r = pair_difference(rng.gamma(K, 1 / a1, n), rng.gamma(K, 1 / a2, n), shape_test=False)
        values.append(r.value)
        errs.append(r.stderr)
    values = np.array(values)
    se_mean = values.std(ddof=1) / math.sqrt(values.size)
    assert abs(values.mean() - (a2 - a1)) < 3 * se_mean
    assert np.mean(errs) == pytest.approx(values.std(ddof=1), rel=0.15)


# ------------------------------------------------------------------ T2/T3 ladders


P_LADDER = np.logspace(-4, -2, 41)  # 20 per decade, crossover inside


def test_ladder_recovers_A_and_Pc_logistic_and_variance():
    rng = np.random.default_rng(5)
    states = gamma_ladder(rng, P_LADDER, 5000)
    truth = ladder_alpha(P_LADDER)
    span = truth[0] - truth[-1]
    for method in ("logistic", "variance"):
        lad = chain(states, P_LADDER, method, shape_test=False)
        end = lad.alpha[-1] - (truth[-1] - truth[0])
        assert abs(end) < 0.02 * span, method
        fit = fit_angoricity(lad.P, lad.alpha, lad.step_stderr)
        assert fit.A == pytest.approx(A_TRUE, rel=0.03), method
        assert fit.P_c == pytest.approx(PC_TRUE, rel=0.15), method
        # The iid step errors are right for iid samples: chi2/dof ~ 1.
        assert 0.5 < fit.chi2_dof < 1.6, method


def test_histogram_bias_is_visible_and_logistic_is_not():
    """Few samples, fine ladder: the paper's histogram method flattens every step."""
    rng = np.random.default_rng(8)
    P = np.logspace(-4, -2, 101)
    states = gamma_ladder(rng, P, 200)
    hist10 = chain(states, P, "histogram", bins=10, shape_test=False)
    hist30 = chain(states, P, "histogram", bins=30, shape_test=False)
    logi = chain(states, P, "logistic", shape_test=False)
    true_end = ladder_alpha(P)[-1] - ladder_alpha(P)[0]
    # Measured over seeds 0-3: 10 bins 9-14% low, 30 bins 23-33% low, logistic +0-2%.
    assert hist10.alpha[-1] / true_end < 0.95
    assert hist30.alpha[-1] / true_end < 0.85
    assert logi.alpha[-1] / true_end == pytest.approx(1.0, abs=0.03)


def test_nongamma_density_of_states_logistic_recovers_and_gamma_fit_does_not():
    rng = np.random.default_rng(9)
    P = np.logspace(-4, -2, 21)
    alpha = ladder_alpha(P)
    c = 0.25 * alpha.min() ** 2 / K
    states = [gaussian_tail_samples(rng, a, 5000, c) for a in alpha]
    lad = chain(states, P, "logistic", shape_test=False)
    fit = fit_angoricity(lad.P, lad.alpha, lad.step_stderr)
    assert fit.A == pytest.approx(A_TRUE, rel=0.03)
    assert fit.P_c == pytest.approx(PC_TRUE, rel=0.15)
    # A per-state parametric gamma (rate = k_hat / mean) is far off: nobody should
    # "simplify" to it. Moment estimate of the shape, as close to the MLE here.
    rates = np.array([s.mean() / s.var() for s in states])
    param = fit_angoricity(P, rates - rates[0])
    # Measured: A about 50% high and no crossover at all (c1 < 0).
    assert param.A / A_TRUE - 1 > 0.15
    assert not (PC_TRUE / 3 < param.P_c < 3 * PC_TRUE)


# ------------------------------------------------------------------ T4 the fit


def test_fit_noiseless_exact_and_range():
    P = np.logspace(-6, -1, 60)
    alpha = ladder_alpha(P, A=123.4, P_c=3.3e-4) - 5.67e7
    fit = fit_angoricity(P, alpha)
    assert fit.A == pytest.approx(123.4, rel=1e-10)
    assert fit.P_c == pytest.approx(3.3e-4, rel=1e-10)
    assert fit.offset == pytest.approx(-5.67e7, rel=1e-10)
    # A range: corrupt the high end; a fit below it is still exact.
    bad = alpha.copy()
    bad[P > 1e-2] += 1e5
    part = fit_angoricity(P, bad, P_max=1e-2)
    assert part.A == pytest.approx(123.4, rel=1e-10)
    assert part.P_max == 1e-2 and part.n_points == int((P <= 1e-2).sum())
    with pytest.raises(ValueError, match="fit range"):
        fit_angoricity(P, alpha, P_min=0.5, P_max=0.9)
    with pytest.raises(ValueError, match="ascending"):
        fit_angoricity(P[::-1], alpha[::-1])


def test_fit_pure_inverse_pressure_has_no_crossover():
    P = np.logspace(-5, -2, 20)
    fit = fit_angoricity(P, 50 / P)
    assert fit.A == pytest.approx(50, rel=1e-10)
    assert abs(fit.c1) < 1e-6 * 50 / math.sqrt(P.min()) or math.isnan(fit.P_c)


# ------------------------------------------------------------------ T5 invariances


@pytest.mark.parametrize("method", METHODS)
def test_invariances_scale_reverse_permute(method):
    rng = np.random.default_rng(12)
    xi, xj = rng.gamma(K, 1 / 70, 3000), rng.gamma(K, 1 / 67, 3000)
    base = pair_difference(xi, xj, method)
    scaled = pair_difference(2.5e-7 * xi, 2.5e-7 * xj, method)
    assert scaled.value == pytest.approx(base.value / 2.5e-7, rel=1e-9)
    assert scaled.stderr == pytest.approx(base.stderr / 2.5e-7, rel=1e-9)
    assert pair_difference(xj, xi, method).value == pytest.approx(-base.value, rel=1e-9)
    perm = pair_difference(rng.permutation(xi), rng.permutation(xj), method)
    assert perm.value == pytest.approx(base.value, rel=1e-9)


def test_reversed_ladder_flips_sign_and_reference_is_lowest_pressure():
    rng = np.random.default_rng(13)
    P = np.logspace(-3, -2, 11)
    states = gamma_ladder(rng, P, 2000)
    up = chain(states, P, shape_test=False)
    assert up.alpha[0] == 0.0 and np.all(np.diff(up.alpha) < 0)  # alpha falls with P
    # Walking down instead: every difference from the top, summed, is minus the total.
    down = sum(
        pair_difference(states[a + 1], states[a], shape_test=False).value for a in range(P.size - 1)
    )
    assert down == pytest.approx(-up.alpha[-1], rel=1e-9)
    # Input order does not matter: chain sorts by P.
    shuffled = np.random.default_rng(0).permutation(P.size)
    again = chain([states[i] for i in shuffled], P[shuffled], shape_test=False)
    np.testing.assert_allclose(again.alpha, up.alpha, rtol=1e-12)


# ------------------------------------------------------------------ T6 failures


@pytest.mark.parametrize("method", ["logistic", "histogram", "variance"])
def test_no_overlap_raises_naming_both_pressures(method):
    rng = np.random.default_rng(14)
    xi, xj = rng.gamma(K, 1 / 70, 5000), rng.gamma(K, 3 / 70, 5000)
    with pytest.raises(OverlapError, match=r"P=0\.001.*P=0\.003"):
        pair_difference(xi, xj, method, P_i=1e-3, P_j=3e-3)
    with pytest.raises(OverlapError):
        pair_difference(rng.uniform(0, 1, 500), rng.uniform(2, 3, 500), method)


def test_variance_without_overlap_returns_exact_value_and_reports_it():
    rng = np.random.default_rng(15)
    xi, xj = rng.gamma(K, 1 / 70, 5000), rng.gamma(K, 3 / 70, 5000)
    r = pair_difference(xi, xj, "variance", require_overlap=False)
    assert r.value == pytest.approx(70 / 3 - 70, rel=0.03)
    assert r.diagnostics.overlap_i < 0.01 and r.diagnostics.separation > 5
    with pytest.raises(ValueError, match="only allowed"):
        pair_difference(xi, xj, "logistic", require_overlap=False)


def test_near_separation_raises_for_logistic():
    rng = np.random.default_rng(16)
    xi = np.concatenate([rng.uniform(0, 1, 3000), np.linspace(0.999, 1.0, 12)])
    xj = np.concatenate([rng.uniform(1, 2, 3000), np.linspace(0.999, 1.0, 12)])
    with pytest.raises(OverlapError, match="separate"):
        pair_difference(xi, xj, "logistic", P_i=1.0, P_j=2.0, shape_test=False)


def test_histogram_needs_three_populated_bins():
    rng = np.random.default_rng(17)
    xi, xj = rng.gamma(K, 1 / 70, 400), rng.gamma(K, 1 / 55, 400)
    with pytest.raises(OverlapError, match="histogram bins"):
        pair_difference(xi, xj, "histogram", bins=10, min_count=60)


def test_bad_arguments():
    x = np.ones(10) + np.arange(10)
    with pytest.raises(ValueError, match="method"):
        pair_difference(x, x, "bayes")
    with pytest.raises(ValueError, match="NaN"):
        pair_difference(np.array([1.0, np.nan, 2.0]), x)
    with pytest.raises(ValueError, match="at least 2"):
        pair_difference([1.0], x)
    with pytest.raises(ValueError, match="weights"):
        pair_difference(x, x, weights_i=-np.ones(10))
    with pytest.raises(ValueError, match="zero variance"):
        pair_difference(np.ones(10), x)


# ------------------------------------------------------------------ T7 shape change


def test_shape_change_apparent_value_and_flag():
    rng = np.random.default_rng(18)
    n = 100_000
    xi, xj = rng.gamma(70, 1 / 70, n), rng.gamma(71, 1.023 / 70, n)
    true_tilt = 70 / 1.023 - 70
    apparent = true_tilt - 1.0 / 1.0  # Delta alpha - Delta k / <Pi>_i
    for method in ("logistic", "variance"):
        r = pair_difference(xi, xj, method, shape_test=False)
        assert r.value == pytest.approx(apparent, rel=0.05), method
    xi, xj = rng.gamma(70, 1.0, 20000), rng.gamma(75, 1.0, 20000)
    r = pair_difference(xi, xj)
    assert r.diagnostics.shape_changed and r.diagnostics.shape_z > 3
    assert r.diagnostics.shape_dk == pytest.approx(5, abs=3 * r.diagnostics.shape_dk_stderr)
    assert r.diagnostics.k_eff_j - r.diagnostics.k_eff_i == pytest.approx(5, abs=2.5)


def test_no_shape_flag_for_pure_tilts_along_a_ladder():
    rng = np.random.default_rng(19)
    P = np.logspace(-3, -2, 21)
    lad = chain(gamma_ladder(rng, P, 3000), P)
    flagged = sum(p.diagnostics.shape_changed for p in lad.pairs)
    assert flagged <= 1 and abs(lad.shape_z_total) < 3


# ------------------------------------------------------------------ T9 TI failure


def test_sharp_crossover_breaks_variance_not_logistic():
    """Omega = Pi^69 + c Pi^89: the state mixes Gamma(70) and Gamma(90), 50/50 at alpha*."""
    rng = np.random.default_rng(20)
    a_star, lam, n = 1.0, 1.26, 40000
    log_c = math.lgamma(70) - math.lgamma(90) + 20 * math.log(a_star)  # equal weights at a*

    def sample(alpha):
        lw70 = math.lgamma(70) - 70 * math.log(alpha)
        lw90 = log_c + math.lgamma(90) - 90 * math.log(alpha)
        p90 = 1 / (1 + math.exp(lw70 - lw90))
        heavy = rng.uniform(size=n) < p90
        return np.where(heavy, rng.gamma(90, 1 / alpha, n), rng.gamma(70, 1 / alpha, n))

    a1, a2 = a_star * math.sqrt(lam), a_star / math.sqrt(lam)
    xi, xj = sample(a1), sample(a2)
    truth = a2 - a1
    logi = pair_difference(xi, xj, "logistic", shape_test=False)
    var = pair_difference(xi, xj, "variance", shape_test=False)
    assert logi.value == pytest.approx(truth, rel=0.03)
    assert var.value / truth - 1 > 0.2
    # The cross-check fires: the two disagree by many standard errors.
    assert abs(var.value - logi.value) > 5 * logi.stderr


# ------------------------------------------------------------------ T8 correlated clusters


@pytest.mark.slow
def test_series_bootstrap_is_honest_and_cluster_bootstrap_is_not():
    a1, a2 = 70.0, 70.0 / 1.023
    truth = a2 - a1
    rng = np.random.default_rng(21)
    # Many packings x few clusters: the series bootstrap matches the true spread.
    values, boot_se = [], []
    for _ in range(60):
        si, sj = lattice_cluster_samples(rng, a1, 40, 50), lattice_cluster_samples(rng, a2, 40, 50)
        ens = Ensemble(np.array([0, 1]), np.array([1.0, 1.023]), [[x, y] for x, y in zip(si, sj)])
        curve = angoricity_curve(ens, "logistic", n_bootstrap=100, rng=rng)
        values.append(curve.alpha[1])
        boot_se.append(curve.alpha_stderr[1])
    values = np.array(values)
    true_sd = values.std(ddof=1)
    assert abs(values.mean() - truth) < 3 * true_sd / math.sqrt(values.size)
    assert 1 / 1.5 < np.mean(boot_se) / true_sd < 1.5
    # One packing x 2000 clusters: resampling clusters (or the iid stderr) is far too small.
    values, cluster_se, iid_se = [], [], []
    for rep in range(60):
        xi = lattice_cluster_samples(rng, a1, 1, 2000)[0]
        xj = lattice_cluster_samples(rng, a2, 1, 2000)[0]
        r = pair_difference(xi, xj, shape_test=False)
        values.append(r.value)
        iid_se.append(r.stderr)
        if rep < 5:
            boots = [
                pair_difference(
                    rng.choice(xi, xi.size), rng.choice(xj, xj.size), shape_test=False
                ).value
                for _ in range(100)
            ]
            cluster_se.append(np.std(boots, ddof=1))
    true_sd = np.std(values, ddof=1)
    assert true_sd / np.mean(cluster_se) > 3
    assert true_sd / np.mean(iid_se) > 3


# ------------------------------------------------------------------ ensemble + outputs


def test_analyze_many_series_bootstrap_and_outputs(tmp_path):
    rng = np.random.default_rng(22)
    P = np.logspace(-4, -2, 21)
    series = [
        SyntheticSeries(P * (1 + 1e-6 * rng.normal(size=P.size)), gamma_ladder(rng, P, 400))
        for _ in range(6)
    ]
    # One series misses its lowest step: pairs use only the series having both steps.
    series[0] = SyntheticSeries(
        P[1:], [series[0].samples(k) for k in range(1, 21)], ks=np.arange(1, 21)
    )
    # And one more reaches a step no other series reached: left out (no bootstrap spread).
    extra = gamma_ladder(rng, np.array([P[0] / 1.26]), 400)[0]
    series[1] = SyntheticSeries(
        np.concatenate([[P[0] / 1.26], P]),
        [extra] + [series[1].samples(k) for k in range(21)],
        ks=np.arange(-1, 21),
    )
    frame, doc = analyze(series, n_bootstrap=40, seed=1)
    assert set(frame["estimator"]) == set(METHODS)
    main = frame[frame.estimator == "logistic"]
    assert list(main["k"]) == list(range(21)) and doc["steps_dropped"] == 1
    assert "single series" in doc["note"]
    # Reference: the lowest step every series reached (k = 1), where alpha = 0 exactly.
    assert doc["reference_k"] == 1 and main["alpha"].iloc[1] == 0.0 and main["alpha"].iloc[0] > 0
    assert main["step_n_series"].iloc[1] == 5 and main["step_n_series"].iloc[2] == 6
    # alpha_err is the error of alpha - offset (the offset refitted in every replicate):
    # defined at every step, the reference included, and honest against the truth, which
    # has no offset: alpha_true = A (1/P + 1/sqrt(P_c P)).
    err = main["alpha_err"].to_numpy()
    assert np.all(np.isfinite(err) & (err > 0))
    z = (main["alpha"].to_numpy() - doc["offset"] - ladder_alpha(main["P"].to_numpy())) / err
    assert 0.25 < np.median(np.abs(z)) < 1.3
    # Independent samples here: the bootstrap SD of each difference is about its iid error.
    ratio = main["step_value_boot_err"].iloc[2:] / main["step_value_err"].iloc[2:]
    assert 0.6 < ratio.median() < 1.4
    assert doc["main_estimator"] == "logistic" and doc["A"] == doc["estimators"]["logistic"]["A"]
    assert doc["A"] == pytest.approx(A_TRUE, rel=0.05)
    assert doc["A_over_dm"] == pytest.approx(doc["A"] / 100)
    assert doc["A_err"] > 0 and doc["A_ci"][0] < doc["A"] < doc["A_ci"][1]
    assert doc["P_c_err"] > 0 and doc["n_bootstrap"] == 40 and doc["n_series"] == 6
    # Histogram error bars are honest but its A is biased low at 2400 samples per step.
    assert doc["estimators"]["histogram"]["A"] < doc["A"]
    record = io.provenance("test", 0)
    write_fit(tmp_path / "fit.json", doc, record)
    back = load_fit(tmp_path / "fit.json")
    assert back["A"] == pytest.approx(doc["A"])


def test_single_series_says_so_instead_of_a_small_error():
    rng = np.random.default_rng(23)
    P = np.logspace(-4, -2, 11)
    frame, doc = analyze(
        [SyntheticSeries(P, gamma_ladder(rng, P, 500))], estimators=["logistic"], n_bootstrap=50
    )
    assert frame["alpha_err"].isna().all() and doc["A_err"] is None and doc["P_c_err"] is None
    assert "one series" in doc["note"] and doc["n_series"] == 1
    # No honest noise model: the range is not tested (no warning that the model fails),
    # and chi^2/dof is said to measure the clusters' inflation, not the model.
    assert doc["fit_range"]["found_from_data"] is False and "not tested" in doc["note"]
    assert not any("holds over no range" in w or "chi2/dof" in w for w in doc["warnings"])


def test_cli_angoricity_end_to_end(tmp_path):
    from jamming.cli import main
    from jamming.localpressure import LocalPressureSeries, write_samples

    rng = np.random.default_rng(25)
    P = np.logspace(-4, -2, 11)
    paths = []
    for seed in range(3):
        samples = gamma_ladder(rng, P, 500)
        table = pd.DataFrame(
            {
                "k": np.arange(11),
                "P": P,
                "m": 50,
                "kappa": 0.6,
                "n_clusters": 500,
                "mean_pi": [s.mean() for s in samples],
            }
        )
        series = LocalPressureSeries(
            table,
            dict(enumerate(samples)),
            {k: np.arange(500) for k in range(11)},
            {"kappa": 0.6, "m": 50, "d": 2, "N": 256, "seed": seed},
        )
        path = tmp_path / f"seed{seed}.h5"
        write_samples(path, series, io.provenance("cfg", seed))
        paths.append(str(path))
    curve, fit = tmp_path / "N256.csv", tmp_path / "N256_fit.json"
    rc = main(
        [
            "angoricity",
            "--inputs",
            *paths,
            "--curve",
            str(curve),
            "--fit",
            str(fit),
            "--n-bootstrap",
            "20",
            "--config-hash",
            "cfg",
            "--fit-P-max",
            "1e-2",
        ]
    )
    assert rc == 0
    written = load_curve(curve)
    frame, record = written.table, written.attrs["provenance"]
    assert record["config_hash"] == "cfg"
    assert (written.attrs["d"], written.attrs["N"], written.attrs["m"]) == (2, 256, 50)
    assert written.attrs["estimators"] == list(METHODS) and written.attrs["n_series"] == 3
    assert {"estimator", "P", "alpha", "alpha_err", "n_series"} <= set(frame.columns)
    doc = json.loads(fit.read_text())
    assert doc["jamming_kind"] == "angoricity_fit" and doc["N"] == 256 and doc["d"] == 2
    assert doc["fit_P_cap"] == 1e-2 and doc["fit_P_max"] <= 1e-2 and doc["A_err"] is not None
    # Bad input: main estimator not computed.
    assert (
        main(
            [
                "angoricity",
                "--inputs",
                *paths,
                "--curve",
                str(curve),
                "--fit",
                str(fit),
                "--estimators",
                "variance",
                "--main-estimator",
                "logistic",
            ]
        )
        == 2
    )


def test_gap_in_the_ladder_raises_unless_bridged_and_then_says_so():
    rng = np.random.default_rng(26)
    P = np.array([1e-3, 1.02e-3, 1.04e-3, 3e-3, 3.06e-3, 3.12e-3])  # a jump of 3x
    series = [SyntheticSeries(P, gamma_ladder(rng, P, 500)) for _ in range(3)]
    with pytest.raises(OverlapError, match=r"P=0\.00104.*P=0\.003.*bridge_gaps"):
        analyze(series, estimators=["logistic"], n_bootstrap=10)
    frame, doc = analyze(
        series, estimators=["logistic", "variance"], n_bootstrap=30, bridge_gaps=True
    )
    main = frame[frame.estimator == "logistic"]
    assert list(main["step_method"]) == [
        "",
        "logistic",
        "logistic",
        "variance",
        "logistic",
        "logistic",
    ]
    assert doc["n_bridged"] == 1 and "bridged by the variance estimator" in doc["note"]
    truth = ladder_alpha(P[3]) - ladder_alpha(P[2])
    assert main["step_value"].iloc[3] == pytest.approx(truth, rel=0.05)
    # The variance estimator itself goes on over the gap, and says so too.
    assert doc["estimators"]["variance"]["n_bridged"] == 1


def test_too_short_a_fit_range_keeps_the_curve_and_says_why():
    rng = np.random.default_rng(27)
    P = np.logspace(-3, -2, 11)
    frame, doc = analyze(
        [SyntheticSeries(P, gamma_ladder(rng, P, 500)) for _ in range(2)],
        estimators=["logistic"],
        n_bootstrap=10,
        fit_P_min=5e-3,
        fit_P_max=6e-3,
    )
    assert doc["A"] is None and doc["P_c"] is None and "no fit" in doc["note"]
    assert len(frame) == 11 and np.isfinite(frame["alpha"]).all()


def test_fast_series_bootstrap_matches_refitting():
    """The per-series-sum bootstrap (exact for variance, one Newton step for logistic,
    pooled bins for histogram) against refitting every replicate."""
    from jamming.angoricity import bootstrap_pair
    from jamming.angoricity.bootstrap import _pair_arrays

    rng = np.random.default_rng(28)
    ens = Ensemble(
        np.array([0, 1]),
        np.array([1.0, 1.023]),
        [
            [x, y]
            for x, y in zip(
                lattice_cluster_samples(rng, 70.0, 10, 300),
                lattice_cluster_samples(rng, 70 / 1.023, 10, 300),
            )
        ],
    )
    side_i, side_j, both = _pair_arrays(ens, 0)
    C = rng.multinomial(10, np.full(10, 0.1), size=150)
    for method in METHODS:
        fast = bootstrap_pair(side_i, side_j, C, method, 10, {"bins": 10})
        slow = bootstrap_pair(side_i, side_j, C, method, 10, {"bins": 10}, refit=True)
        spread = np.std(slow, ddof=1)
        if method == "variance":
            np.testing.assert_allclose(fast, slow, rtol=1e-9)
        elif method == "logistic":
            # Second-order close: measured median 0.6%, max 7.5% of the spread.
            assert np.median(np.abs(fast - slow)) < 0.02 * spread
            assert np.max(np.abs(fast - slow)) < 0.15 * spread
            assert np.std(fast, ddof=1) == pytest.approx(spread, rel=0.05)
        else:
            assert np.std(fast, ddof=1) == pytest.approx(spread, rel=0.15)


@pytest.mark.parametrize("method", METHODS)
def test_repeated_clusters_equal_counted_weights(method):
    rng = np.random.default_rng(29)
    xi, xj = rng.gamma(K, 1 / 70, 300), rng.gamma(K, 1 / 66, 300)
    ri, rj = rng.integers(1, 5, 300), rng.integers(1, 5, 300)
    expanded = pair_difference(np.repeat(xi, ri), np.repeat(xj, rj), method)
    weighted = pair_difference(xi, xj, method, weights_i=ri, weights_j=rj)
    assert weighted.value == pytest.approx(expanded.value, rel=1e-9)
    assert weighted.stderr == pytest.approx(expanded.stderr, rel=1e-9)
