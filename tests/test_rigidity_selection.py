"""Where the rigidity stage computes the SSS basis and the rank (issue 15).

``rigidity.sss_max_per_delta_z`` puts the basis only at the steps the force volume picks
with the same cap (``select_steps``), ``rigidity.rank_every`` the factorisation of K only
there and at every rank_every-th step; the other steps are counting-only
(``analyze(..., rank=False)``). On a short series of reference packings: the basis sits
exactly at the chosen steps and the force volume finds it at every step it picks; a
counting-only step holds the full analysis' counting and forces and is recognisable; the
defaults give the file of one full analysis per step; a killed job resumes without
recomputing a saved step, and other settings or bad values are refused.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest
from test_rigidity_series import FakeSeries, assert_same_contents, h5_contents

from jamming import rigidity as rg
from jamming.forcevolume.series import select_steps
from jamming.io import SettingsMismatch, provenance
from jamming.rigidity import series as rseries

SSS_MAX = 10
# The dense route keeps these seconds-fast (the sparse one is tested in test_rigidity_series).
METHOD = "dense"
# k = -1 .. 5 and their Delta Z: 4, 5, 5, 5, 8, 4 (the p = 1e-4 file) and 241 (p = 0.1).
DELTA_Z = [4, 5, 5, 5, 8, 4, 241]


@pytest.fixture(scope="module")
def series(goodrich):
    """Seven reference packings as a ladder, P increasing with k; three share Delta Z = 5."""
    packs = [goodrich("3d_bi_N128_Lp-4.0.nc", i) for i in range(6)]
    packs.append(goodrich("3d_bi_N128_Lp-1.0.nc", 0))
    return FakeSeries(packs, [1e-4 * (1 + 0.1 * i) for i in range(6)] + [1e-1])


@pytest.fixture(scope="module")
def full(series):
    """Today's analysis of every step (the call the driver made before issue 15)."""
    out = {}
    for k in series.table["k"]:
        out[int(k)] = rg.analyze(
            *series.packing(k), method=METHOD, max_basis_delta_z=SSS_MAX, seed=int(k) & 0x7FFFFFFF
        )
    assert [out[k].delta_z for k in sorted(out)] == DELTA_Z
    return out


@pytest.fixture(scope="module")
def capped(series, tmp_path_factory):
    """The series with at most 1 basis per Delta Z and the rank at k % 3 == 0."""
    out = tmp_path_factory.mktemp("rigidity") / "seed0.h5"
    rg.analyze_series(
        series,
        out,
        provenance(None, 0),
        SSS_MAX,
        method=METHOD,
        sss_max_per_delta_z=1,
        rank_every=3,
    )
    return rg.load_rigidity(out)


def calls_of(monkeypatch, fail_at=None):
    """Patch the driver's ``analyze``: record (k, rank) of each call, raise at ``fail_at``."""
    calls = []
    real = rg.analyze

    def recorded(*args, **kwargs):
        seed = kwargs["seed"]
        calls.append((-1 if seed == 0x7FFFFFFF else seed, kwargs.get("rank", True)))
        if len(calls) == fail_at:
            raise KeyboardInterrupt("killed")
        return real(*args, **kwargs)

    monkeypatch.setattr(rseries, "analyze", recorded)
    return calls


def test_the_basis_is_exactly_at_the_steps_select_steps_picks(series, full, capped):
    t = capped.table.sort_values("k").reset_index(drop=True)
    chosen = select_steps(t["delta_z"].to_numpy(), t["P"].to_numpy(), SSS_MAX, 1)
    # one of each Delta Z in range: the middle of the three Delta Z = 5, the later Delta Z = 4
    assert list(t["k"][chosen]) == [1, 3, 4]
    np.testing.assert_array_equal(t["has_sss"], chosen)
    for k, pick in zip(t["k"], chosen, strict=True):
        F = capped.sss(int(k))
        if pick:
            np.testing.assert_array_equal(F, full[int(k)].sss)  # the same basis, bitwise
        else:
            assert F is None
    assert capped.attrs["sss_max_per_delta_z"] == 1 and capped.attrs["rank_every"] == 3
    assert capped.attrs["sss_max_delta_z"] == SSS_MAX


