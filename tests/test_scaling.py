"""Fits of the scaling stage against closed forms, known noise, and the file layouts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jamming import io, scaling
from jamming.scaling import FitOptions, SystemData
from jamming.testsystems import SCALING_MODEL, ScalingModel, synthetic_system, write_synthetic_files

B_TRUE, GAMMA_TRUE, C_TRUE = SCALING_MODEL.B, SCALING_MODEL.gamma, SCALING_MODEL.C
A_TRUE, OFFSET, H_F_TRUE = SCALING_MODEL.A, SCALING_MODEL.offset, SCALING_MODEL.h_f


def options(**overrides) -> FitOptions:
    """The schema's fit options with some fields replaced."""
    return FitOptions.from_config(**overrides)


def pc_from(gamma, h_f, B, N):
    return ScalingModel(B=B, gamma=gamma, h_f=h_f).P_c(N)


# ----------------------------------------------------------------- closed forms


def test_fit_B_noiseless_exact_and_range():
    P = np.logspace(-6, -1, 30)
    N = 256
    dz = 6.0 * N * np.sqrt(P)
    fit = scaling.fit_B(dz, N, P, min_pn2=10.0)
    assert fit.slope == pytest.approx(6.0, rel=1e-13)
    assert fit.x_range[0] >= 10.0 / N**2
    assert fit.n_points == np.count_nonzero(P * N**2 >= 10.0)
    # points below the range are ignored: corrupt them and the fit does not move
    dz_bad = np.where(P * N**2 < 10.0, 1000.0, dz)
    assert scaling.fit_B(dz_bad, N, P, 10.0).slope == pytest.approx(6.0, rel=1e-13)


def test_fit_B_failure_modes():
    with pytest.raises(ValueError, match="P N\\^2 >= 1e\\+06"):
        scaling.fit_B(np.ones(3), 10, np.array([1e-3, 1e-2, 1e-1]), 1e6)
    with pytest.raises(ValueError, match="positive"):
        scaling.fit_B(np.ones(3), 10, np.array([-1e-3, 1e-2, 1e-1]), 1.0)


def _saturating_ladder(B=6.0, N=256, P_sat=0.1):
    """Delta Z = B N sqrt(P) up to P_sat, growing as P^0.35 above it (contacts saturate)."""
    P = np.logspace(-4, np.log10(0.316), 36)
    dz = B * N * np.sqrt(P) * np.where(P > P_sat, (P_sat / P) ** 0.15, 1.0)
    return dz, N, P


def test_fit_B_upper_pressure_bound_removes_the_saturation_bias():
    dz, N, P = _saturating_ladder()
    assert np.count_nonzero(P > 0.1) >= 4
    capped = scaling.fit_B(dz, N, P, 10.0, max_P=0.1)
    assert capped.slope == pytest.approx(6.0, rel=1e-12)
    assert capped.x_range[1] <= 0.1
    assert capped.n_points == np.count_nonzero((P * N**2 >= 10.0) & (P <= 0.1))
    # without the cap the saturated steps, the largest Delta Z, pull B low
    uncapped = scaling.fit_B(dz, N, P, 10.0)
    assert uncapped.slope < 6.0 * (1 - 0.01)
    assert uncapped.n_points == np.count_nonzero(P * N**2 >= 10.0)
    # steps above the cap are ignored: corrupt them and the fit does not move
    dz_bad = np.where(P > 0.1, 1e6, dz)
    assert scaling.fit_B(dz_bad, N, P, 10.0, 0.1).slope == pytest.approx(6.0, rel=1e-12)


