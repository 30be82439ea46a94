"""The ladder_scale table (jamming.packings.scale): measured rows add up to the series,
and a partial series is extrapolated by the rule its row states."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jamming.packings.ladder import LadderSettings, run_ladder
from jamming.packings.scale import SCALE_COLUMNS, scale_table, series_steps, time_log
from jamming.packings.series import load_series

SETTINGS = dict(d=2, N=32, seed=0, P_start=1e-2, P_max=2e-2, P_min=1e-6, n_per_decade=4)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scale")
    settings = LadderSettings.from_config(**SETTINGS)
    full = folder / "full.h5"
    run_ladder(settings, full, log=lambda _: None)
    partial = folder / "partial.h5"
    with pytest.raises(SystemExit):
        run_ladder(settings, partial, log=lambda _: None, stop_after=4)
    return settings, full, partial


def test_measured_rows_add_up_to_the_series(runs, tmp_path):
    settings, full, _ = runs
    log = tmp_path / "time.log"
    log.write_text(
        "\tUser time (seconds): 10.5\n\tSystem time (seconds): 0.5\n"
        "\tElapsed (wall clock) time (h:mm:ss or m:ss): 1:02:03.5\n"
        "\tMaximum resident set size (kbytes): 2048\n"
    )
    assert time_log(log) == {"peak_mb": 2.0, "wall_s": 3723.5, "process_cpu_s": 11.0}
    table = scale_table([(full, log)])
    assert tuple(table.columns) == SCALE_COLUMNS
    series = load_series(full).table
    measured = table[table["status"] == "measured"]
    steps = measured[measured["regime"] != "full_series"]
    assert steps["steps"].sum() == len(series)
    assert steps["cpu_s_total"].sum() == pytest.approx(series["cpu_seconds"].sum(), rel=1e-12)
    assert set(steps["regime"].str.split().str[0]) <= {"initial", "down", "isostatic", "up"}
    whole = table[table["regime"] == "full_series"].iloc[0]
    assert whole["status"] == "measured" and whole["steps"] == len(series)
    assert whole["cpu_s_total"] == pytest.approx(series["cpu_seconds"].sum(), rel=1e-12)
    assert (table["peak_mb"] == 2.0).all()


def test_a_partial_series_is_extrapolated_by_its_stated_rule(runs):
    settings, full, partial = runs
    steps, attrs = series_steps(partial)
    assert len(steps) == 4 and attrs["n_per_decade"] == settings.n_per_decade
    alone = scale_table([(partial, None)])
    row = alone[alone["regime"] == "full_series"].iloc[0]
    assert row["status"] == "extrapolated" and "uncalibrated" in row["rule"]
    lowest = steps.sort_values("k").iloc[0]
    P_iso = lowest["P"] / lowest["delta_z"] ** 2
    n = settings.n_per_decade
    low = settings.P_min  # isostatic_decades = 0: the way down ends at P_min
    expected = (
        round(n * (math.log10(settings.P_start / max(P_iso, low))))
        + round(n * max(math.log10(P_iso / low), 0))
        + round(n * math.log10(settings.P_max / settings.P_start))
    )
    assert abs(row["steps"] - expected) <= 2
    down = steps[steps["k"] < 0]
    last = down[np.floor(np.log10(down["P"]) + 1e-9) == np.floor(np.log10(down["P"].min()))]
    per_step = last["cpu_seconds"].median()
    assert row["cpu_s_total"] == pytest.approx(
        steps["cpu_seconds"].sum() + (row["steps"] - 4) * per_step, rel=1e-12
    )
    # with a complete series of the same d in the table, P_iso is calibrated on it
    both = scale_table([(partial, None), (full, None)])
    calibrated = both[(both["regime"] == "full_series") & (both["series"] == "partial.h5")]
    assert "calibrated on a complete d=2 series" in calibrated.iloc[0]["rule"]
