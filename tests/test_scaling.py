"""Fits of the scaling stage against closed forms, known noise, and the file layouts."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from jamming import io, scaling
from jamming.scaling import FitOptions, SystemData

B_TRUE, GAMMA_TRUE, C_TRUE, A_TRUE, OFFSET = 2.1, 0.03, 0.8, 70.0, -12.5
H_F_TRUE = 1e-3


def pc_from(gamma, h_f, B, N):
    return ((B * N / 2) * math.log(gamma / h_f)) ** -2


def synthetic_system(
    d=2, N=128, n_series=4, per_decade=20, noise_dz=0.0, noise_lv=0.0, curve_per_decade=None, rng=None,
    integer_dz=False,
):
    """Ladders, force volumes and an angoricity curve that follow the paper's model exactly."""
    rng = rng or np.random.default_rng(0)
    k = np.arange(-3 * per_decade, per_decade + 1)
    P = 1e-2 * 10.0 ** (k / per_decade)
    P_c = pc_from(GAMMA_TRUE, H_F_TRUE, B_TRUE, N)
    ladders, fvs = [], []
    for s in range(n_series):
        dz = B_TRUE * N * np.sqrt(P) + noise_dz * rng.standard_normal(P.size)
        if integer_dz:
            dz = np.maximum(np.round(dz), 0)
        ladders.append(pd.DataFrame({"series": s, "k": k, "P": P, "delta_z": dz}))
        lv = math.log(C_TRUE) + dz * math.log(GAMMA_TRUE) + noise_lv * rng.standard_normal(P.size)
        keep = dz <= 40
        fvs.append(pd.DataFrame({"series": s, "k": k[keep], "P": P[keep], "delta_z": dz[keep], "log_V_f": lv[keep]}))
    cpd = curve_per_decade or per_decade
    kc = np.arange(-3 * cpd, cpd + 1)
    Pc_grid = 1e-2 * 10.0 ** (kc / cpd)
    alpha = A_TRUE * (1 / Pc_grid + 1 / np.sqrt(P_c * Pc_grid)) + OFFSET
    curve = pd.DataFrame({"P": Pc_grid, "alpha": alpha, "alpha_err": np.zeros_like(alpha)})
    fit = {"A": A_TRUE, "A_err": 0.0, "P_c": P_c, "P_c_err": 0.0, "offset": OFFSET, "A_over_dm": A_TRUE / (d * 50)}
    return SystemData(d, N, pd.concat(ladders, ignore_index=True), pd.concat(fvs, ignore_index=True), curve, fit)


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
    row, diag = scaling.fit_system(sd, FitOptions(n_bootstrap=20, min_pn2=10.0))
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
    table, record, curves = scaling.summarize([sd], FitOptions(n_bootstrap=5))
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
    est = scaling.fit_B_dimension([a, b], FitOptions(n_bootstrap=5))
    assert est[2].value == pytest.approx(B_TRUE, rel=1e-12)


def test_one_series_gives_nan_errors_with_note():
    sd = synthetic_system(n_series=1)
    row, diag = scaling.fit_system(sd, FitOptions(n_bootstrap=20))
    assert math.isnan(row["B_err"]) and math.isnan(row["gamma_err"])
    assert row["B"] == pytest.approx(B_TRUE)
    assert any("one series" in n for n in diag["notes"])


def test_empty_inputs_raise():
    sd = synthetic_system()
    with pytest.raises(ValueError, match="no force volumes"):
        scaling.fit_system(SystemData(2, 128, sd.ladder, sd.forcevolume.iloc[:0]))
    with pytest.raises(ValueError, match="no ladder steps"):
        scaling.fit_system(SystemData(2, 128, sd.ladder.iloc[:0], sd.forcevolume))


def test_without_angoricity_only_fv_constants():
    sd = synthetic_system()
    sd.curve, sd.angoricity_fit = None, None
    row, _ = scaling.fit_system(sd, FitOptions(n_bootstrap=5))
    assert row["gamma"] == pytest.approx(GAMMA_TRUE)
    assert math.isnan(row["h_f"]) and math.isnan(row["h_f_entropy"]) and math.isnan(row["P_c"])


# ----------------------------------------------------------------- known noise


