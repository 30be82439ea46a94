"""The pressure ladder: targets met on every saved step, both ends of the ladder,
Delta Z counting, bitwise reproducibility, kill-and-resume, bad arguments, re-jamming,
and (slow) phi_J and B(d)."""

import dataclasses
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from jamming.io import SettingsMismatch, partial_dir
from jamming.packings import ladder, secant
from jamming.packings.contacts import count_contacts
from jamming.packings.ladder import (
    BranchEndError,
    ConvergenceError,
    LadderSettings,
    UnjammedError,
    run_ladder,
)
from jamming.packings.minimize import MinimizationError, residual
from jamming.packings.potential import energy_and_pressure, packing_fraction
from jamming.packings.series import load_series

SMALL = dict(P_start=1e-2, P_max=3e-2, P_min=1e-6, n_per_decade=5)


def settings_of(**values) -> LadderSettings:
    """LadderSettings with the schema's defaults for every config key not given."""
    return LadderSettings.from_config(**values)


def quiet(_):
    pass


def check_series(path, settings):
    series = load_series(path)
    t = series.table
    assert list(t["P"]) == sorted(t["P"])
    assert series.attrs["d"] == settings.d and series.attrs["N"] == settings.N
    assert series.attrs["jamming_kind"] == "packings_series"
    assert series.attrs["settings"] == settings.as_dict()
    assert "provenance_git_commit" in series.attrs
    ks = sorted(series.ks)
    assert ks == list(range(ks[0], ks[-1] + 1)) and 0 in ks
    # the high end: the last rung is the last target at or below P_max
    assert settings.pressure(ks[-1]) <= settings.P_max * (1 + 1e-9)
    assert settings.pressure(ks[-1] + 1) > settings.P_max * (1 + 1e-9)
    assert ks[-1] == settings.k_max()
    for k in ks:
        x, diam, box = series.packing(k)
        row = t[t["k"] == k].iloc[0]
        assert abs(row["P"] / row["P_target"] - 1) <= settings.P_tolerance
        assert row["P_target"] == pytest.approx(settings.pressure(k), rel=1e-14)
        _, P = energy_and_pressure(x, diam, box)
        assert abs(P / row["P_target"] - 1) <= settings.P_tolerance
        _, p_ohern = energy_and_pressure(x, diam, box, convention="ohern")
        assert p_ohern == pytest.approx(row["p_ohern"], rel=1e-6)
        step = series.step(k)
        assert residual(x, diam, box, step["positions_lo"]) <= settings.residual_tolerance
        assert np.abs(step["positions_lo"]).max() <= 1e-15 * box
        assert row["residual"] <= settings.residual_tolerance
        _, _, count = count_contacts(x, diam, box)
        assert count.delta_z == row["delta_z"] >= 0
        assert count.n_stable == row["n_stable"] and count.n_contacts == row["n_contacts"]
        # d >= 3 monodisperse; 2D 50:50 at 1:1.4, scaled uniformly
        ratio = diam / diam.min()
        if settings.d == 2:
            assert np.allclose(np.sort(np.unique(np.round(ratio, 12))), [1.0, 1.4])
        else:
            assert np.allclose(ratio, 1.0)
        assert box == pytest.approx(t["box_length"].iloc[0])
    low = t.iloc[0]
    attrs = series.attrs
    assert attrs["low_end"] in ("P_min", "delta_z")
    assert attrs["complete"]
    if attrs["low_end"] == "P_min":
        # the low end: the last target at or above P_low (P_min, or below it by the rule)
        assert settings.pressure(ks[0]) >= attrs["P_low"] * (1 - 1e-9)
        assert settings.pressure(ks[0] - 1) < attrs["P_low"]
        assert attrs["P_low"] <= settings.P_min and attrs["P_low"] >= settings.P_floor
    else:
        assert low["delta_z"] <= settings.stop_delta_z
        assert t.iloc[1]["delta_z"] > settings.stop_delta_z
    if "k_isostatic" in attrs:
        k_iso = attrs["k_isostatic"]
        assert t[t["k"] == k_iso].iloc[0]["delta_z"] == 0
        assert (t[(t["k"] > k_iso) & (t["k"] <= 0)]["delta_z"] > 0).all()
        assert attrs["P_isostatic"] == t[t["k"] == k_iso].iloc[0]["P"]
    # every re-jam is an event at its step
    assert sorted(series.events[series.events["kind"] == "rejam"]["k"]) == sorted(
        t[t["rejams"] > 0]["k"]
    )
    # phi grows with P (a rearrangement may break this locally, so not step by step:
    # at most one step in ten, and one in a short series, where one rearrangement is
    # 1/8 of the steps; which step rearranges depends on the machine's last bits)
    assert t["phi"].iloc[-1] > t["phi"].iloc[0]
    falls = int(np.sum(np.diff(t["phi"]) <= 0))
    assert falls <= max(1, int(0.1 * (len(t) - 1))), (falls, len(t))
    return series


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    settings = settings_of(d=2, N=32, seed=0, **SMALL)
    out = tmp_path_factory.mktemp("ladder") / "seed0.h5"
    run_ladder(settings, out, log=quiet)
    return settings, out


