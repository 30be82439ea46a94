"""Which ladder steps a force-volume series computes (forcevolume.max_per_delta_z).

The figures need V_f at each Delta Z over series, not every rung of one series
(docs/stages/forcevolume.md): with a cap c, at most c steps of each Delta Z are computed,
evenly spread in ln P; the others are not rows of the file (they are not failures) and
are named in its ``selection`` header line, while a selected step that fails is a row with
NaN values and a note.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from jamming import forcevolume as fv
from jamming.forcevolume import SeriesSettings, forcevolume_series, load_forcevolume
from jamming.forcevolume.series import select_steps
from jamming.testsystems import polygon_cone

ATTRS = {"d": 2, "N": 20, "seed": 3}


def test_cap_zero_keeps_every_step_in_range():
    dz = np.array([0, 1, 1, 5, 7, -1])
    P = np.arange(1.0, 7.0)
    assert select_steps(dz, P, 5, 0).tolist() == [True, True, True, True, False, False]


def test_cap_takes_the_middles_of_equal_blocks_in_P():
    P = 10.0 ** np.linspace(-5, -4, 10)  # one Delta Z over a logarithmic ladder
    dz = np.full(10, 3)
    for cap, ranks in [(1, [5]), (2, [2, 7]), (3, [1, 5, 8]), (5, [1, 3, 5, 7, 9])]:
        assert np.flatnonzero(select_steps(dz, P, 10, cap)).tolist() == ranks
    assert select_steps(dz, P, 10, 10).all() and select_steps(dz, P, 10, 11).all()


def test_cap_is_per_delta_z_and_ignores_the_order_of_the_table():
    rng = np.random.default_rng(1)
    dz = np.repeat([0, 1, 2, 3, 40], [1, 9, 4, 2, 3])
    P = np.sort(rng.uniform(1e-6, 1e-3, dz.size))
    keep = select_steps(dz, P, 10, 2)
    counts = pd.Series(dz[keep]).value_counts().sort_index().to_dict()
    assert counts == {0: 1, 1: 2, 2: 2, 3: 2}  # Delta Z = 40 is out of range
    order = rng.permutation(dz.size)
    shuffled = select_steps(dz[order], P[order], 10, 2)
    assert sorted(P[order][shuffled]) == sorted(P[keep])


def test_bad_caps_are_refused():
    with pytest.raises(ValueError, match="max_per_delta_z must be an integer >= 0"):
        select_steps(np.array([1]), np.array([1.0]), 5, -1)
    with pytest.raises(ValueError, match="max_per_delta_z must be an integer >= 0"):
        SeriesSettings.from_config(max_per_delta_z=1.5)
    with pytest.raises(ValueError, match="one length"):
        select_steps(np.array([1, 2]), np.array([1.0]), 5, 1)
    assert SeriesSettings.from_config(max_per_delta_z=None).max_per_delta_z == 0


def _basis():
    normals, _ = polygon_cone(9, 0.2)
    return np.linalg.qr(normals)[0]  # Delta Z = 2, exact (Van Oosterom-Strackee)


def _steps(read):
    """Seven steps at Delta Z = 2 and one at Delta Z = 0; ``read`` records every basis read."""
    F2 = _basis()
    f0 = np.full((20, 1), 1 / math.sqrt(20))
    out = []
    for i, P in enumerate(10.0 ** np.linspace(-4, -3, 7)):
        out.append((-10 + i, P, 2, "", lambda k=-10 + i: read.append(k) or F2))
    out.append((-20, 1e-5, 0, "", lambda: read.append(-20) or f0))
    return out


def test_series_computes_only_the_selected_steps(tmp_path):
    read = []
    settings = SeriesSettings.from_config(max_delta_z=5, max_per_delta_z=2, seed=3)
    result = forcevolume_series(_steps(read), tmp_path / "a.csv", {}, settings, ATTRS)
    assert sorted(read) == [-20, -9, -5]  # ranks floor(1.75) = 1 and floor(5.25) = 5
    table = result.table
    assert table["k"].tolist() == [-20, -9, -5]
    assert table["converged"].all() and np.isfinite(table["log_V_f"]).all()
    attrs = load_forcevolume(tmp_path / "a.csv").attrs
    assert attrs["settings"]["max_per_delta_z"] == 2
    assert attrs["selection"] == {
        "n_in_range": 8,
        "n_selected": 3,
        "skipped_by_cap": [-10, -8, -7, -6, -4],
    }
    assert "selection" not in attrs["provenance"]
    # the selected rows are those of an uncapped run (one random stream per step)
    every = SeriesSettings.from_config(max_delta_z=5, max_per_delta_z=0, seed=3)
    full = forcevolume_series(_steps([]), tmp_path / "b.csv", {}, every, ATTRS).table
    assert len(full) == 8
    cols = [c for c in fv.COLUMNS if c != "seconds"]
    pd.testing.assert_frame_equal(
        full[full.k.isin(table.k)][cols].reset_index(drop=True), table[cols], check_exact=True
    )


def test_failed_and_skipped_steps_are_told_apart(tmp_path):
    # step -5 is selected but has no SSS basis: a row with NaN and a note; the steps the
    # cap leaves out are no rows and are listed in the header
    steps = [s if s[0] != -5 else (*s[:4], lambda: None) for s in _steps([])]
    settings = SeriesSettings.from_config(max_delta_z=5, max_per_delta_z=2, seed=3)
    result = forcevolume_series(steps, tmp_path / "a.csv", {}, settings, ATTRS)
    failed = result.table[result.table.k == -5].iloc[0]
    assert not failed["converged"] and math.isnan(failed["log_V_f"])
    assert "no SSS basis" in failed["note"]
    skipped = result.attrs["selection"]["skipped_by_cap"]
    assert -5 not in skipped and set(skipped).isdisjoint(result.table.k)
    assert len(result.table) + len(skipped) == result.attrs["selection"]["n_in_range"]
    # without a cap nothing is skipped
    every = SeriesSettings.from_config(max_delta_z=5, max_per_delta_z=0, seed=3)
    full = forcevolume_series(_steps([]), tmp_path / "b.csv", {}, every, ATTRS)
    assert full.attrs["selection"]["skipped_by_cap"] == []


def test_a_resumed_run_computes_the_same_steps(tmp_path):
    out = tmp_path / "a.csv"
    settings = SeriesSettings.from_config(max_delta_z=5, max_per_delta_z=2, seed=3)

    def kill():
        raise KeyboardInterrupt

    interrupted = [s if s[0] != -5 else (*s[:4], kill) for s in _steps([])]
    with pytest.raises(KeyboardInterrupt):
        forcevolume_series(interrupted, out, {}, settings, ATTRS)
    read = []
    resumed = forcevolume_series(_steps(read), out, {}, settings, ATTRS)
    # step -9 was saved before the kill: only -5 and the Delta Z = 0 step after it are
    # computed, and no step the cap left out
    assert read == [-5, -20]
    whole = forcevolume_series(_steps([]), tmp_path / "b.csv", {}, settings, ATTRS)
    cols = [c for c in fv.COLUMNS if c != "seconds"]
    pd.testing.assert_frame_equal(resumed.table[cols], whole.table[cols], check_exact=True)
    assert resumed.attrs["selection"] == whole.attrs["selection"]


def test_another_cap_is_refused_on_resume(tmp_path):
    from jamming.io import SettingsMismatch

    out = tmp_path / "a.csv"
    settings = SeriesSettings.from_config(max_delta_z=5, max_per_delta_z=2, seed=3)

    def kill():
        raise KeyboardInterrupt

    # killed while computing step -5: step -9 is saved
    interrupted = [s if s[0] != -5 else (*s[:4], kill) for s in _steps([])]
    with pytest.raises(KeyboardInterrupt):
        forcevolume_series(interrupted, out, {}, settings, ATTRS)
    other = SeriesSettings.from_config(max_delta_z=5, max_per_delta_z=1, seed=3)
    with pytest.raises(SettingsMismatch, match="max_per_delta_z: saved 2, now 1"):
        forcevolume_series(_steps([]), out, {}, other, ATTRS)


def test_command_line_cap(tmp_path, monkeypatch):
    import types

    import jamming.rigidity as rigidity
    from jamming import cli

    steps = _steps([])
    table = pd.DataFrame(
        {"k": [s[0] for s in steps], "P": [s[1] for s in steps], "delta_z": [s[2] for s in steps]}
    )
    table["flag"] = ""
    bases = {s[0]: s[4]() for s in steps}
    series = types.SimpleNamespace(table=table, sss=bases.get, attrs=ATTRS)
    monkeypatch.setattr(rigidity, "load_rigidity", lambda path: series)
    src = tmp_path / "in.h5"
    _rigidity_stub(src, series.attrs)  # the command reads d, N of its input before the work
    out = tmp_path / "out.csv"
    assert cli.main(["forcevolume", str(src), str(out), "--max-per-delta-z", "1"]) == 0
    assert load_forcevolume(out).table["k"].tolist() == [-20, -7]
    assert cli.main(["forcevolume", str(src), str(out), "--max-per-delta-z", "-1"]) == 2


def _rigidity_stub(path, attrs):
    """An HDF5 file of kind rigidity_series holding only d and N (the data is monkeypatched)."""
    from jamming.io import hdf5_atomic, provenance

    with hdf5_atomic(path, "rigidity_series", provenance(None, attrs["seed"])) as f:
        f.attrs["d"], f.attrs["N"] = attrs["d"], attrs["N"]
