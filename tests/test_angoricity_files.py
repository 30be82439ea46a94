"""The angoricity stage's files (curve CSV, fit JSON: writers and readers), its settings
from the schema, and the work-precision benchmark's core."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from jamming import io
from jamming.angoricity import (
    METHODS,
    AngoricitySettings,
    analyze,
    fit_constant,
    fit_path_for,
    load_curve,
    load_fit,
    write_curve,
    write_fit,
)
from jamming.config import default, section_defaults
from jamming.testsystems.ladders import SyntheticSeries, gamma_ladder


@pytest.fixture(scope="module")
def outputs():
    rng = np.random.default_rng(40)
    P = np.logspace(-4, -2, 11)
    series = [SyntheticSeries(P, gamma_ladder(rng, P, 400), d=3, m=20, N=256) for _ in range(3)]
    return analyze(series, n_bootstrap=20, seed=2)


def test_curve_round_trip_carries_the_system(outputs, tmp_path):
    frame, doc = outputs
    path = tmp_path / "N256.csv"
    write_curve(path, frame, doc, io.provenance("cfg", 0, stage="angoricity"))
    curve = load_curve(path)
    assert curve.path == path
    assert {k: curve.attrs[k] for k in ("d", "N", "m", "n_series", "reference_k")} == {
        "d": 3,
        "N": 256,
        "m": 20,
        "n_series": 3,
        "reference_k": 0,
    }
    assert curve.attrs["estimators"] == list(METHODS)
    assert curve.attrs["main_estimator"] == "logistic"
    assert curve.attrs["provenance"]["config_hash"] == "cfg"
    assert "d" not in curve.attrs["provenance"]
    assert list(curve.table.columns) == list(frame.columns)
    assert "step_value_err" in frame.columns and not any("stderr" in c for c in frame.columns)
    np.testing.assert_array_equal(curve.table["alpha"].to_numpy(), frame["alpha"].to_numpy())
    rows = curve.for_estimator("variance")
    assert len(rows) == 11 and np.all(np.diff(rows["P"]) > 0)
    with pytest.raises(ValueError, match="fewer than 2 points of estimator 'bayes'"):
        curve.for_estimator("bayes")


def test_curve_without_attributes_is_refused(outputs, tmp_path):
    frame, _ = outputs
    path = tmp_path / "old.csv"
    io.write_csv(path, frame, "angoricity_curve", io.provenance(None))
    with pytest.raises(io.FileFormatError, match=r"no header attributes \['d', 'N', 'm'"):
        load_curve(path)
    io.write_csv(path, frame, "summary_table", io.provenance(None))
    with pytest.raises(io.FileFormatError, match="angoricity_curve"):
        load_curve(path)


def test_fit_round_trip_whole_document_and_one_estimator(outputs, tmp_path):
    _, doc = outputs
    path = fit_path_for(tmp_path / "N256.csv")
    assert path == tmp_path / "N256_fit.json"
    write_fit(path, doc, io.provenance("cfg", 0))
    whole = load_fit(path)
    assert whole["jamming_kind"] == "angoricity_fit" and (whole["d"], whole["N"], whole["m"]) == (
        3,
        256,
        20,
    )
    assert whole["A"] == doc["A"] and set(whole["estimators"]) == set(METHODS)
    main = load_fit(path, "logistic")
    assert main["estimator"] == "logistic" and (main["d"], main["N"]) == (3, 256)
    for key in ("A", "A_err", "P_c", "P_c_err", "offset", "fit_P_max", "note"):
        assert main[key] == whole[key], key
    hist = load_fit(path, "histogram")
    assert hist["A"] == doc["estimators"]["histogram"]["A"] != main["A"]
    with pytest.raises(ValueError, match="no angoricity fit for estimator 'bayes'"):
        load_fit(path, "bayes")


def test_fit_document_rules(outputs, tmp_path):
    _, doc = outputs
    with pytest.raises(ValueError, match=r"lacks \['d'"):
        write_fit(
            tmp_path / "bad.json", {k: v for k, v in doc.items() if k != "d"}, io.provenance(None)
        )
    # NaN and infinities become null: strict JSON.
    write_fit(
        tmp_path / "nan.json", {**doc, "chi2_dof": math.nan, "c1": math.inf}, io.provenance(None)
    )
    text = (tmp_path / "nan.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text)["chi2_dof"] is None
    # A document with only a top-level fit gives it for its main estimator.
    top = {k: v for k, v in doc.items() if k != "estimators"}
    io.write_json(tmp_path / "top.json", top, "angoricity_fit", io.provenance(None))
    assert load_fit(tmp_path / "top.json", "logistic")["A"] == doc["A"]
    with pytest.raises(ValueError, match="has \\['logistic'\\]"):
        load_fit(tmp_path / "top.json", "variance")


def test_fit_constant_is_an_estimate(outputs):
    _, doc = outputs
    A = fit_constant(doc, "A")
    assert A.value == doc["A"] and A.stderr == doc["A_err"] and A.converged
    assert A.diagnostics["ci"] == doc["A_ci"]
    none = fit_constant({"A": None, "A_err": None, "note": "no fit: too short"}, "A")
    assert math.isnan(none.value) and math.isnan(none.stderr) and not none.converged
    assert none.diagnostics["note"] == "no fit: too short"


def test_settings_defaults_are_the_schema():
    settings = AngoricitySettings.from_config()
    defaults = section_defaults("angoricity")
    assert settings.estimators == tuple(defaults["estimators"])
    for key in (
        "main_estimator",
        "histogram_bins",
        "fit_P_min",
        "fit_P_max",
        "n_bootstrap",
        "bridge_gaps",
    ):
        assert getattr(settings, key) == defaults[key], key
    assert (
        AngoricitySettings.from_config({"n_bootstrap": 30}, histogram_bins=12).histogram_bins == 12
    )
    with pytest.raises(ValueError, match="unknown angoricity settings \\['bins'\\]"):
        AngoricitySettings.from_config(bins=10)
    with pytest.raises(ValueError, match="main estimator 'histogram'"):
        AngoricitySettings.from_config(estimators=["logistic"], main_estimator="histogram")
    with pytest.raises(ValueError, match="estimator 'bayes'"):
        AngoricitySettings.from_config(estimators=["bayes"])


def test_command_line_defaults_are_the_schema():
    from jamming.commands import angoricity as command

    parser = argparse.ArgumentParser()
    command.register(parser.add_subparsers())
    args = parser.parse_args(
        ["angoricity", "--inputs", "a.h5", "--curve", "c.csv", "--fit", "f.json"]
    )
    assert args.estimators == default("angoricity.estimators")
    assert args.main_estimator == default("angoricity.main_estimator")
    assert args.bins == default("angoricity.histogram_bins")
    assert args.fit_P_min == default("angoricity.fit_P_min")
    assert args.fit_P_max == default("angoricity.fit_P_max")
    assert args.n_bootstrap == default("angoricity.n_bootstrap")
    assert args.bridge_gaps == default("angoricity.bridge_gaps")


def test_analyze_refuses_mixed_systems():
    rng = np.random.default_rng(41)
    P = np.logspace(-3, -2, 6)
    series = [
        SyntheticSeries(P, gamma_ladder(rng, P, 300), N=256),
        SyntheticSeries(P, gamma_ladder(rng, P, 300), N=512),
    ]
    with pytest.raises(ValueError, match=r"mix systems \(d, N, m\)"):
        analyze(series, n_bootstrap=10)


def test_work_precision_writes_its_table_and_chart(tmp_path):
    from jamming.angoricity.workprecision import ESTIMATORS, work_precision

    frame = work_precision(
        tmp_path, quick=True, record={"config_hash": "wp"}, replicates=2, per_decade=10
    )
    for name in (
        "angoricity.csv",
        "work_precision_angoricity.pdf",
        "work_precision_angoricity.png",
    ):
        assert (tmp_path / name).stat().st_size > 0, name
    table, record = io.read_csv(tmp_path / "angoricity.csv", "benchmark")
    assert record["config_hash"] == "wp" and record["benchmark"] == "angoricity"
    assert set(table["estimator"]) == set(ESTIMATORS) and len(table) == len(frame)
    logistic = frame[frame.estimator == "logistic"]
    assert np.all(np.isfinite(logistic["A_rms"])) and np.all(logistic["failed"] == 0)
