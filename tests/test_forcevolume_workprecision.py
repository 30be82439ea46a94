"""The force-volume work-precision benchmark (jamming.forcevolume.workprecision): the files
it writes and their columns, on a tiny grid (the workflow runs the quick grid)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jamming.forcevolume import workprecision as wp
from jamming.io import read_csv
from jamming.testsystems import equicorrelated, polygon_cone


def test_work_precision_writes_table_and_chart(tmp_path, monkeypatch):
    from jamming.forcevolume import log_sphere_area

    normals, lp = polygon_cone(8, 0.15)
    rows, lp_eq = equicorrelated(4, 0.5)
    tiny = [
        ("polygons", "8-gon^1", normals, lp + log_sphere_area(3)),
        ("equicorr", "rho=1/2 k=4", rows, lp_eq + log_sphere_area(4)),
        ("packing", "fake", rows, None),
    ]
    monkeypatch.setattr(wp, "_cases", lambda quick, references: tiny)
    monkeypatch.setattr(
        wp,
        "_settings",
        lambda quick: [
            ("exact", "default", {"time_budget": 60.0}),
            ("montecarlo", "n=1e+03", {"n_samples": 1000}),
            ("rare_event", "N=200", {"n_particles": 200, "n_runs": 2}),
        ],
    )
    frame = wp.work_precision(tmp_path / "out", tmp_path, quick=True, record={"benchmark": "test"})
    table, record = read_csv(tmp_path / "out" / "forcevolume.csv", "benchmark")
    assert record == {"benchmark": "test"}
    assert len(table) == len(frame) == 9
    assert {"log_V", "log_V_err", "abs_err_log_V", "status", "seconds"} <= set(table.columns)
    for suffix in (".pdf", ".png"):
        assert (tmp_path / "out" / f"work_precision_forcevolume{suffix}").stat().st_size > 0
    exact = table[table.method == "exact"].set_index("family")
    assert exact.loc["polygons", "abs_err_log_V"] < 1e-10  # the closed forms are exact
    assert (
        exact.loc["packing", "reference"] == "exact"
        and exact.loc["packing", "abs_err_log_V"] == 0.0
    )
    mc = table[(table.method == "montecarlo") & (table.family == "polygons")].iloc[0]
    assert mc.status == "no_hits" and math.isnan(mc.log_V)  # P ~ 1e-3: too few hits in 1000
    assert np.isfinite(table[table.method == "rare_event"].abs_err_log_V).all()


def test_work_precision_refuses_a_missing_reference_folder(tmp_path):
    with pytest.raises(ValueError, match="no such folder of reference packings"):
        wp.work_precision(tmp_path / "out", tmp_path / "nope")
