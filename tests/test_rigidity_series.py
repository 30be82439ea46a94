"""The rigidity stage over a ladder (jamming.rigidity.series) and its command.

The rigidity_series file round trip (d, N, seed from the input's attributes, delta z
= 2 Delta Z / N in the table), resume through the step store (a killed job gives the
same final file as an uninterrupted one; other settings are refused, --no-resume starts
afresh), the reader's refusals, and the command on a short real ladder.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from jamming import rigidity as rg
from jamming.io import FileFormatError, SettingsMismatch, hdf5_atomic, provenance
from jamming.rigidity import series as rseries


class FakeSeries:
    """The part of jamming.packings.series.PackingSeries the rigidity stage uses (docs/contracts.md)."""

    def __init__(self, packings, P):
        self._packings = packings
        self.table = pd.DataFrame({"k": np.arange(len(packings)) - 1, "P": P})
        self.attrs = {"d": 3, "N": 128, "seed": 0, "convention": "paper", "complete": True}

    def packing(self, k):
        p = self._packings[int(k) + 1]
        return p.positions, p.diameters, p.box_length


@pytest.fixture
def series(goodrich):
    """Three reference packings as a ladder; the two at p = 1e-4 have rattlers."""
    packs = [goodrich("3d_bi_N128_Lp-4.0.nc", i) for i in (0, 4)]
    packs.append(goodrich("3d_bi_N128_Lp-1.0.nc", 0))
    return FakeSeries(packs, [1e-4, 1.1e-4, 1e-1])


def counting(monkeypatch, fail_at=None):
    """Patch the driver's ``analyze`` to count its calls (and raise on call ``fail_at``)."""
    calls = []
    real = rg.analyze

    def counted(*args, **kwargs):
        calls.append(1)
        if len(calls) == fail_at:
            raise KeyboardInterrupt("killed")
        return real(*args, **kwargs)

    monkeypatch.setattr(rseries, "analyze", counted)
    return calls


def h5_contents(path, ignore=("seconds",)):
    """Every dataset and attribute of an HDF5 file, by path (provenance and timings left out)."""
    import h5py

    out = {}

    def attrs(name, obj):
        for key, value in obj.attrs.items():
            if not key.startswith("provenance_") and key not in ignore:
                out[f"{name}@{key}"] = value

    with h5py.File(path, "r") as f:
        attrs("/", f)

        def visit(name, obj):
            attrs(name, obj)
            if isinstance(obj, h5py.Dataset):
                data = obj[()]
                if data.dtype.names:
                    data = {n: data[n] for n in data.dtype.names if n not in ignore}
                out[name] = data

        f.visititems(visit)
    return out


def assert_same_contents(a, b):
    assert sorted(a) == sorted(b)
    for key in a:
        x, y = a[key], b[key]
        if isinstance(x, dict):
            assert sorted(x) == sorted(y), key
            for n in x:
                np.testing.assert_array_equal(x[n], y[n], err_msg=f"{key}:{n}")
        else:
            np.testing.assert_array_equal(x, y, err_msg=key)
            assert np.asarray(x).dtype == np.asarray(y).dtype, key


# --------------------------------------------------------------------------- series files


def test_series_file_round_trip(series, tmp_path):
    out = tmp_path / "rigidity" / "seed0.h5"
    record = provenance("abc123", 0)
    rg.analyze_series(series, out, record, sss_max_delta_z=10)
    loaded = rg.load_rigidity(out)
    assert loaded.path == out
    assert list(loaded.table["k"]) == [-1, 0, 1]  # sorted by P
    assert loaded.attrs["provenance_config_hash"] == "abc123" and loaded.attrs["d"] == 3
    assert (loaded.attrs["N"], loaded.attrs["seed"]) == (128, 0)
    for k in (-1, 0, 1):
        packing = series.packing(k)
        direct = rg.analyze(*packing, max_basis_delta_z=10, seed=k & 0x7FFFFFFF)
        step = loaded.step(k)
        assert step["delta_z"] == direct.delta_z and step["rank"] == direct.rank
        np.testing.assert_array_equal(step["stable"], direct.stable)
        np.testing.assert_array_equal(step["contacts"], direct.contacts)
        np.testing.assert_array_equal(step["forces"], direct.forces)
        np.testing.assert_array_equal(step["singular_values"], direct.singular_values)
        row = loaded.table[loaded.table["k"] == k].iloc[0]
        assert row["delta_z"] == direct.delta_z and row["flag"] == "" and row["dz"] == direct.dz
        if direct.delta_z <= 10:
            np.testing.assert_array_equal(loaded.sss(k), direct.sss)
            assert row["has_sss"] and row["sss_gap"] > 1e10
        else:
            assert loaded.sss(k) is None and step["sss"] is None and not row["has_sss"]
    assert not out.with_name(out.name + ".partial").exists()


