"""The angoricity fit (jamming.angoricity.fit, refit, collapse, draws): closed forms,
Monte Carlo checks of the noise model, the fit range found from the data, the paper's two
branches, failure modes, and the chain plus fit end to end on scene-like ladders
(docs/science.md section 9; docs/stages/angoricity.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from jamming.angoricity import (
    AngoricitySettings,
    Ensemble,
    ResidualNoise,
    StepCovariance,
    analyze,
    angoricity_curve,
    collapse_stats,
    draw_scaled_curves,
    find_fit_range,
    fit_angoricity,
    fit_curve,
    scaled_points,
    system_of,
)
from jamming.angoricity.fit import linear_fit_operator, model, window_threshold
from jamming.testsystems.ladders import (
    LADDER_A,
    LADDER_P_C,
    SyntheticSeries,
    crossover_alpha,
    gamma_ladder,
    ladder_alpha,
    ladder_pressures,
    scene_ladder_series,
)

# The default scene's shape: 20 steps per decade, N = 256, m = 20, 1000 clusters, 4 seeds;
# A = 0.7 d m = 42 (d = 3 would be 42 too with m = 20); nine decades of P.
SCENE = {"n_series": 4, "N": 256, "m": 20, "n_clusters": 1000}
A_SCENE, PC_SCENE = 42.0, 1e-3
P_NINE = ladder_pressures(20, -8.5, 0.5)
FAST = {"estimators": ["logistic"], "main_estimator": "logistic", "n_bootstrap": 200}


def _scene(seed, alpha=None, **kw):
    alpha = ladder_alpha(P_NINE, A_SCENE, PC_SCENE) if alpha is None else alpha
    rng = np.random.default_rng(seed)
    return scene_ladder_series(rng, P_NINE, alpha, shape=A_SCENE, **{**SCENE, **kw})


# ------------------------------------------------------------------ the fit itself


def test_fit_operator_is_the_fit_and_the_offset_its_convention():
    rng = np.random.default_rng(1)
    P = np.logspace(-6, -1, 51)
    alpha = model(P, 40.0, 900.0) + 123.0 + 0.01 * model(P, 40.0, 0.0) * rng.normal(size=P.size)
    sigma = 0.01 * np.abs(np.diff(model(P, 40.0, 900.0))) + 1.0
    fit = fit_angoricity(P, alpha, sigma)
    inside = np.ones(P.size, dtype=bool)
    M, o = linear_fit_operator(P, StepCovariance(sigma), inside, model(P, fit.A, fit.c1))
    np.testing.assert_allclose(M @ alpha, [fit.A, fit.c1], rtol=1e-10)
    # The offset: the mean of the level residuals weighted by 1 / model^2.
    f = model(P, fit.A, fit.c1)
    w = 1 / f**2
    expected = np.sum(w * (alpha - f)) / w.sum()
    assert o @ alpha == pytest.approx(expected, rel=1e-10)
    assert fit.offset == pytest.approx(expected, rel=1e-10)


def test_offset_is_not_pulled_by_the_huge_low_pressure_levels():
    """How far a 1 % error of one level moves the offset, against the top point's size."""
    P = np.logspace(-6, -1, 101)
    truth = model(P, 40.0, 1264.9)
    sigma = 0.02 * np.abs(np.diff(truth))  # errors of the differences as a ladder has them
    inside = np.ones(P.size, dtype=bool)
    _, o = linear_fit_operator(P, StepCovariance(sigma), inside, truth)
    shift = np.abs(o) * 0.01 * truth  # the offset's move for a 1 % error of level k
    assert shift.max() < 0.05 * truth[-1]
    # The old convention, the unweighted mean of the level residuals: a 1 % error of the
    # lowest ten levels moves it by several times the top point's value (issue 14).
    assert 0.01 * truth[:10].sum() / P.size > 3 * truth[-1]


def test_residual_noise_chi2_and_windows_match_monte_carlo():
    """chi^2/dof spread and window SDs from the correlation by lag, against AR(1) noise."""
    rng = np.random.default_rng(2)
    rho, n, width = 0.6, 150, 10
    acf = rho ** np.arange(12)
    noise = ResidualNoise(np.ones(n), acf, "test")
    chi2, windows = [], []
    for _ in range(3000):
        e = np.empty(n)
        e[0] = rng.normal()
        for i in range(1, n):
            e[i] = rho * e[i - 1] + math.sqrt(1 - rho**2) * rng.normal()
        chi2.append(noise.chi2(e)[0])
        windows.append(noise.window_z(e, width)[::width])
    c, spread, dof = noise.chi2(np.zeros(n))
    assert np.mean(chi2) == pytest.approx(1.0, abs=0.02)
    assert np.std(chi2) == pytest.approx(spread, rel=0.1)
    assert dof == pytest.approx(2 / spread**2) and dof < n / 2
    assert np.std(np.concatenate(windows)) == pytest.approx(1.0, rel=0.05)