def test_the_rank_is_at_the_basis_steps_and_every_rank_every_th(series, full, capped):
    t = capped.table.set_index("k")
    # k = 0 (k % 3 == 0) is a rank step without the basis (Delta Z = 5 took k = 1): the
    # analysis without F, whose singular values differ from those of an SVD with F at
    # round-off
    plain = rg.analyze(*series.packing(0), basis=False, method=METHOD, seed=0)
    for k, ref in ((0, plain), (1, full[1]), (3, full[3]), (4, full[4])):
        step = capped.step(k)
        assert t.loc[k, "method"] == ref.method != "counting"
        assert step["rank"] == ref.rank == 3 * (ref.n_stable - 1)
        np.testing.assert_array_equal(step["singular_values"], ref.singular_values)
    # k = 0 is a rank step without the basis (Delta Z = 5 took k = 1)
    assert not t.loc[0, "has_sss"] and math.isfinite(t.loc[0, "sigma_min"])
    for k in (-1, 2, 5):
        row, step = t.loc[k], capped.step(k)
        assert row["method"] == "counting" and row["rank"] == -1 and row["n_sss"] == -1
        assert step["singular_values"].size == 0 and step["sss"] is None
        assert not row["has_sss"] and row["flag"] == ""  # no flag for the missing rank
        for name in ("sigma_min", "sigma_zero_max", "sss_gap", "span_error", "sss_residual"):
            assert math.isnan(row[name]), name


def test_counting_only_steps_hold_the_counting_and_forces_of_the_full_analysis(full, capped):
    t = capped.table.set_index("k")
    for k in (-1, 2, 5):
        step, ref = capped.step(k), full[k]
        assert (step["delta_z"], step["n_contacts"], step["n_stable"]) == (
            ref.delta_z,
            ref.n_contacts,
            ref.n_stable,
        )
        np.testing.assert_array_equal(step["stable"], ref.stable)
        np.testing.assert_array_equal(step["contacts"], ref.contacts)
        np.testing.assert_array_equal(step["forces"], ref.forces)
        assert t.loc[k, "force_balance"] == ref.checks["force_balance"]
        assert t.loc[k, "min_force"] == ref.checks["min_force"]
        assert t.loc[k, "dz"] == ref.dz


def test_the_force_volume_with_the_same_cap_finds_a_basis_at_every_step_it_picks(capped, tmp_path):
    from jamming.forcevolume.series import SeriesSettings, forcevolume_series, rigidity_steps

    t = capped.table
    for fv_max in (4, 5, 8, SSS_MAX):  # any force-volume limit up to rigidity's
        picks = select_steps(t["delta_z"].to_numpy(), t["P"].to_numpy(), fv_max, 1)
        assert picks.any()
        assert all(capped.sss(int(k)) is not None for k in t["k"][picks]), fv_max
    # and the stage itself (the exact volumes of Delta Z = 4 and 5: fast) has no failed row
    settings = SeriesSettings.from_config(
        {"max_delta_z": 5, "max_per_delta_z": 1, "method": "exact"}, seed=0
    )
    result = forcevolume_series(
        rigidity_steps(capped), tmp_path / "fv.csv", provenance(None, 0), settings, capped.attrs
    )
    assert sorted(result.table["k"]) == [1, 4]
    assert (result.table["note"].fillna("") == "").all(), list(result.table["note"])
    assert np.isfinite(result.table["log_V_f"]).all()


def test_the_force_volume_command_refuses_another_cap(capped, tmp_path):
    from jamming.commands import forcevolume as command

    parser = argparse.ArgumentParser()
    command.register(parser.add_subparsers())
    for fv_cap in ("2", "0"):
        args = parser.parse_args(
            ["forcevolume", str(capped.path), str(tmp_path / "fv.csv"), "--max-per-delta-z", fv_cap]
        )
        with pytest.raises(ValueError, match=r"--max-per-delta-z 1.*sss-max-per-delta-z 0"):
            args.func(args)
    assert not (tmp_path / "fv.csv").exists()