def test_small_ladder_meets_every_target(small_run):
    settings, out = small_run
    series = check_series(out, settings)
    assert not partial_dir(out).exists()
    assert series.attrs["low_end"] == "P_min" and series.attrs["complete"]
    t = series.table
    assert t["P"].iloc[0] == pytest.approx(1e-6, rel=1e-5)  # P_min on the rung
    # below the first step with Delta Z = 0 the isostatic network is followed on down
    k_iso = series.attrs["k_isostatic"]
    assert t["k"].iloc[0] < k_iso and (t[t["k"] <= k_iso]["delta_z"] == 0).all()


@pytest.mark.parametrize("d,n,seed", [(3, 32, 1), (2, 12, 0)])
def test_ci_sizes_end_cleanly(tmp_path, d, n, seed):
    settings = settings_of(d=d, N=n, seed=seed, **SMALL)
    out = tmp_path / "s.h5"
    run_ladder(settings, out, log=quiet)
    check_series(out, settings)


def _numbers(path):
    series = load_series(path)
    table = series.table.drop(columns=["seconds", "cpu_seconds"])
    steps = {k: series.step(k) for k in series.ks}
    return table, steps


def assert_bitwise_equal(a, b):
    ta, sa = _numbers(a)
    tb, sb = _numbers(b)
    assert ta.equals(tb)
    assert sa.keys() == sb.keys()
    for k in sa:
        for name in ("positions", "positions_lo", "diameters"):
            assert np.array_equal(sa[k][name], sb[k][name]), (k, name)


def test_same_seed_is_bitwise_identical(small_run, tmp_path):
    settings, out = small_run
    again = tmp_path / "again.h5"
    run_ladder(settings, again, log=quiet)
    assert_bitwise_equal(out, again)
    other = tmp_path / "other.h5"
    run_ladder(settings_of(d=2, N=32, seed=1, **SMALL), other, log=quiet)
    assert not np.array_equal(load_series(other).packing(0)[0], load_series(out).packing(0)[0])


def test_interrupted_in_process_run_resumes_to_same_numbers(small_run, tmp_path):
    settings, out = small_run
    resumed = tmp_path / "resumed.h5"
    with pytest.raises(SystemExit):
        run_ladder(settings, resumed, log=quiet, stop_after=3)
    assert len(list(partial_dir(resumed).glob("k*.h5"))) == 3 and not resumed.exists()
    lines = []
    run_ladder(settings, resumed, log=lines.append)
    assert lines[0].startswith("resuming from 3")
    assert_bitwise_equal(out, resumed)


def test_checkpoint_of_other_settings_is_refused_and_no_resume_starts_afresh(small_run, tmp_path):
    settings, out = small_run
    path = tmp_path / "mismatch.h5"
    with pytest.raises(SystemExit):
        run_ladder(settings, path, log=quiet, stop_after=2)
    other = settings_of(d=2, N=32, seed=0, **dict(SMALL, P_tolerance=2e-5))
    with pytest.raises(SettingsMismatch, match="P_tolerance"):
        run_ladder(other, path, log=quiet)
    assert len(list(partial_dir(path).glob("k*.h5"))) == 2 and not path.exists()
    lines = []
    run_ladder(settings, path, log=lines.append, resume=False)
    assert not lines[0].startswith("resuming")
    assert_bitwise_equal(out, path)
    assert not partial_dir(path).exists()