def test_fit_B_needs_two_steps_inside_both_bounds():
    P = np.array([1e-3, 1e-2, 1e-1, 0.3])
    N = 100  # P N^2 = 10, 100, 1000, 3000
    dz = 6.0 * N * np.sqrt(P)
    # each bound alone leaves enough steps; together only P = 1e-1
    assert scaling.fit_B(dz, N, P, 500.0).n_points == 2
    assert scaling.fit_B(dz, N, P, 1.0, 0.01).n_points == 2
    with pytest.raises(ValueError, match=r"scaling\.B_max_P") as err:
        scaling.fit_B(dz, N, P, 500.0, max_P=0.2)
    message = str(err.value)
    assert "scaling.B_min_PN2" in message and "P <= 0.2" in message and "P N^2 >= 500" in message
    assert "[0.001, 0.3]" in message  # the pressures the ladder has


@pytest.mark.parametrize("max_P", [0.0, -0.1, math.nan])
def test_fit_B_refuses_a_non_positive_upper_bound(max_P):
    dz, N, P = _saturating_ladder()
    with pytest.raises(ValueError, match=rf"scaling\.B_max_P\) must be positive, got {max_P}"):
        scaling.fit_B(dz, N, P, 10.0, max_P=max_P)
    with pytest.raises(ValueError, match=rf"max_P \(scaling\.B_max_P\).*got {max_P}"):
        options(max_P=max_P)


def test_fit_system_and_B_d_use_the_upper_bound():
    sd = synthetic_system(N=128)
    # saturate the top of the ladder (the synthetic ladder reaches P = 0.1)
    P = sd.ladder["P"].to_numpy()
    sat = 0.03
    sd.ladder["delta_z"] = sd.ladder["delta_z"] * np.where(P > sat, (sat / P) ** 0.15, 1.0)
    row, diag = scaling.fit_system(sd, options(n_bootstrap=5, min_pn2=10.0, max_P=sat))
    assert row["B"] == pytest.approx(B_TRUE, rel=1e-12)
    assert diag["B_fit"]["range"] == f"P N^2 >= 10, P <= {sat:g}"
    assert diag["B_fit"]["P_range"][1] <= sat
    assert scaling.fit_B_dimension([sd], options(n_bootstrap=5, max_P=sat))[2].value == (
        pytest.approx(B_TRUE, rel=1e-12)
    )
    row_all, _ = scaling.fit_system(sd, options(n_bootstrap=5, min_pn2=10.0, max_P=math.inf))
    assert row_all["B"] < B_TRUE * (1 - 0.01)


def test_fit_force_volume_noiseless_exact_uses_medians():
    dz = np.repeat(np.arange(0, 12), 5)
    lv = math.log(0.9) + dz * math.log(0.02)
    # one outlier per Delta Z moves the mean but not the median
    lv = lv + np.tile([0, 0, 0, 0, 50.0], 12)
    fit = scaling.fit_force_volume(dz, lv, dz_min=1)
    assert math.exp(fit.slope) == pytest.approx(0.02, rel=1e-12)
    assert math.exp(fit.intercept) == pytest.approx(0.9, rel=1e-12)
    assert fit.x_range == (1.0, 11.0)
    with pytest.raises(ValueError, match="at least 2"):
        scaling.fit_force_volume(dz, lv, dz_min=11)


def test_hf_dzc_identities():
    gamma, B, N, h_f = 0.02, 6.0, 1024, 1e-4
    P_c = pc_from(gamma, h_f, B, N)
    assert scaling.h_f_from_pc(gamma, B, N, P_c) == pytest.approx(h_f, rel=1e-12)
    dz_c = scaling.dz_c_from_pc(B, P_c)
    # dz_c = 2 B sqrt(P_c) is delta z at the crossover pressure P_c ...
    assert dz_c == pytest.approx(2 * B * N * math.sqrt(P_c) / N, rel=1e-12)
    # ... which is 4 / (N ln(gamma / h_f)): the paper's "= 2 / (N ln(gamma / h_f))" is off by 2
    assert dz_c == pytest.approx(4 / (N * math.log(gamma / h_f)), rel=1e-12)
    # so S = ln P + Delta Z ln(gamma / h_f) = ln P + 2 delta z / dz_c along Delta Z = B N sqrt(P)
    P = 1e-4
    dz = B * N * math.sqrt(P)
    assert dz * math.log(gamma / h_f) == pytest.approx(2 * (2 * dz / N) / dz_c, rel=1e-12)