def test_file_dz_is_two_delta_z_over_all_particles(series, tmp_path):
    # Independent of RigidityResult.dz: from the file's own N (rattlers included).
    out = tmp_path / "seed0.h5"
    rg.analyze_series(series, out, provenance(None, 0), sss_max_delta_z=10)
    loaded = rg.load_rigidity(out)
    t, n = loaded.table, loaded.attrs["N"]
    assert (t["n_stable"] < n).sum() == 2  # the p = 1e-4 steps have rattlers
    np.testing.assert_array_equal(t["dz"], 2 * t["delta_z"] / n)
    assert (t["dz"] != 2 * t["delta_z"] / t["n_stable"])[t["n_stable"] < n].all()


def test_killed_job_resumes_to_the_same_file(series, tmp_path, monkeypatch):
    whole = tmp_path / "whole.h5"
    rg.analyze_series(series, whole, provenance(None, 0), sss_max_delta_z=10)
    out = tmp_path / "seed0.h5"
    calls = counting(monkeypatch, fail_at=2)
    with pytest.raises(KeyboardInterrupt):
        rg.analyze_series(series, out, provenance(None, 0), sss_max_delta_z=10)
    assert not out.exists() and out.with_name(out.name + ".partial").is_dir()
    calls = counting(monkeypatch)
    rg.analyze_series(series, out, provenance(None, 0), sss_max_delta_z=10)
    assert len(calls) == 2  # the first step came from the saved steps
    assert len(rg.load_rigidity(out).table) == 3
    assert not out.with_name(out.name + ".partial").exists()
    assert_same_contents(h5_contents(out), h5_contents(whole))


def test_other_settings_are_refused_and_no_resume_starts_afresh(series, tmp_path, monkeypatch):
    out = tmp_path / "seed0.h5"
    counting(monkeypatch, fail_at=2)
    with pytest.raises(KeyboardInterrupt):
        rg.analyze_series(series, out, provenance(None, 0), sss_max_delta_z=10)
    calls = counting(monkeypatch)
    with pytest.raises(SettingsMismatch, match="sss_max_delta_z: saved 10, now 3"):
        rg.analyze_series(series, out, provenance(None, 0), sss_max_delta_z=3)
    with pytest.raises(SettingsMismatch, match="method"):
        rg.analyze_series(series, out, provenance(None, 0), sss_max_delta_z=10, method="dense")
    # Another input packings series (here: another seed) is another job.
    series.attrs["seed"] = 1
    with pytest.raises(SettingsMismatch, match="packings.seed: saved 0, now 1"):
        rg.analyze_series(series, out, provenance(None, 1), sss_max_delta_z=10)
    series.attrs["seed"] = 0
    assert calls == [] and not out.exists()
    rg.analyze_series(series, out, provenance(None, 0), sss_max_delta_z=3, resume=False)
    assert len(calls) == 3
    assert not rg.load_rigidity(out).table["has_sss"].iloc[-1]


def test_series_without_seed_or_k_is_refused(series, tmp_path):
    del series.attrs["seed"]
    with pytest.raises(ValueError, match=r"no attribute\(s\) \['seed'\]"):
        rg.analyze_series(series, tmp_path / "x.h5", provenance(None, 0), sss_max_delta_z=10)
    series.attrs["seed"] = 0
    series.table = series.table.drop(columns="k")
    with pytest.raises(ValueError, match="no column 'k'"):
        rg.analyze_series(series, tmp_path / "x.h5", provenance(None, 0), sss_max_delta_z=10)
    with pytest.raises(ValueError, match="sss_max_delta_z must be >= 0"):
        rg.analyze_series(series, tmp_path / "x.h5", provenance(None, 0), sss_max_delta_z=-1)


def test_loader_refuses_foreign_files(tmp_path):
    path = tmp_path / "other.h5"
    with hdf5_atomic(path, "packings_series", provenance(None, 0)) as f:
        f.create_group("steps")
    with pytest.raises(FileFormatError, match="rigidity_series"):
        rg.load_rigidity(path)
    with pytest.raises(FileFormatError, match="no such file"):
        rg.load_rigidity(tmp_path / "missing.h5")


# --------------------------------------------------------------------------- real ladder


