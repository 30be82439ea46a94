"""Provenance, atomic writes and checked reads of results files."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pandas as pd
import pytest

from jamming import __version__
from jamming.io import (
    FileFormatError,
    atomic_path,
    config_hash,
    hdf5_atomic,
    open_hdf5,
    provenance,
    read_csv,
    read_hdf5_provenance,
    read_json,
    write_csv,
    write_json,
)


def test_provenance_has_every_field():
    record = provenance({"a": 1}, seed=7, stage="test")
    for key in (
        "package_version",
        "git_commit",
        "config_hash",
        "seed",
        "library_versions",
        "created_utc",
    ):
        assert record[key]
    assert record["package_version"] == __version__
    assert record["seed"] == "7"
    assert record["config_hash"] == config_hash({"a": 1})
    assert set(json.loads(record["library_versions"])) >= {
        "numpy",
        "scipy",
        "numba",
        "h5py",
        "python",
    }
    assert provenance("abcd")["config_hash"] == "abcd"


def test_config_hash_is_order_independent_and_value_sensitive():
    assert config_hash({"a": 1, "b": [1, 2]}) == config_hash({"b": [1, 2], "a": 1})
    assert config_hash({"a": 1}) != config_hash({"a": 2})
    assert len(config_hash({"a": 1})) == 16


def test_atomic_path_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half written")
            raise RuntimeError("killed")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_hdf5_roundtrip_and_kind_check(tmp_path):
    path = tmp_path / "x.h5"
    record = provenance("hash1", seed=3)
    with hdf5_atomic(path, "packing_series", record) as f:
        f["a"] = np.arange(5)
    with open_hdf5(path, "packing_series") as f:
        assert read_hdf5_provenance(f)["seed"] == "3"
        assert f["a"][()].tolist() == [0, 1, 2, 3, 4]
    with pytest.raises(FileFormatError, match="expected 'rigidity_series'"):
        open_hdf5(path, "rigidity_series")


def test_foreign_and_corrupt_files_are_named(tmp_path):
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = 1
    with pytest.raises(FileFormatError, match="foreign.h5"):
        open_hdf5(foreign, "packing_series")
    corrupt = tmp_path / "corrupt.h5"
    corrupt.write_bytes(b"not hdf5 at all")
    with pytest.raises(FileFormatError, match="not a readable HDF5"):
        open_hdf5(corrupt, "packing_series")
    with pytest.raises(FileFormatError, match="no such file"):
        open_hdf5(tmp_path / "missing.h5", "packing_series")


def test_csv_roundtrip_keeps_full_precision(tmp_path):
    frame = pd.DataFrame({"P": [1e-9, 1 / 3], "method": ["exact", "rare_event"]})
    path = write_csv(tmp_path / "t.csv", frame, "forcevolume_series", provenance("h", seed=1))
    back, record = read_csv(path, "forcevolume_series")
    assert back["P"].tolist() == frame["P"].tolist()
    assert record["seed"] == "1"
    with pytest.raises(FileFormatError, match="expected 'summary_table'"):
        read_csv(path, "summary_table")


def test_json_roundtrip(tmp_path):
    path = write_json(
        tmp_path / "f.json", {"A": np.float64(2.5)}, "angoricity_fit", provenance("h")
    )
    doc = read_json(path, "angoricity_fit")
    assert doc["A"] == 2.5 and doc["provenance"]["config_hash"] == "h"
    with pytest.raises(FileFormatError):
        read_json(path, "summary_table")


def test_atomic_writes_are_readable_by_others_under_the_umask(tmp_path):
    import os
    import stat

    old = os.umask(0o022)
    try:
        path = write_csv(
            tmp_path / "m.csv", pd.DataFrame({"a": [1]}), "summary_table", provenance("h")
        )
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_goodrich_reader_checks_the_file(tmp_path, goodrich_dir):
    from jamming.io import load_goodrich

    packing = load_goodrich(goodrich_dir / "3d_bi_N128_Lp-4.0.nc", 0)
    assert packing.positions.shape == (128, 3) and packing.diameters.shape == (128,)
    assert packing.pressure_ohern == pytest.approx(1e-4, rel=0.05)  # the file's name says 1e-4
    with pytest.raises(FileFormatError, match="not a Goodrich packing file"):
        foreign = tmp_path / "foreign.nc"
        with h5py.File(foreign, "w") as f:
            f["pos"] = np.zeros((1, 6))
        load_goodrich(foreign, 0)
    skewed = tmp_path / "skewed.nc"
    with (
        h5py.File(goodrich_dir / "2d_polyuniform_N64_Lp-4.0.nc") as src,
        h5py.File(skewed, "w") as f,
    ):
        for key in ("pos", "rad", "Energy", "Stress"):
            f[key] = src[key][()]
        box = src["box"][()].copy()
        box[:, 1] = 0.3  # an off-diagonal term: a sheared box
        f["box"] = box
    with pytest.raises(FileFormatError, match="non-cubic box"):
        load_goodrich(skewed, 0)