def test_settings_defaults_come_from_the_schema():
    from jamming.config import section_defaults

    schema = section_defaults("packing")
    fields = {f.name: f for f in dataclasses.fields(LadderSettings)}
    for key in schema:
        assert fields[key].default is dataclasses.MISSING, key
    settings = LadderSettings.from_config(d=3, N=32, seed=0, packing={"P_max": 0.05})
    assert settings.P_max == 0.05 and settings.n_per_decade == schema["n_per_decade"]
    with pytest.raises(ValueError, match="P_maxx"):
        LadderSettings.from_config(d=3, N=32, seed=0, P_maxx=0.05)
    from jamming.cli import build_parser

    args = build_parser().parse_args(
        ["packings", "--d", "3", "--N", "32", "--seed", "0", "--out", "x.h5"]
    )
    assert {key: getattr(args, key) for key in schema} == schema
    assert args.resume and args.stop_delta_z is None


def test_killed_subprocess_resumes_to_same_numbers(tmp_path):
    settings = settings_of(d=3, N=32, seed=2, P_start=1e-2, P_max=1e-1, n_per_decade=10)
    args = [
        sys.executable,
        "-m",
        "jamming.cli",
        "packings",
        "--d",
        "3",
        "--N",
        "32",
        "--seed",
        "2",
        "--P-max",
        "0.1",
        "--n-per-decade",
        "10",
    ]
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    killed = tmp_path / "killed.h5"
    proc = subprocess.Popen(
        args + ["--out", str(killed)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    folder = partial_dir(killed)
    # generous: on a loaded machine the subprocess's Numba compile alone can take minutes
    deadline = time.time() + 600
    while time.time() < deadline and len(list(folder.glob("k*.h5"))) < 3 and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    n_done = len(list(folder.glob("k*.h5")))
    assert n_done >= 3 and not killed.exists()
    rc = subprocess.run(args + ["--out", str(killed)], env=env, capture_output=True, text=True)
    assert rc.returncode == 0, rc.stderr
    assert "resuming from" in rc.stdout
    fresh = tmp_path / "fresh.h5"
    run_ladder(settings, fresh, log=quiet)
    assert_bitwise_equal(killed, fresh)
    check_series(fresh, settings)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(d=1, N=10), "d=1"),
        (dict(d=3, N=4), "N=4"),
        (dict(d=3, N=32, P_start=0.0), "P_start"),
        (dict(d=3, N=32, P_start=-1e-2), "P_start"),
        (dict(d=3, N=32, n_per_decade=0), "n_per_decade"),
        (dict(d=3, N=32, P_max=1e-3), "P_start <= P_max"),
        (dict(d=3, N=32, isostatic_decades=-1), "isostatic_decades"),
        (dict(d=3, N=32, P_min=1e-1), "P_min <= P_start"),
        (dict(d=3, N=32, P_floor=1e-7, P_min=1e-8), "P_floor <= P_min"),
        (dict(d=3, N=32, protocol="fire"), "protocol"),
        (dict(d=3, N=32, stop_delta_z=-1), "stop_delta_z"),
    ],
)
def test_bad_arguments_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        settings_of(seed=0, **kwargs)