@pytest.fixture(scope="module")
def ladder_file(tmp_path_factory):
    ladder = pytest.importorskip("jamming.packings.ladder")
    out = tmp_path_factory.mktemp("packings") / "seed0.h5"
    settings = ladder.LadderSettings.from_config(3, 32, 0, P_start=1e-2, P_max=3e-2, n_per_decade=5)
    ladder.run_ladder(settings, out, log=lambda line: None)
    return out


def cli(*args):
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "jamming.cli", "rigidity", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.slow
def test_cli_on_a_short_real_ladder(ladder_file, tmp_path, monkeypatch):
    from jamming.packings.series import load_series

    out = tmp_path / "rigidity.h5"
    # Steps saved by a killed run with other settings: refused, then --no-resume.
    counting(monkeypatch, fail_at=2)
    with pytest.raises(KeyboardInterrupt):
        rg.analyze_series(load_series(ladder_file), out, provenance(None, 0), sss_max_delta_z=5)
    refused = cli(
        ladder_file, out, "--sss-max-delta-z", "6", "--config-hash", "cafe", "--seed", "0"
    )
    assert refused.returncode == 2 and "sss_max_delta_z: saved 5, now 6" in refused.stderr
    assert "--no-resume" in refused.stderr and not out.exists()
    run = cli(
        ladder_file,
        out,
        "--sss-max-delta-z",
        "6",
        "--config-hash",
        "cafe",
        "--seed",
        "0",
        "--no-resume",
    )
    assert run.returncode == 0, run.stderr
    packings = load_series(ladder_file)
    result = rg.load_rigidity(out)
    assert (
        result.attrs["provenance_config_hash"] == "cafe" and result.attrs["provenance_seed"] == "0"
    )
    assert result.attrs["sss_max_delta_z"] == 6 and result.attrs["N"] == 32
    assert (result.attrs["d"], result.attrs["seed"]) == (3, 0)
    t, p = result.table, packings.table
    assert list(t["k"]) == list(p["k"]) and len(t) >= 5
    # The same contacts and rattlers as the ladder, and every check holds.
    np.testing.assert_array_equal(t["delta_z"], p["delta_z"])
    np.testing.assert_array_equal(t["n_stable"], p["n_stable"])
    np.testing.assert_array_equal(t["n_contacts"], p["n_contacts"])
    assert (t["flag"] == "").all(), list(t["flag"])
    assert (t["rank"] == 3 * (t["n_stable"] - 1)).all()
    # Extended-precision positions: |R^T f*|/|f*| at the ladder's residual (max net
    # force / mean contact force <= 1e-10, so the 2-norm ratio stays below ~1e-9).
    assert (t["force_balance"] < 1e-9).all()
    np.testing.assert_array_equal(t["has_sss"], t["delta_z"] <= 6)
    assert (t["span_error"][t["has_sss"]] < 1e-8).all()
    assert t["span_error"][~t["has_sss"]].isna().all()
    for k, dz in zip(t["k"], t["delta_z"], strict=True):
        F = result.sss(k)
        if dz <= 6:
            assert F.shape == (result.step(k)["n_contacts"], dz + 1)
        else:
            assert F is None
    bad = cli(ladder_file, tmp_path / "x.h5", "--sss-max-delta-z", "-1")
    assert bad.returncode == 2 and "sss-max-delta-z" in bad.stderr


def test_command_default_comes_from_the_schema():
    import argparse

    from jamming.commands import rigidity as command
    from jamming.config import default

    parser = argparse.ArgumentParser()
    command.register(parser.add_subparsers())
    args = parser.parse_args(["rigidity", "in.h5", "out.h5"])
    assert args.sss_max_delta_z == default("rigidity.sss_max_delta_z")
    assert args.sss_max_per_delta_z == default("rigidity.sss_max_per_delta_z") == 0
    assert args.rank_every == default("rigidity.rank_every") == 1
    assert args.method == "auto" and not args.no_resume


@pytest.mark.slow
def test_extended_positions_give_the_forces_of_the_minimised_packing(ladder_file):
    from jamming.packings.series import load_series

    series = load_series(ladder_file)
    # The highest-P step: float64 positions carry f* to ~1e-16 L / overlap, 1e-8 only where
    # the overlaps are large (the ladder now also runs far below the isostatic point).
    k = int(series.table.sort_values("P")["k"].iloc[-1])
    plain = rg.analyze(*series.packing(k))
    extended = rg.analyze(*series.packing_extended(k))
    np.testing.assert_array_equal(plain.contacts, extended.contacts)
    np.testing.assert_allclose(plain.forces, extended.forces, rtol=1e-8)
    assert extended.checks["force_balance"] <= plain.checks["force_balance"] * 1.5