def test_a_rigidity_cap_other_than_the_force_volumes_is_refused_by_the_config():
    from jamming.config import ConfigError, validate_scene

    def scene(rigidity_cap, fv_cap):
        return {
            "systems": [{"d": 3, "N": 64}],
            "rigidity": {"sss_max_per_delta_z": rigidity_cap},
            "forcevolume": {"max_per_delta_z": fv_cap},
        }

    with pytest.raises(ConfigError, match=r"max_per_delta_z=2.*cap of 1.*expected 0 .* or 2"):
        validate_scene(scene(1, 2))
    with pytest.raises(ConfigError, match=r"no cap.*cap of 2.*expected 0, got 2"):
        validate_scene(scene(2, 0))
    for ok in ((0, 2), (2, 2), (0, 0), (0, None)):
        validate_scene(scene(*ok))


def test_the_defaults_give_one_full_analysis_per_step_bitwise(series, full, tmp_path, monkeypatch):
    """Cap 0 and rank_every 1: the file the driver wrote before issue 15 (with the two
    new root attributes), one analyze call per step."""
    calls = calls_of(monkeypatch)
    out = tmp_path / "seed0.h5"
    rg.analyze_series(series, out, provenance(None, 0), SSS_MAX, method=METHOD)
    assert sorted(calls) == [(k, True) for k in range(-1, 6)]
    expected = tmp_path / "today.h5"
    steps = [
        rseries.step_fields(full[k], rseries.step_record(full[k], k, P, 0.0))
        for k, P in zip(series.table["k"], series.table["P"], strict=True)
    ]
    rseries._write_series(
        expected, dict(series.attrs), steps, provenance(None, 0), SSS_MAX, METHOD,
        rg.DEFAULT_FACTORIZATION,
    )  # fmt: skip
    assert_same_contents(h5_contents(out), h5_contents(expected))
    attrs = rg.load_rigidity(out).attrs
    assert (attrs["sss_max_per_delta_z"], attrs["rank_every"]) == (0, 1)
    # explicit defaults are the same settings (and the same file)
    again = tmp_path / "again.h5"
    rg.analyze_series(
        series,
        again,
        provenance(None, 0),
        SSS_MAX,
        method=METHOD,
        sss_max_per_delta_z=0,
        rank_every=1,
    )
    assert_same_contents(h5_contents(again), h5_contents(out))


def test_a_killed_job_resumes_without_recomputing_a_saved_step(
    series, capped, tmp_path, monkeypatch
):
    out = tmp_path / "seed0.h5"
    options = dict(sss_max_per_delta_z=1, rank_every=3)
    calls = calls_of(monkeypatch, fail_at=10)
    with pytest.raises(KeyboardInterrupt):
        rg.analyze_series(series, out, provenance(None, 0), SSS_MAX, method=METHOD, **options)
    # pass 1 counted all seven and saved k = 5 (out of range, no rank step); pass 2 saved
    # k = -1 (counting) and k = 0 (rank) before it was killed at k = 1
    assert calls[:7] == [(k, False) for k in range(-1, 6)]
    assert calls[7:] == [(-1, False), (0, True), (1, True)]
    # other settings are refused before any work
    calls = calls_of(monkeypatch)
    with pytest.raises(SettingsMismatch, match="rank_every: saved 3, now 2"):
        rg.analyze_series(
            series,
            out,
            provenance(None, 0),
            SSS_MAX,
            method=METHOD,
            sss_max_per_delta_z=1,
            rank_every=2,
        )
    with pytest.raises(SettingsMismatch, match="sss_max_per_delta_z: saved 1, now 0"):
        rg.analyze_series(series, out, provenance(None, 0), SSS_MAX, method=METHOD, rank_every=3)
    assert calls == []
    rg.analyze_series(series, out, provenance(None, 0), SSS_MAX, method=METHOD, **options)
    saved = {5, -1, 0}
    assert not saved & {k for k, _ in calls}
    assert sorted(calls) == [(1, False), (1, True), (2, False), (2, False), (3, False),
                             (3, True), (4, False), (4, True)]  # fmt: skip
    assert_same_contents(h5_contents(out), h5_contents(capped.path))


