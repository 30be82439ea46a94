"""The rare-event estimator against the exact method on real packings: no systematic offset.

Before the pilot schedule, every run chose its tempering steps, its start scale and its
sweeps with the particles it then weighted: log P came out low by about 2.3 / N nats
(-0.017 at N = 100, -0.006 at N = 400 over 40 packing cones at Delta Z = 2..7;
benchmarks/bench_rare_event.py --part offset). With the schedule fixed by a pilot run,
each run's P is unbiased, so the log of the mean of many runs' P matches the exact value.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from jamming.forcevolume import force_volume, log_sphere_area
from jamming.forcevolume.rare_event_run import log_mean_exp

FILES = ("2d_polyuniform_N64_Lp-4.0.nc", "3d_bi_N128_Lp-4.0.nc")


@pytest.fixture(scope="module")
def packing_cones(sss_basis):
    cones = []
    for name in FILES:
        for i in range(10):
            F, dz, _ = sss_basis(name, i)
            if 2 <= dz <= 6 and len(cones) < 8:
                exact = force_volume(F, method="exact")
                if exact.converged and exact.log_stderr < 1e-4:
                    cones.append((F, exact.log_value - log_sphere_area(F.shape[1])))
    assert len(cones) >= 6
    return cones


def _offset(cones, pilot, n_runs=200, **options):
    """Mean over cones of ln(mean P of n_runs runs) - ln P (exact), and its standard error."""
    offsets, errors = [], []
    for j, (F, exact_log_p) in enumerate(cones):
        res = force_volume(
            F,
            method="rare_event",
            rng=100 + j,
            n_particles=100,
            n_runs=n_runs,
            pilot=pilot,
            **options,
        )
        if options.get("reduce") is False:
            diag = res.diagnostics["rare_event"]
            # every contact row: m >> k, so the runs move on a subset of the rows
            assert diag["m"] > 4 * diag["k"] and diag["rows_used"] < diag["m"]
        runs = np.asarray(res.diagnostics["run_log_p"])
        log_mean = log_mean_exp(runs)
        assert res.diagnostics["rare_event"]["log_mean_p"] == pytest.approx(log_mean)
        offsets.append(log_mean - exact_log_p)
        errors.append(np.std(np.exp(runs - log_mean), ddof=1) / math.sqrt(runs.size))
    return float(np.mean(offsets)), float(np.sqrt(np.sum(np.square(errors))) / len(errors))


@pytest.mark.slow
def test_no_offset_against_exact_on_real_packings(packing_cones):
    offset, se = _offset(packing_cones, pilot=True)
    assert se < 0.005
    assert abs(offset) < 4 * se + 0.002, (offset, se)
    # the old estimator (every run adapting its own schedule) on the same cones and
    # streams: low by about 2 / N, which this test would see
    old, old_se = _offset(packing_cones, pilot=False)
    assert old < -4 * old_se, (old, old_se)


@pytest.mark.slow
def test_no_offset_when_the_runs_move_on_a_subset_of_the_rows(packing_cones):
    """Unreduced cones (every contact a row, m >> k): the runs move on the rows near the
    EP mean and weight by the full cone at the end; that step keeps each run unbiased."""
    offset, se = _offset(packing_cones, pilot=True, reduce=False)
    assert se < 0.005
    assert abs(offset) < 4 * se + 0.002, (offset, se)


@pytest.mark.slow
def test_log_correction_removes_the_bias_of_the_log_of_a_mean(packing_cones):
    """log of a mean of R unbiased runs is low by var / 2R; the estimate adds s^2 / 2."""
    F, exact_log_p = packing_cones[0]
    R, n_est = 3, 40
    raw, corrected = [], []
    for s in range(n_est):
        res = force_volume(F, method="rare_event", rng=s, n_particles=100, n_runs=R)
        diag = res.diagnostics["rare_event"]
        assert diag["log_correction"] == pytest.approx(diag["stderr_spread"] ** 2 / 2)
        assert res.log_value - log_sphere_area(F.shape[1]) == pytest.approx(
            diag["log_mean_p"] + diag["log_correction"], abs=1e-12
        )
        raw.append(diag["log_mean_p"])
        corrected.append(diag["log_mean_p"] + diag["log_correction"])
    raw, corrected = np.array(raw) - exact_log_p, np.array(corrected) - exact_log_p
    se = corrected.std(ddof=1) / math.sqrt(n_est)
    assert np.mean(corrected) > np.mean(raw)
    assert abs(np.mean(corrected)) < 4 * se + 0.003