def test_angoricity_entropy_closed_form():
    P = np.logspace(-6, -2, 801)
    P_c = 1e-4
    alpha = A_TRUE * (1 / P + 1 / np.sqrt(P_c * P)) + OFFSET
    S = scaling.angoricity_entropy(P, alpha, A_TRUE, OFFSET)
    exact = np.log(P / P[0]) + 2 * (np.sqrt(P) - np.sqrt(P[0])) / np.sqrt(P_c)
    np.testing.assert_allclose(S, exact, rtol=0, atol=1e-4 * exact.max())
    # the 1/P part alone is integrated exactly on any logarithmic grid
    S_ideal = scaling.angoricity_entropy(P[::40], A_TRUE / P[::40], A_TRUE, 0.0)
    np.testing.assert_allclose(S_ideal, np.log(P[::40] / P[0]), atol=1e-12)
    with pytest.raises(ValueError, match="increasing"):
        scaling.angoricity_entropy(P[::-1], alpha, A_TRUE, OFFSET)
    with pytest.raises(ValueError, match="positive"):
        scaling.angoricity_entropy(P, alpha, -1.0, OFFSET)


def test_fit_system_noiseless_returns_constants():
    sd = synthetic_system(curve_per_decade=400)
    row, diag = scaling.fit_system(sd, options(n_bootstrap=20, min_pn2=10.0))
    assert row["B"] == pytest.approx(B_TRUE, rel=1e-12)
    assert row["gamma"] == pytest.approx(GAMMA_TRUE, rel=1e-12)
    assert row["C"] == pytest.approx(C_TRUE, rel=1e-12)
    assert row["h_f"] == pytest.approx(H_F_TRUE, rel=1e-10)
    assert row["dz_c"] == pytest.approx(2 * B_TRUE * math.sqrt(sd.angoricity_fit["P_c"]), rel=1e-12)
    # the independent entropy route recovers the same h_f (up to the quadrature of the curve)
    assert row["h_f_entropy"] == pytest.approx(H_F_TRUE, rel=1e-4)
    assert row["n_series"] == 4
    # identical series: every bootstrap replicate is the same
    assert row["B_err"] == pytest.approx(0.0, abs=1e-12)
    assert row["A_over_dm"] == pytest.approx(0.7)
    assert "P N^2 >= 10" in diag["B_fit"]["range"]


def test_entropy_curves_coincide_for_the_model():
    sd = synthetic_system(curve_per_decade=400)
    table, record, curves = scaling.summarize([sd], options(n_bootstrap=5))
    ang = curves[curves.source == "angoricity"]
    for source in ("force_volume", "force_volume_pc"):
        fv = curves[curves.source == source]
        s_ang = np.interp(np.log(fv.P), np.log(ang.P), ang.S_minus_lnP)
        np.testing.assert_allclose(fv.S_minus_lnP, s_ang, atol=1e-3)
    assert table.loc[0, "B_d"] == pytest.approx(B_TRUE, rel=1e-12)
    assert list(table.columns) == scaling.SUMMARY_COLUMNS


def test_B_d_pools_over_N():
    a = synthetic_system(N=64)
    b = synthetic_system(N=256)
    est = scaling.fit_B_dimension([a, b], options(n_bootstrap=5))
    assert est[2].value == pytest.approx(B_TRUE, rel=1e-12)


def test_one_series_gives_nan_errors_with_note():
    sd = synthetic_system(n_series=1)
    row, diag = scaling.fit_system(sd, options(n_bootstrap=20))
    assert math.isnan(row["B_err"]) and math.isnan(row["gamma_err"])
    assert row["B"] == pytest.approx(B_TRUE)
    assert any("one series" in n for n in diag["notes"])