@pytest.mark.slow
def test_bootstrap_coverage_with_known_noise():
    """Series-level noise: the bootstrap error matches the spread of the estimates over repeats."""
    rng = np.random.default_rng(7)
    B_hat, B_err, g_hat, g_err = [], [], [], []
    for rep in range(40):
        sd = synthetic_system(n_series=16, per_decade=5, noise_dz=3.0, noise_lv=0.5, rng=rng, integer_dz=True)
        sd.curve, sd.angoricity_fit = None, None
        row, _ = scaling.fit_system(sd, FitOptions(n_bootstrap=60, seed=rep))
        B_hat.append(row["B"]); B_err.append(row["B_err"])
        g_hat.append(math.log(row["gamma"])); g_err.append(row["gamma_err"] / row["gamma"])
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
    row, _ = scaling.fit_system(sd, FitOptions(n_bootstrap=400, seed=3))
    P_c = sd.angoricity_fit["P_c"]
    # ln h_f = ln gamma - 2 / (B N sqrt(P_c)) => d ln h_f / d ln P_c = 1 / (B N sqrt(P_c))
    expected = row["h_f"] * rel / (B_TRUE * sd.N * math.sqrt(P_c))
    assert row["h_f_err"] == pytest.approx(expected, rel=0.15)
    assert row["dz_c_err"] == pytest.approx(row["dz_c"] * rel / 2, rel=0.15)


# ----------------------------------------------------------------- files


def _write_fv(path, frame):
    out = frame.drop(columns="series").assign(
        V_f=np.exp(frame.log_V_f), stderr=0.0, log_stderr=0.0, method="exact", seconds=0.0, converged=True
    )
    io.write_csv(path, out, "forcevolume_series", io.provenance(None, 0))


def test_file_round_trip(tmp_path, monkeypatch):
    sd = synthetic_system(n_series=2)
    rig, fvp = [], []
    for s in (0, 1):
        f = tmp_path / f"rigidity/d2/N128/seed{s}.h5"
        rig.append(f)
        fvf = tmp_path / f"forcevolume/d2/N128/seed{s}.csv"
        fv = sd.forcevolume[sd.forcevolume.series == s].copy()
        fv.loc[fv.index[0], "log_V_f"] = np.nan  # an unconverged or failed step is skipped
        _write_fv(fvf, fv)
        fvp.append(fvf)
    ladder_by_path = {str(p): sd.ladder[sd.ladder.series == s].drop(columns="series").assign(flag="") for s, p in enumerate(rig)}
    # a flagged step must be ignored
    first = ladder_by_path[str(rig[0])]
    first.loc[first.index[-1], ["delta_z", "flag"]] = [1e6, "rank deficient"]

    class Fake:
        def __init__(self, table):
            self.table = table

    import types
    import sys

    fake = types.ModuleType("jamming.rigidity")
    fake.load_rigidity = lambda path: Fake(ladder_by_path[str(path)])
    monkeypatch.setitem(sys.modules, "jamming.rigidity", fake)

    curve_path = tmp_path / "angoricity/d2/N128.csv"
    io.write_csv(curve_path, sd.curve.assign(estimator="logistic", n_series=2), "angoricity_curve", io.provenance(None))
    io.write_json(scaling.fit_path_for(curve_path), {"logistic": sd.angoricity_fit}, "angoricity_fit", io.provenance(None))

    systems = scaling.load_systems(rig, fvp, [curve_path], estimator="logistic")
    assert len(systems) == 1 and systems[0].series == [0, 1]
    table, record, curves = scaling.summarize(systems, FitOptions(n_bootstrap=5))
    scaling.write_summary(table, record, curves, tmp_path / "s.csv", tmp_path / "s.json", tmp_path / "e.csv", io.provenance(None))
    back = scaling.load_summary(tmp_path / "s.csv")
    assert back.loc[0, "B"] == pytest.approx(B_TRUE, rel=1e-12)
    assert back.loc[0, "gamma"] == pytest.approx(GAMMA_TRUE, rel=1e-12)
    assert not scaling.load_entropy_curves(tmp_path / "e.csv").empty
    with pytest.raises(ValueError, match="estimator 'histogram'"):
        scaling.load_systems(rig, fvp, [curve_path], estimator="histogram")
    with pytest.raises(io.FileFormatError):
        scaling.load_summary(curve_path)


def test_parse_system_path():
    assert scaling.parse_system_path("results/rigidity/d3/N256/seed7.h5") == (3, 256, 7)
    assert scaling.parse_system_path("results/angoricity/d4/N1024.csv") == (4, 1024, None)
    with pytest.raises(ValueError, match="d<d>/N<N>"):
        scaling.parse_system_path("results/foo.csv")


def test_select_angoricity_fit_layouts():
    top = {"jamming_kind": "angoricity_fit", "provenance": {}, "main_estimator": "logistic", "A": 70.0,
           "P_c": 1e-3, "offset": 0.0, "estimators": ["logistic", "histogram"]}
    assert scaling.select_angoricity_fit(top, "logistic")["A"] == 70.0
    nested = {"histogram": {"A": 60.0, "P_c": 2e-3, "offset": 1.0}}
    assert scaling.select_angoricity_fit(nested, "histogram")["P_c"] == 2e-3
    with pytest.raises(ValueError, match="no fit for estimator 'histogram'.*logistic"):
        scaling.select_angoricity_fit(top, "histogram")