def test_cli_refuses_bad_arguments_before_work(tmp_path):
    out = tmp_path / "x.h5"
    rc = subprocess.run(
        [
            sys.executable,
            "-m",
            "jamming.cli",
            "packings",
            "--d",
            "1",
            "--N",
            "10",
            "--seed",
            "0",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert rc.returncode == 2 and "d=1" in rc.stderr
    assert not out.exists() and not partial_dir(out).exists()


def test_nonconverging_step_names_the_system_and_keeps_finished_steps(tmp_path):
    settings = settings_of(d=3, N=32, seed=0, max_fire_iterations=30, **SMALL)
    out = tmp_path / "fail.h5"
    with pytest.raises(ConvergenceError) as info:
        run_ladder(settings, out, log=quiet)
    message = str(info.value)
    for part in ("d=3", "N=32", "seed=0", "target P=0.01", "residual reached"):
        assert part in message
    assert not out.exists()


def test_cli_exits_1_on_a_step_that_does_not_converge_and_keeps_the_checkpoint(tmp_path):
    out = tmp_path / "fail.h5"
    rc = subprocess.run(
        [
            sys.executable,
            "-m",
            "jamming.cli",
            "packings",
            "--d",
            "3",
            "--N",
            "32",
            "--seed",
            "0",
            "--P-max",
            "0.03",
            "--n-per-decade",
            "5",
            "--max-fire-iterations",
            "30",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert rc.returncode == 1, rc.stderr
    assert (
        "jamming packings: error: d=3, N=32, seed=0" in rc.stderr
        and "residual reached" in rc.stderr
    )
    assert not out.exists() and partial_dir(out).is_dir()


@pytest.mark.slow
@pytest.mark.parametrize("d,phi_range,B", [(2, (0.825, 0.855), 2.1), (3, (0.625, 0.655), 6.0)])
def test_low_end_phi_and_delta_z_scaling(tmp_path, d, phi_range, B):
    """N = 256: phi where Delta Z reaches 0 within the literature range (docs/science.md 2:
    0.84 / 0.64 for N -> infinity; O'Hern 2003: 0.842, 0.639) and Delta Z / (N sqrt P)
    near B(d) at P = 1e-2 (P N^2 = 655 >> 1), within 25 %."""
    settings = settings_of(
        d=d, N=256, seed=0, P_start=1e-2, P_max=1e-2, n_per_decade=3, stop_delta_z=0
    )
    out = tmp_path / "s.h5"
    run_ladder(settings, out, log=quiet)
    series = load_series(out)
    t = series.table
    low = t.iloc[0]
    assert series.attrs["low_end"] == "delta_z" and low["delta_z"] == 0
    assert phi_range[0] <= low["phi"] <= phi_range[1]
    top = t[t["k"] == 0].iloc[0]
    b = top["delta_z"] / (256 * np.sqrt(top["P"]))
    assert 0.75 * B <= b <= 1.25 * B


def test_stop_delta_z_ends_the_way_down_at_the_first_step_at_or_below_it(tmp_path):
    """The Figure 1 series (config figure1.stop_delta_z): the way down stops at the
    first step with Delta Z <= stop_delta_z, recorded as low_end "delta_z"."""
    settings = settings_of(d=2, N=32, seed=0, stop_delta_z=2, **SMALL)
    out = tmp_path / "stop.h5"
    run_ladder(settings, out, log=quiet)
    series = check_series(out, settings)
    t = series.table
    assert series.attrs["low_end"] == "delta_z" and series.attrs["stop_delta_z"] == 2
    assert t["delta_z"].iloc[0] <= 2 and (t["delta_z"].iloc[1:] > 2).all()
    full = load_series(out).attrs["P_low"]
    assert t["P"].iloc[0] > full  # it stopped before the low end pressure


def _stored_step(folder, name):
    data = np.load(folder / name)
    previous = {key: data[key] for key in ("positions", "positions_lo", "diameters")}
    previous.update({key: float(data[key]) for key in ("box_length", "phi", "P", "dP_dphi")})
    return previous, {"phi": float(data["before_phi"]), "P": float(data["before_P"])}


def _record_trials(monkeypatch, fail_first=0, unjam_first=0):
    """Record (phi, jammed) of every trial minimisation; the first ``fail_first`` raise,
    the first ``unjam_first`` come back unjammed."""
    trials = []
    original = secant.minimize

    def recording(positions, diameters, box_length, *args, **kwargs):
        if len(trials) < fail_first:
            trials.append((packing_fraction(diameters, box_length, len(positions[0])), None))
            raise MinimizationError(
                "injected", residual=1.0, fire_iterations=7, newton_iterations=0
            )
        result = original(positions, diameters, box_length, *args, **kwargs)
        if len(trials) < unjam_first:
            result = dataclasses.replace(result, jammed=False, energy=0.0, virial=0.0)
        trials.append((packing_fraction(diameters, box_length, len(positions[0])), result.jammed))
        return result

    monkeypatch.setattr(secant, "minimize", recording)
    return trials


SEED3 = dict(d=2, N=256, seed=3, P_start=1e-2, P_max=1e-1, n_per_decade=20, protocol="secant")


def test_unjammed_bound_from_another_start_does_not_trap_the_secant(monkeypatch, test_data):
    """Regression (d=2, N=256, seed=3, 20 per decade, k=-11): the first trial, a whole
    step down from k=-10, unjams at phi_u = 0.8503076; the branch followed from the next
    (jammed) trial is still jammed at phi_u with P = 0.002836 > P* = 0.0028184. The old
    secant took phi_u as a lower bound for every later trial, bisected into it and failed
    after 30 adjustments; the target lies below phi_u on the followed branch. (The
    minimiser with the energy line search finds that first trial jammed, so its being
    unjammed is injected.)"""
    settings = settings_of(**SEED3)
    previous, before = _stored_step(test_data, "ladder_d2_N256_seed3_k-10.npz")
    trials = _record_trials(monkeypatch, unjam_first=1)
    step = ladder.next_step(settings, previous, before, -11)
    P_target = settings.pressure(-11)
    assert abs(step["P"] / P_target - 1) <= settings.P_tolerance
    assert step["residual"] <= settings.residual_tolerance
    _, P = energy_and_pressure(step["positions"], step["diameters"], step["box_length"])
    assert abs(P / P_target - 1) <= settings.P_tolerance
    # the situation is the one described: an unjammed trial first, the answer below it
    phi_u, jammed = trials[0]
    assert jammed is False and all(j for _, j in trials[1:])
    assert step["phi"] < phi_u
    assert step["adjustments"] == len(trials) <= 10


def test_failed_trial_minimisation_is_a_bound_not_the_end(monkeypatch, test_data):
    """A trial that does not minimise (d=3, N=256, seed=1, k=-53: Newton stalled at
    1.18e-10 > 1e-10) used to stop the series; now it bounds phi and the step converges
    from the same start to the same tolerances."""
    settings = settings_of(**SEED3)
    previous, before = _stored_step(test_data, "ladder_d2_N256_seed3_k-10.npz")
    trials = _record_trials(monkeypatch, fail_first=2)
    step = ladder.next_step(settings, previous, before, -11)
    assert abs(step["P"] / settings.pressure(-11) - 1) <= settings.P_tolerance
    assert step["residual"] <= settings.residual_tolerance
    assert [j for _, j in trials[:2]] == [None, None] and trials[-1][1]
    assert trials[1][0] == pytest.approx(0.5 * (trials[0][0] + previous["phi"]), rel=1e-12)
    assert step["fire_iterations"] >= 14


@pytest.mark.parametrize("residual", [3.8e-10, 1.0])
def test_a_trial_that_stalls_in_newton_is_no_bound_on_the_branch(monkeypatch, test_data, residual):
    """Regression (d=3, N=1024, seed=0, k=-379 of the continuation's path): every other
    trial's Newton polish stalled at a residual of 3.8e-10 (> 1e-10, a contact at r = s
    flickering); each counted as unjammed, three bases "ended" and the way down stopped
    at Delta Z = 7 with nothing to re-jam. A jammed trial that stalls near the tolerance
    now only halves the step; one that fails far from it (FIRE crawling at a branch's
    end) still bounds phi, and three such bases end the branch."""
    settings = settings_of(**SEED3)
    previous, before = _stored_step(test_data, "ladder_d2_N256_seed3_k-10.npz")
    trials = []
    original = secant.minimize

    def every_other_stalls(positions, diameters, box_length, *args, **kwargs):
        phi = packing_fraction(diameters, box_length, len(positions[0]))
        if len(trials) < 6 and len(trials) % 2 == 0:
            trials.append((phi, None))
            raise MinimizationError("injected", residual, fire_iterations=7, newton_iterations=3)
        result = original(positions, diameters, box_length, *args, **kwargs)
        trials.append((phi, result.jammed))
        return result

    monkeypatch.setattr(secant, "minimize", every_other_stalls)
    if residual < secant.STALLED_POLISH:
        step = ladder.next_step(settings, previous, before, -11)
        assert abs(step["P"] / settings.pressure(-11) - 1) <= settings.P_tolerance
        assert step["residual"] <= settings.residual_tolerance
        assert step["rejams"] == 0 and step["adjustments"] == len(trials) >= 4
        # a stalled trial halves the step towards its base and bounds nothing
        assert trials[1][0] == pytest.approx(0.5 * (trials[0][0] + previous["phi"]), rel=1e-12)
    else:
        with pytest.raises(ladder.UnjammedError, match="did not minimise"):
            ladder.next_step(settings, previous, before, -11)


SEED2 = dict(d=2, N=128, seed=2, P_start=1e-2, P_max=1e-1, n_per_decade=20)


def test_branch_that_unjams_above_the_target_is_reported_with_its_unjammed_state(
    monkeypatch, test_data
):
    """d=2, N=128, seed=2 (20 per decade): the Delta Z = 1 branch from k=-51 ends between
    P = 2.59e-5 and 2.57e-5; every decompression towards P(-52) = 2.51e-5 unjams the
    packing completely. The secant reports that as BranchEndError (not 30 futile
    adjustments and a 2e6-iteration FIRE stall), with the unjammed configuration."""
    settings = settings_of(protocol="secant", **SEED2)
    previous, before = _stored_step(test_data, "ladder_d2_N128_seed2_k-51.npz")
    trials = _record_trials(monkeypatch)
    with pytest.raises(
        BranchEndError, match=r"N=128, seed=2, target P=2\.51189e-05: the branch ends"
    ) as info:
        secant.target_pressure(settings, previous, settings.pressure(-52), previous["dP_dphi"])
    assert len(trials) <= 8 and sum(j is False for _, j in trials) == secant.BRANCH_END_BASES
    assert min(phi for phi, j in trials if j) > max(phi for phi, j in trials if j is False)
    unjammed = info.value.unjammed
    assert unjammed["phi"] == max(phi for phi, j in trials if j is False) < previous["phi"]
    assert unjammed["positions"].shape == previous["positions"].shape


def test_a_branch_end_where_no_trial_minimises_is_re_jammed_from_fire_s_state(
    monkeypatch, test_data
):
    """The same step, with every decompression that unjams turned into one that does not
    minimise (as at d=2, N=1024, seed=1, k=-62 of the medium scene: FIRE crawled to its
    budget next to the branch's end, and no trial came back unjammed). The branch end
    carries FIRE's end state of the last such trial, and the ladder re-jams from it
    (before: nothing to re-jam from, and the way down ended there)."""
    settings = settings_of(protocol="secant", **SEED2)
    previous, before = _stored_step(test_data, "ladder_d2_N128_seed2_k-51.npz")
    original = secant.minimize
    failed = []

    def unjammed_does_not_minimise(positions, diameters, box_length, *args, **kwargs):
        result = original(positions, diameters, box_length, *args, **kwargs)
        if not result.jammed:
            failed.append(result.positions)
            raise MinimizationError(
                "injected", 3e-3, result.fire_iterations, 0, positions=result.positions
            )
        return result

    monkeypatch.setattr(secant, "minimize", unjammed_does_not_minimise)
    with pytest.raises(BranchEndError) as info:
        secant.target_pressure(settings, previous, settings.pressure(-52), previous["dP_dphi"])
    end = info.value.unjammed
    assert end is not None and len(failed) >= secant.BRANCH_END_BASES
    np.testing.assert_array_equal(end["positions"], failed[-1])
    assert end["phi"] < previous["phi"]
    step = ladder.next_step(settings, previous, before, -52)
    assert step["rejams"] >= 1
    assert abs(step["P"] / settings.pressure(-52) - 1) <= settings.P_tolerance
    assert step["residual"] <= settings.residual_tolerance


@pytest.mark.parametrize("protocol", ["secant", "continuation"])
def test_a_decompression_that_unjams_is_re_jammed_to_the_target(test_data, protocol):
    """The same step: the unjammed configuration is compressed until it jams (a new
    branch of P(phi)) and brought to the target; the step records the re-jam. With
    the continuation this is also the step whose prediction lands past a
    rearrangement: its corrector fails there and the fallback takes over."""
    settings = settings_of(protocol=protocol, **SEED2)
    previous, before = _stored_step(test_data, "ladder_d2_N128_seed2_k-51.npz")
    step = ladder.next_step(settings, previous, before, -52)
    P_target = settings.pressure(-52)
    assert abs(step["P"] / P_target - 1) <= settings.P_tolerance
    assert step["residual"] <= settings.residual_tolerance
    assert (
        residual(
            step["positions"], step["diameters"], 1.0 * step["box_length"], step["positions_lo"]
        )
        <= settings.residual_tolerance
    )
    _, P = energy_and_pressure(step["positions"], step["diameters"], step["box_length"])
    assert abs(P / P_target - 1) <= settings.P_tolerance
    assert step["rejams"] >= 1 and step["phi_unjammed"] < previous["phi"]
    assert step["fire_fallback"] == (1 if protocol == "continuation" else 0)
    _, _, count = count_contacts(step["positions"], step["diameters"], step["box_length"])
    assert count.delta_z == step["delta_z"] >= 0


def test_a_re_jam_is_an_event_of_the_series_and_one_that_fails_ends_the_way_down(
    monkeypatch, tmp_path
):
    small = settings_of(d=2, N=32, seed=0, **SMALL)
    real = ladder.next_step

    def rejamming(settings_, previous_, before_, k, response=None):
        step = real(settings_, previous_, before_, k, response)
        if k == -2:
            step.update(rejams=1, phi_unjammed=previous_["phi"] - 1e-3)
        if k == -4:
            raise UnjammedError("injected: could not re-jam")
        return step

    monkeypatch.setattr(ladder, "next_step", rejamming)
    lines = []
    out = tmp_path / "ends.h5"
    run_ladder(small, out, log=lines.append)
    series = load_series(out)
    assert series.attrs["low_end"] == "unjammed" and not series.attrs["complete"]
    assert "injected: could not re-jam" in series.attrs["low_end_reason"]
    assert sorted(series.ks)[0] == -3
    assert any(line.startswith("low end not reached: injected") for line in lines)
    events = series.events
    assert list(events["kind"]) == ["rejam"] and list(events["k"]) == [-2]
    row, t = events.iloc[0], series.table
    assert row["phi_before"] == t[t["k"] == -1].iloc[0]["phi"]
    assert row["phi_after"] == t[t["k"] == -2].iloc[0]["phi"]
    assert row["phi_jump"] == pytest.approx(row["phi_after"] - row["phi_before"], abs=1e-15)
    assert row["delta_z_before"] == t[t["k"] == -1].iloc[0]["delta_z"]
    assert row["delta_z_after"] == t[t["k"] == -2].iloc[0]["delta_z"]


def test_low_end_rule_p_min_and_decades_below_the_isostatic_step(tmp_path):
    """P_low = max(P_floor, min(P_min, P_iso 10^-isostatic_decades)); with decades > 0
    the way down goes on until Delta Z = 0 is reached, and then that many decades."""
    rule = settings_of(d=2, N=32, seed=0, P_min=1e-7, isostatic_decades=1.5, P_floor=1e-12)
    assert rule.low_end_pressure(None) == 1e-12
    assert rule.low_end_pressure(3e-6) == pytest.approx(3e-6 * 10**-1.5)
    assert rule.low_end_pressure(1e-4) == 1e-7
    assert rule.low_end_pressure(1e-13) == 1e-12
    fixed = settings_of(d=2, N=32, seed=0, P_min=1e-7)
    assert fixed.low_end_pressure(None) == fixed.low_end_pressure(1e-9) == 1e-7
    # a series with P_min above its isostatic step: one decade below that step
    settings = settings_of(d=2, N=32, seed=0, **{**SMALL, "P_min": 1e-2, "isostatic_decades": 1})
    out = tmp_path / "decade.h5"
    run_ladder(settings, out, log=quiet)
    series = check_series(out, settings)
    k_iso = series.attrs["k_isostatic"]
    assert series.attrs["P_low"] == pytest.approx(settings.pressure(k_iso) / 10, rel=1e-12)
    assert min(series.ks) == k_iso - settings.n_per_decade