def test_empty_inputs():
    """No force volumes: B still, the force-volume constants NaN with the reason; no ladder: refused."""
    sd = synthetic_system()
    row, diag = scaling.fit_system(
        SystemData(2, 128, sd.ladder, sd.forcevolume.iloc[:0]), options(n_bootstrap=5)
    )
    assert row["B"] == pytest.approx(B_TRUE, rel=1e-12)
    assert all(math.isnan(row[k]) for k in ("gamma", "C", "h_f", "gamma_err", "C_err"))
    assert row["n_fv_series"] == 0 and row["n_series"] == 4
    assert "no force-volume fit" in row["notes"] and "seeds [0, 1, 2, 3]" in row["notes"]
    with pytest.raises(ValueError, match="no ladder steps"):
        scaling.fit_system(SystemData(2, 128, sd.ladder.iloc[:0], sd.forcevolume), options())


def test_without_angoricity_only_fv_constants():
    sd = synthetic_system()
    sd.curve, sd.angoricity_fit = None, None
    row, _ = scaling.fit_system(sd, options(n_bootstrap=5))
    assert row["gamma"] == pytest.approx(GAMMA_TRUE)
    assert math.isnan(row["h_f"]) and math.isnan(row["h_f_entropy"]) and math.isnan(row["P_c"])


# ----------------------------------------------------------------- known noise


@pytest.mark.slow
def test_bootstrap_coverage_with_known_noise():
    """Series-level noise: the bootstrap error matches the spread of the estimates over repeats."""
    rng = np.random.default_rng(7)
    B_hat, B_err, g_hat, g_err = [], [], [], []
    for rep in range(40):
        sd = synthetic_system(
            n_series=16, per_decade=5, noise_dz=3.0, noise_lv=0.5, rng=rng, integer_dz=True
        )
        sd.curve, sd.angoricity_fit = None, None
        row, _ = scaling.fit_system(sd, options(n_bootstrap=60, seed=rep))
        B_hat.append(row["B"])
        B_err.append(row["B_err"])
        g_hat.append(math.log(row["gamma"]))
        g_err.append(row["gamma_err"] / row["gamma"])
    B_hat, B_err = np.array(B_hat), np.array(B_err)
    g_hat, g_err = np.array(g_hat), np.array(g_err)
    # unbiased within the Monte Carlo error of 40 repeats
    assert abs(B_hat.mean() - B_TRUE) < 4 * B_hat.std() / math.sqrt(40)
    assert abs(g_hat.mean() - math.log(GAMMA_TRUE)) < 4 * g_hat.std() / math.sqrt(40)
    # bootstrap SD agrees with the true spread (bootstrap with 16 series: within 30%)
    assert 0.7 < B_err.mean() / B_hat.std() < 1.4
    assert 0.7 < g_err.mean() / g_hat.std() < 1.4
    # and the 2-sigma intervals cover about 95%
    assert np.mean(np.abs(B_hat - B_TRUE) < 2 * B_err) >= 0.85
    assert np.mean(np.abs(g_hat - math.log(GAMMA_TRUE)) < 2 * g_err) >= 0.85


def test_h_f_error_propagation_matches_linearised_formula():
    """With only P_c uncertain, the bootstrap error of h_f is the propagated one."""
    sd = synthetic_system(n_series=4)
    rel = 0.01
    sd.angoricity_fit = dict(sd.angoricity_fit, P_c_err=rel * sd.angoricity_fit["P_c"])
    row, _ = scaling.fit_system(sd, options(n_bootstrap=400, seed=3))
    P_c = sd.angoricity_fit["P_c"]
    # ln h_f = ln gamma - 2 / (B N sqrt(P_c)) => d ln h_f / d ln P_c = 1 / (B N sqrt(P_c))
    expected = row["h_f"] * rel / (B_TRUE * sd.N * math.sqrt(P_c))
    assert row["h_f_err"] == pytest.approx(expected, rel=0.15)
    assert row["dz_c_err"] == pytest.approx(row["dz_c"] * rel / 2, rel=0.15)


# ----------------------------------------------------------------- options