def test_window_threshold_is_family_wise():
    rng = np.random.default_rng(3)
    n, width, z_max = 180, 10, 2.5
    noise = ResidualNoise(np.ones(n), np.array([1.0]), "iid")
    limit = window_threshold(z_max, n, width)
    assert limit > z_max
    hits = np.mean(
        [np.abs(noise.window_z(rng.normal(size=n), width)).max() > limit for _ in range(4000)]
    )
    nominal = 2 * stats.norm.sf(z_max)  # one test at z_max: 1.2 %
    assert 0.5 * nominal < hits < 1.5 * nominal


def _noisy_model_then_departure(rng, P_x):
    """The model up to P_x, then steps 30 % smaller (a second-neighbour-like bend)."""
    P = np.logspace(-6, 0, 121)
    d_true = np.diff(model(P, 40.0, 1264.9))
    d_true[P[1:] > P_x] *= 0.7
    sigma = 0.02 * np.abs(d_true)
    d = d_true + sigma * rng.normal(size=d_true.size)
    return P, np.concatenate([[0.0], np.cumsum(d)]), StepCovariance(sigma)


def test_fit_range_stops_where_the_data_leave_the_model():
    rng = np.random.default_rng(4)
    P, alpha, cov = _noisy_model_then_departure(rng, P_x=1e-2)
    found = find_fit_range(P, alpha, cov, None, None, 0.5, 3.0, 2.0)
    assert found.holds and 3e-3 <= found.P_max <= 1e-2
    assert found.z_above is not None and abs(found.z_above) > 5
    assert "leave the model above" in found.note
    assert found.fit.A == pytest.approx(40.0, rel=0.02)
    # The same data cut at the departure by hand: no earlier stop.
    clean = find_fit_range(P, alpha, cov, None, 1e-2, 0.5, 3.0, 2.0)
    assert clean.P_max == pytest.approx(1e-2, rel=1e-6) and clean.z_above is None


def test_fit_range_on_a_model_curve_is_the_whole_ladder():
    rng = np.random.default_rng(5)
    P, alpha, cov = _noisy_model_then_departure(rng, P_x=10.0)
    found = find_fit_range(P, alpha, cov, None, None, 0.5, 3.0, 2.0)
    assert found.holds and found.P_max == P[-1] and found.z_above is None
    assert found.fit.chi2_dof == pytest.approx(1.0, abs=4 * found.fit.chi2_dof_spread)


def test_a_fit_range_with_too_few_steps_is_refused():
    P = np.logspace(-4, -2, 21)
    alpha = ladder_alpha(P)
    with pytest.raises(ValueError, match=r"fit range \[0\.005, 0\.0064\].*holds 1 differences"):
        fit_angoricity(P, alpha, P_min=5e-3, P_max=6.4e-3)
    with pytest.raises(ValueError, match="at least 4"):
        find_fit_range(P, alpha, StepCovariance(np.ones(20)), 5e-3, 6.4e-3, 0.5, 3.0, 0.1)


def test_model_failing_everywhere_says_so():
    rng = np.random.default_rng(6)
    P, alpha, cov = _noisy_model_then_departure(rng, P_x=1e-5)
    found = find_fit_range(P, alpha, cov, None, None, 0.5, 3.0, 2.0)
    assert not found.holds and "holds over no range of 2 decades" in found.note
    assert found.P_max == P[-1]


def test_fit_curve_intervals_cover_truth_on_independent_series():
    """Ten series of independent gamma samples: the refitted intervals hold the truth."""
    rng = np.random.default_rng(24)
    P = np.logspace(-4, -2, 21)
    ens = Ensemble(np.arange(21), P, [gamma_ladder(rng, P, 500) for _ in range(10)])
    curve = angoricity_curve(ens, "variance", n_bootstrap=100, rng=rng)
    out = fit_curve(curve, d=2, m=50, settings=AngoricitySettings.from_config()).doc
    A, P_c = LADDER_A, LADDER_P_C
    assert out["A_ci"][0] < A < out["A_ci"][1]
    assert out["P_c_ci"][0] < P_c < out["P_c_ci"][1]
    assert out["A_err"] == pytest.approx(0.01 * A, rel=1.0)