def test_bad_values_are_refused_before_any_work(series, tmp_path, monkeypatch):
    calls = calls_of(monkeypatch)
    out = tmp_path / "x.h5"
    for options, message in (
        ({"rank_every": 0}, "rank_every must be >= 1, got 0"),
        ({"rank_every": 2.5}, "rank_every must be an integer, got 2.5"),
        ({"sss_max_per_delta_z": -1}, "sss_max_per_delta_z must be >= 0, got -1"),
        ({"sss_max_per_delta_z": True}, "sss_max_per_delta_z must be an integer"),
    ):
        with pytest.raises(ValueError, match=message):
            rg.analyze_series(series, out, provenance(None, 0), SSS_MAX, method=METHOD, **options)
    assert calls == [] and not out.with_name(out.name + ".partial").exists()
    from jamming.commands import rigidity as command

    parser = argparse.ArgumentParser()
    command.register(parser.add_subparsers())
    for flag, value, message in (
        ("--rank-every", "0", "--rank-every must be >= 1"),
        ("--sss-max-per-delta-z", "-1", "--sss-max-per-delta-z must be >= 0"),
    ):
        args = parser.parse_args(["rigidity", "missing.h5", str(out), flag, value])
        with pytest.raises(ValueError, match=message):
            args.func(args)


def test_counting_only_analysis_still_flags_delta_z_below_zero(packing):
    """Missed contacts: Delta Z < 0 is flagged without the rank, the floppy mode only with it."""
    positions, diameters, box = packing("2d_polyuniform_N64_Lp-4.0.nc", 0)
    net = rg.contact_network(positions, diameters, box)
    # an isostatic network (Delta Z = 0) less two contacts: one floppy mode
    cut = dict(pairs=net.pairs[2:], normals=net.normals[2:], stable=net.stable)
    counted = rg.analyze_network(**cut, forces=net.forces[2:], rank=False)
    assert counted.delta_z == -2 and counted.method == "counting" and counted.rank == -1
    assert counted.flag.startswith("Delta Z = -2 < 0") and "floppy" not in counted.flag
    ranked = rg.analyze_network(**cut, forces=net.forces[2:])
    assert ranked.flag.startswith(counted.flag.split(";")[0]) and "floppy mode" in ranked.flag
    # the whole network: nothing to flag, and the same counting as the full analysis
    whole = rg.analyze(positions, diameters, box, rank=False)
    ref = rg.analyze(positions, diameters, box)
    assert whole.flag == "" == ref.flag and whole.delta_z == ref.delta_z == 0
    assert whole.checks == {k: ref.checks[k] for k in ("force_balance", "min_force")}
    assert not whole.counting_ok and ref.counting_ok and whole.n_sss == -1
    with pytest.raises(ValueError, match="method must be"):
        rg.analyze(positions, diameters, box, rank=False, method="fast")


def test_the_cost_model_counts_the_calls_the_stage_makes(capped):
    """``cluster-estimate --measured``: a rigidity job's units from its file are its full
    analyses plus COUNTING_FRACTION x its counting calls (the call trace of
    test_a_killed_job_resumes_without_recomputing_a_saved_step: 7 counts in the first
    pass, 2 recounts, 4 full analyses)."""
    from jamming import cluster
    from jamming.commands.cluster import _rigidity_units

    assert _rigidity_units(capped.path, 7) == pytest.approx(4 + cluster.COUNTING_FRACTION * 9)


def test_the_command_passes_both_keys_on(tmp_path, monkeypatch):
    import jamming.packings.series as packings_series
    from jamming.commands import rigidity as command

    seen = {}
    monkeypatch.setattr(packings_series, "load_series", lambda path: "series")
    monkeypatch.setattr(rg, "analyze_series", lambda *args, **kwargs: seen.update(kwargs))
    packings = tmp_path / "packings.h5"
    packings.write_bytes(b"")
    parser = argparse.ArgumentParser()
    command.register(parser.add_subparsers())
    argv = ["rigidity", str(packings), str(tmp_path / "out.h5")]
    args = parser.parse_args([*argv, "--sss-max-per-delta-z", "2", "--rank-every", "10"])
    assert args.func(args) == 0
    assert (seen["sss_max_per_delta_z"], seen["rank_every"]) == (2, 10)