def test_options_come_from_the_schema():
    from jamming.config import default

    opts = FitOptions.from_config()
    assert opts.min_pn2 == default("scaling.B_min_PN2")
    assert opts.max_P == default("scaling.B_max_P") == FitOptions.from_config(None).max_P
    assert opts.dz_min == default("scaling.fv_delta_z_min")
    assert opts.dz_max == default("scaling.fv_delta_z_max")
    assert opts.n_bootstrap == default("scaling.n_bootstrap")
    assert opts.m == default("localpressure.m")
    scene = {
        "scaling": {
            "B_min_PN2": 3.0,
            "B_max_P": 0.05,
            "fv_delta_z_min": 2,
            "fv_delta_z_max": 9,
            "n_bootstrap": 7,
        },
        "localpressure": {"m": 12},
    }
    assert FitOptions.from_config(scene) == FitOptions(3.0, 0.05, 2, 9, 7, 12)
    assert options(max_P=math.inf).max_P == math.inf  # no upper bound
    with pytest.raises(
        ValueError, match=r"n_bootstrap \(scaling.n_bootstrap\) must be >= 0, got -1"
    ):
        options(n_bootstrap=-1)
    with pytest.raises(ValueError, match="min_pn2"):
        options(min_pn2=0.0)
    with pytest.raises(ValueError, match="dz_max=2 must be >= dz_min=3"):
        options(dz_min=3, dz_max=2)


def test_bootstrap_estimate_is_the_shared_estimate():
    from jamming.estimate import Estimate

    est = scaling.BootstrapEstimate.from_replicates(2.0, np.array([1.0, 2.0, 3.0, np.nan]))
    assert isinstance(est, Estimate)
    assert est.stderr == pytest.approx(1.0) and est.n_bootstrap == 3 and est.converged
    assert est.as_dict() == {
        "value": 2.0,
        "err": est.stderr,
        "ci_low": est.ci_low,
        "ci_high": est.ci_high,
        "n_bootstrap": 3,
    }
    none = scaling.BootstrapEstimate.from_replicates(2.0, np.array([1.0]))
    assert math.isnan(none.stderr) and "1 finite bootstrap replicates" in none.diagnostics["note"]


# ----------------------------------------------------------------- files


def test_file_round_trip(tmp_path, monkeypatch):
    sd = synthetic_system(n_series=2)
    # an unconverged or failed step of each series is skipped
    for s in (0, 1):
        first = sd.forcevolume.index[sd.forcevolume.series == s][0]
        sd.forcevolume.loc[first, "log_V_f"] = np.nan
    files = write_synthetic_files(tmp_path, [sd])
    # a flagged step must be ignored
    ladder = files.rigidity_series[str(files.rigidity[0])].table
    ladder.loc[ladder.index[-1], ["delta_z", "flag"]] = [1e6, "rank deficient"]
    monkeypatch.setattr("jamming.rigidity.load_rigidity", files.load_rigidity)

    systems = scaling.load_systems(
        files.rigidity, files.forcevolume, files.angoricity, estimator="logistic"
    )
    assert len(systems) == 1 and systems[0].series == [0, 1]
    assert (systems[0].d, systems[0].N) == (2, 128)
    table, record, curves = scaling.summarize(systems, options(n_bootstrap=5))
    scaling.write_summary(
        table,
        record,
        curves,
        tmp_path / "s.csv",
        tmp_path / "s.json",
        tmp_path / "e.csv",
        io.provenance(None),
    )
    back = scaling.load_summary(tmp_path / "s.csv").table
    assert back.loc[0, "B"] == pytest.approx(B_TRUE, rel=1e-12)
    assert back.loc[0, "gamma"] == pytest.approx(GAMMA_TRUE, rel=1e-12)
    assert not scaling.load_entropy_curves(tmp_path / "e.csv").table.empty
    fits = scaling.load_fits(tmp_path / "s.json")
    assert fits.record["options"]["n_bootstrap"] == 5 and fits.attrs["package"] == "jamming"
    with pytest.raises(ValueError, match="estimator 'histogram'"):
        scaling.load_systems(
            files.rigidity, files.forcevolume, files.angoricity, estimator="histogram"
        )
    with pytest.raises(io.FileFormatError):
        scaling.load_summary(files.angoricity[0])
    with pytest.raises(io.FileFormatError):
        scaling.load_fits(tmp_path / "s.csv")