# ------------------------------------------------------------------ collapse numbers


def test_collapse_numbers_count_every_point_and_hide_none():
    P = np.logspace(-6, -1, 51)
    P_c = 1e-3
    scaled = 1 / P + 1 / np.sqrt(P_c * P)
    scaled[40:43] = [-1.0, 0.0, scaled[42] * 1.4]  # at or below zero, and 40 % off
    pts = scaled_points(P, scaled, np.full(P.size, 0.1) * np.abs(scaled), P_c)
    out = collapse_stats(pts, 3e-2, {"min_decades": 5, "median_max": 0.15, "p90_max": 0.5})
    assert out["hidden"] == 0 and out["n_nonpositive"] == 2
    assert out["n_points"] == int((P <= 3e-2 * (1 + 1e-12)).sum())
    assert out["decades"] == pytest.approx(math.log10(P[P <= 3.0001e-2].max() / 1e-6))
    assert out["median_deviation"] == pytest.approx(0.0, abs=1e-12)
    assert out["max_deviation"] >= 1.0 and out["p90_deviation"] < 0.5
    # 1e-6 .. 0.03 is 4.5 decades: short of the 5 asked for, so the collapse fails.
    assert not out["checks"]["decades"] and not out["passes"]
    assert out["checks"]["median_deviation"] and out["checks"]["hidden"]
    pts.loc[5, "y"] = np.nan
    assert collapse_stats(pts, 3e-2)["hidden"] == 1


# ------------------------------------------------------------------ duplicates (issue 17)


def test_the_same_series_twice_is_refused_by_its_attributes():
    rng = np.random.default_rng(7)
    P = np.logspace(-4, -2, 11)
    one = SyntheticSeries(P, gamma_ladder(rng, P, 300), seed=3)
    other = SyntheticSeries(P, gamma_ladder(rng, P, 300), seed=3)  # same seed, other samples
    for series in ([one, one], [one, other]):
        with pytest.raises(ValueError, match="both d=2, N=1024, seed=3"):
            analyze(series, estimators=["logistic"], n_bootstrap=10)
    one.attrs["provenance"] = {"config_hash": "a", "created_utc": "t1"}
    copy = SyntheticSeries(P, [one.samples(k) for k in range(11)], seed=3)
    copy.attrs["provenance"] = {"config_hash": "a", "created_utc": "t2"}
    with pytest.raises(ValueError, match="the same series given twice"):
        system_of([one, copy])
    copy.attrs["provenance"] = {"config_hash": "b", "created_utc": "t2"}
    with pytest.raises(ValueError, match="same random start"):
        system_of([one, copy])


def test_cli_refuses_a_duplicate_input_writing_nothing(tmp_path, capsys):
    from jamming import io
    from jamming.cli import main
    from jamming.localpressure import load_samples

    rng = np.random.default_rng(8)
    P = np.logspace(-4, -2, 11)
    paths = []
    for name, seed in (("seed0.h5", 0), ("seed1.h5", 1)):
        paths.append(_write_series(tmp_path / name, rng, P, seed, io))
    twin = tmp_path / "renamed.h5"
    twin.write_bytes(paths[0].read_bytes())  # the same file under another name
    assert int(load_samples(twin).attrs["seed"]) == 0
    curve, fit = tmp_path / "out.csv", tmp_path / "out_fit.json"
    for inputs in ([paths[0], paths[0]], [paths[0], paths[1], twin]):
        rc = main(
            ["angoricity", "--inputs", *map(str, inputs), "--curve", str(curve), "--fit", str(fit)]
        )
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and "seed=0" in err[0] and "same series" in err[0]
        assert not curve.exists() and not fit.exists()


def _write_series(path, rng, P, seed, io):
    import pandas as pd

    from jamming.localpressure import LocalPressureSeries, write_samples

    samples = gamma_ladder(rng, P, 300)
    n = P.size
    table = pd.DataFrame(
        {"k": np.arange(n), "P": P, "m": 50, "kappa": 0.6, "n_clusters": 300,
         "mean_pi": [s.mean() for s in samples]}
    )  # fmt: skip
    series = LocalPressureSeries(
        table,
        dict(enumerate(samples)),
        {k: np.arange(300) for k in range(n)},
        {"kappa": 0.6, "m": 50, "d": 2, "N": 256, "seed": seed},
    )
    write_samples(path, series, io.provenance("cfg", seed))
    return path