def test_files_are_grouped_by_their_attributes_not_their_paths(tmp_path, monkeypatch):
    """(d, N, seed) come from each file; a file that does not fit its group is refused by name."""
    a, b = synthetic_system(N=64, n_series=2), synthetic_system(N=128, n_series=2)
    files = write_synthetic_files(tmp_path, [a, b])
    monkeypatch.setattr("jamming.rigidity.load_rigidity", files.load_rigidity)
    # the same files under paths that say nothing about (d, N, seed)
    plain = tmp_path / "plain"
    plain.mkdir()
    fv = []
    for i, path in enumerate(files.forcevolume):
        fv.append(plain / f"series{i}.csv")
        fv[-1].write_text(path.read_text())
    systems = scaling.load_systems(files.rigidity, fv)
    assert [(s.d, s.N, s.series) for s in systems] == [(2, 64, [0, 1]), (2, 128, [0, 1])]
    # a force-volume series of N = 128 given with the rigidity series of N = 64 only
    with pytest.raises(
        ValueError, match=r"series2\.csv: forcevolume series d=2, N=128, seed=0 has no rigidity"
    ):
        scaling.load_systems(files.rigidity[:2], fv[:3])
    with pytest.raises(
        ValueError, match=r"seed1\.h5: rigidity series d=2, N=64, seed=1 has no forcevolume"
    ):
        scaling.load_systems(files.rigidity[:2], fv[:1])
    with pytest.raises(ValueError, match=r"series0\.csv.*given twice"):
        scaling.load_systems(files.rigidity[:2], [fv[0], fv[1], fv[0]])
    with pytest.raises(ValueError, match=r"N128\.csv: angoricity curve of d=2, N=128, but no"):
        scaling.load_systems(files.rigidity[:2], fv[:2], files.angoricity, estimator="logistic")
    with pytest.raises(ValueError, match="without the estimator"):
        scaling.load_systems(files.rigidity, fv, files.angoricity)
    # a fit beside a curve that records another system (outside the workflow layout) ...
    from jamming.angoricity import fit_path_for

    curves = []
    for i, curve in enumerate(files.angoricity):
        curves.append(plain / f"curve{i}.csv")
        curves[-1].write_text(curve.read_text())
        fit_path_for(curves[-1]).write_text(fit_path_for(curve).read_text())
    fit_path_for(curves[0]).write_text(fit_path_for(files.angoricity[1]).read_text())
    with pytest.raises(
        io.FileFormatError, match="curve0_fit.json: the angoricity fit is for d=2, N=128"
    ):
        scaling.load_systems(files.rigidity, fv, curves, estimator="logistic")
    # ... and inside it, where the path itself says which system the fit must be for
    curve = files.angoricity[0]
    fit_path_for(curve).write_text(fit_path_for(files.angoricity[1]).read_text())
    with pytest.raises(
        io.LayoutError, match="N64_fit.json: the file records N=128, but the workflow keeps it"
    ):
        scaling.load_systems(files.rigidity, fv, files.angoricity, estimator="logistic")


def test_a_file_without_its_system_attributes_is_refused(tmp_path, monkeypatch):
    import types

    sd = synthetic_system(n_series=1)
    files = write_synthetic_files(tmp_path, [sd])
    series = files.rigidity_series[str(files.rigidity[0])]
    monkeypatch.setattr(
        "jamming.rigidity.load_rigidity",
        lambda path: types.SimpleNamespace(path=path, attrs={"d": 2, "N": 128}, table=series.table),
    )
    with pytest.raises(io.FileFormatError, match="seed0.h5: the file does not record 'seed'"):
        scaling.load_systems(files.rigidity, files.forcevolume)