# ------------------------------------------------------------------ draws


def test_curve_draws_reproduce_the_bootstrap_spread():
    frame, doc = analyze(_scene(11)[:], **FAST, collapse_P_max=1.0)
    rows = frame[frame.estimator == "logistic"]
    draws = draw_scaled_curves(doc, np.random.default_rng(0), 4000, rows["P"].to_numpy())
    sd = draws.std(axis=0, ddof=1)
    ratio = sd / rows["alpha_scaled_err"].to_numpy()
    assert 0.8 < np.median(ratio) < 1.25
    np.testing.assert_allclose(draws.mean(axis=0), rows["alpha_scaled"], atol=4 * np.max(sd) / 60)
    with pytest.raises(ValueError, match="pressures of the curve differ"):
        draw_scaled_curves(doc, np.random.default_rng(0), 2, rows["P"].to_numpy()[1:])


# ------------------------------------------------------------------ end to end, scene-like


def test_chain_and_fit_nine_decades_scene_like():
    """Known A and P_c, default-scene sample sizes, ladder-correlated noise: recovered."""
    frame, doc = analyze(_scene(21), **FAST, collapse_P_max=1.0)
    # Within the stated errors: a 99 % Student-t interval (4 series, 3 dof); the 95 %
    # intervals' coverage is the slow test's.
    t99 = stats.t.ppf(0.995, 3)
    assert abs(doc["A"] - A_SCENE) < t99 * doc["A_err"]
    assert abs(math.log(doc["P_c"] / PC_SCENE)) < t99 * doc["P_c_err"] / doc["P_c"]
    assert doc["fit_range"]["holds"] and doc["fit_P_max"] >= 0.1
    col = doc["collapse"]
    assert col["hidden"] == 0 and col["decades"] >= 8.4
    assert col["median_deviation"] <= 0.05 and col["p90_deviation"] <= 0.15
    assert doc["chi2_dof"] < 1 + 4 * doc["chi2_dof_spread"]
    low, cross = doc["branches"]["low"], doc["branches"]["crossover"]
    assert abs(low["A"] - A_SCENE) < t99 * low["A_err"]
    assert abs(math.log(cross["P_c"] / PC_SCENE)) < t99 * cross["P_c_err"] / cross["P_c"]
    assert low["difference_p"] > 0.01 and cross["log_ratio_p"] > 0.01
    assert not doc["warnings"]


def test_a_p_c_above_the_fit_range_is_warned_of():
    """A range that ends far below the crossover (true P_c = 1e-3) cannot see P_c: its
    error is larger than its value, and the fit says so."""
    _, doc = analyze(_scene(21), **FAST, fit_P_max=3e-5)
    assert doc["fit_P_max"] <= 3e-5
    assert doc["P_c"] is not None and doc["P_c"] > doc["fit_P_max"]
    assert doc["P_c_err"] > doc["P_c"]
    assert any("above the top of the fit range" in w for w in doc["warnings"])


def test_a_density_of_states_with_a_crossover_is_not_a_good_collapse():
    """The model does not hold (the fluctuation shape triples at P_x): warned, bad chi^2."""
    alpha = crossover_alpha(P_NINE, A_SCENE, P_x=1e-4)
    frame, doc = analyze(_scene(22, alpha), **FAST, collapse_P_max=1.0)
    rng_doc = doc["fit_range"]
    assert doc["warnings"]
    # Up to the top the model is rejected by far; the range found stops short of the top
    # and still fails chi^2; the collapse shows it (90 % of the points within 50 %: no).
    assert rng_doc["chi2_dof_to_cap"] > 1 + 10 * rng_doc["chi2_dof_to_cap_spread"]
    assert doc["fit_P_max"] < 0.1
    assert doc["chi2_dof"] > 1 + 3 * doc["chi2_dof_spread"]
    assert any("chi2/dof" in w for w in doc["warnings"])
    col = doc["collapse"]
    assert col is None or (not col["passes"] and col["p90_deviation"] > 0.5)


def test_settings_of_the_fit_are_checked():
    with pytest.raises(ValueError, match="crossover_x_min=100.*increasing"):
        AngoricitySettings.from_config(crossover_x_min=100.0, crossover_x_max=1.0)
    with pytest.raises(ValueError, match="fit_P_min=0.1 >= fit_P_max=0.01"):
        AngoricitySettings.from_config(fit_P_min=0.1, fit_P_max=0.01)
    with pytest.raises(ValueError, match="residual_z_max=0"):
        AngoricitySettings.from_config(residual_z_max=0)


@pytest.mark.slow
def test_error_bars_cover_the_truth_at_the_nominal_rate():
    """40 scene-like repeats: 95 % intervals of A and P_c, and the error bars of the points
    alpha - offset, cover the truth about 95 % of the time; A is unbiased; the collapse of a
    typical run is within 5 %."""
    hits_A, hits_Pc, A_values, medians, point_hits = [], [], [], [], []
    for r in range(40):
        frame, doc = analyze(_scene(1000 + r), **FAST, collapse_P_max=1.0)
        hits_A.append(doc["A_ci"][0] < A_SCENE < doc["A_ci"][1])
        hits_Pc.append(doc["P_c_ci"] is not None and doc["P_c_ci"][0] < PC_SCENE < doc["P_c_ci"][1])
        A_values.append(doc["A"])
        medians.append(doc["collapse"]["median_deviation"] if doc["collapse"] else 1.0)
        rows = frame[frame.estimator == "logistic"]
        truth = ladder_alpha(rows["P"].to_numpy(), A_SCENE, PC_SCENE)
        z = (rows["alpha"].to_numpy() - doc["offset"] - truth) / rows["alpha_err"].to_numpy()
        point_hits.append(np.mean(np.abs(z) < stats.t.ppf(0.975, 3)))
    assert np.mean(hits_A) >= 0.85 and np.mean(hits_Pc) >= 0.85
    assert np.mean(point_hits) >= 0.85
    A_values = np.array(A_values)
    assert abs(A_values.mean() - A_SCENE) < 3 * A_values.std(ddof=1) / math.sqrt(A_values.size)
    assert np.median(medians) <= 0.05


# ------------------------------------------------------------------ scaling's use of the draws


def _with_draws(sd, scale):
    """The model system's fit with ``curve_draws``: 4 series, each tilting the scaled curve."""
    P = sd.curve["P"].to_numpy()
    fit = dict(sd.angoricity_fit)
    point = (sd.curve["alpha"].to_numpy() - fit["offset"]) / fit["A"]
    tilt = scale * (1 / P) * np.log(P / P[0])  # a smooth, ladder-long error of each series
    influence = np.outer([1.5, -0.5, -0.5, -0.5], tilt)
    fit["curve_draws"] = {
        "P": P.tolist(),
        "alpha_scaled": point.tolist(),
        "influence": influence.tolist(),
        "n_series": 4,
    }
    return type(sd)(sd.d, sd.N, sd.ladder, sd.forcevolume, sd.curve, fit)


def test_scaling_draws_whole_curves_for_the_entropy():
    from jamming.scaling import FitOptions, fit_system
    from jamming.scaling.fits import angoricity_entropy
    from jamming.scaling.system import entropy_curves
    from jamming.testsystems import synthetic_system

    sd = _with_draws(synthetic_system(curve_per_decade=20, noise_lv=0.3), 0.02)
    opts = FitOptions.from_config(n_bootstrap=200)
    row, _ = fit_system(sd, opts)
    assert np.isfinite(row["h_f_entropy_err"]) and row["h_f_entropy_err"] > 0
    # S_ang is linear in the curve: its error is sqrt(sum_s S(I_s)^2) exactly, where the
    # old per-step sum of cumulative errors had no such meaning.
    curves = entropy_curves(sd, row, 0.0)
    ang = curves[curves.source == "angoricity"].sort_values("P")
    P = np.asarray(sd.angoricity_fit["curve_draws"]["P"])
    infl = np.asarray(sd.angoricity_fit["curve_draws"]["influence"])
    expected = np.sqrt(sum(angoricity_entropy(P, i, 1.0, 0.0) ** 2 for i in infl))
    np.testing.assert_allclose(ang["S_err"].to_numpy()[1:], expected[1:], rtol=0.15)
    # Without the curve's error, h_f_entropy's error is the force volumes' alone: smaller.
    quiet, _ = fit_system(_with_draws(sd, 0.0), opts)
    assert quiet["h_f_entropy_err"] < row["h_f_entropy_err"]
