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


# ------------------------------------------------------------------ complete files only


def _csv(tmp_path, n=6, name="t.csv"):
    frame = pd.DataFrame({"k": np.arange(n), "P": np.logspace(-4, -2, n), "note": ["a"] * n})
    return write_csv(tmp_path / name, frame, "forcevolume_series", provenance("h", seed=1)), frame


def test_a_csv_records_its_row_count_and_a_cut_one_is_refused(tmp_path):
    path, frame = _csv(tmp_path)
    text = path.read_text()
    assert "# rows: 6\n" in text and text.endswith("\n")
    back, record = read_csv(path, "forcevolume_series")
    assert len(back) == 6 and "rows" not in record
    # cut inside a line: the last line is incomplete
    path.write_text(text[:-3])
    with pytest.raises(FileFormatError, match=r"t\.csv: truncated \(its last line is cut off\)"):
        read_csv(path, "forcevolume_series")
    # cut at a line end: fewer rows than the header says
    path.write_text(text[: text.rindex("\n", 0, len(text) - 1) + 1])
    with pytest.raises(FileFormatError, match="holds 5 data rows, but its header says 6"):
        read_csv(path, "forcevolume_series")
    # a row added by hand
    path.write_text(text + "6,0.5,a\n")
    with pytest.raises(FileFormatError, match="holds 7 data rows, but its header says 6"):
        read_csv(path, "forcevolume_series")
    # cut in the header: no row count
    path.write_text(text[: text.index("# rows")])
    with pytest.raises(FileFormatError, match="no '# rows: N' header line"):
        read_csv(path, "forcevolume_series")


def test_an_empty_table_keeps_its_columns(tmp_path):
    frame = pd.DataFrame({"k": pd.Series(dtype=int), "P": pd.Series(dtype=float)})
    path = write_csv(tmp_path / "e.csv", frame, "forcevolume_series", provenance("h"))
    back, _ = read_csv(path, "forcevolume_series")
    assert back.empty and list(back.columns) == ["k", "P"]


def test_numeric_columns_refuse_garbage_by_column_and_row(tmp_path):
    path, _ = _csv(tmp_path)
    text = path.read_text().replace("\n2,", "\nbroken,")
    path.write_text(text)
    with pytest.raises(FileFormatError, match=r"column 'k' holds 'broken' in data row 3"):
        read_csv(path, "forcevolume_series", numeric=["k", "P"])
    back, _ = read_csv(path, "forcevolume_series")  # without the check, the text is kept
    assert back["k"].iloc[2] == "broken"


def test_a_hash_sign_inside_a_value_is_data(tmp_path):
    frame = pd.DataFrame({"k": [1], "note": ["see #3"]})
    path = write_csv(tmp_path / "h.csv", frame, "forcevolume_series", provenance("h"))
    assert read_csv(path, "forcevolume_series")[0]["note"].tolist() == ["see #3"]


def test_a_cut_hdf5_or_json_file_is_refused_with_one_line(tmp_path):
    path = tmp_path / "x.h5"
    with hdf5_atomic(path, "packings_series", provenance("h")) as f:
        f["a"] = np.arange(100000.0)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(FileFormatError) as info:
        open_hdf5(path, "packings_series")
    assert "x.h5: not a readable HDF5 file" in str(info.value) and "\n" not in str(info.value)
    doc = write_json(tmp_path / "f.json", {"A": 1.0, "B": [1, 2, 3]}, "angoricity_fit", {})
    text = doc.read_text()
    for cut in (text[: len(text) // 2], text[:1], ""):
        doc.write_text(cut)
        with pytest.raises(FileFormatError, match=r"f\.json: not valid JSON"):
            read_json(doc, "angoricity_fit")
    doc.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(FileFormatError, match="not valid JSON"):
        read_json(doc, "angoricity_fit")
    doc.write_text("[1, 2]")
    with pytest.raises(FileFormatError, match="holds jamming_kind='list'"):
        read_json(doc, "angoricity_fit")


# ------------------------------------------------------------------ the workflow layout


def test_a_file_at_the_path_of_another_system_is_refused(tmp_path):
    from jamming.io import LayoutError
    from jamming.io.layout import path_system

    assert path_system("results/rigidity/d3/N256/seed2.h5") == {"d": 3, "N": 256, "seed": 2}
    assert path_system("results/angoricity/d2/N128_fit.json") == {"d": 2, "N": 128}
    assert path_system("results/angoricity/d2/N128.csv") == {"d": 2, "N": 128}
    assert path_system("results/tables/summary.csv") == {}
    assert path_system("tmp/series0.csv") == {}
    assert path_system("results/packings/d2/N16/seed1.h5.partial/k+0001.h5") == {}
    good = tmp_path / "results/packings/d2/N16/seed1.h5"
    with hdf5_atomic(good, "packings_series", provenance("h")) as f:
        f.attrs.update({"d": 2, "N": 16, "seed": 1})
    open_hdf5(good, "packings_series").close()
    moved = tmp_path / "results/packings/d3/N16/seed1.h5"
    moved.parent.mkdir(parents=True)
    moved.write_bytes(good.read_bytes())
    with pytest.raises(LayoutError, match=r"d3/N16/seed1\.h5: the file records d=2, but the"):
        open_hdf5(moved, "packings_series")
    csv = write_csv(
        tmp_path / "results/forcevolume/d2/N16/seed0.csv",
        pd.DataFrame({"k": [1]}),
        "forcevolume_series",
        {"d": "2", "N": "16", "seed": "1"},
    )
    with pytest.raises(LayoutError, match="records seed=1, but the workflow keeps it at the path"):
        read_csv(csv, "forcevolume_series")
    doc = write_json(tmp_path / "d2/N64_fit.json", {"d": 2, "N": 128}, "angoricity_fit", {})
    with pytest.raises(LayoutError, match="records N=128"):
        read_json(doc, "angoricity_fit")


# ------------------------------------------------------------------ leftovers of a kill

_WRITER = """
import sys, time
from jamming.io import atomic_path
with atomic_path(sys.argv[1], suffix=".h5") as tmp:
    tmp.write_bytes(b"half")
    print("writing", flush=True)
    time.sleep(60)
"""


def test_a_temporary_left_by_a_killed_write_is_removed_by_the_next_write(tmp_path):
    import subprocess
    import sys

    from jamming.io import stale_temporaries

    out = tmp_path / "seed0.h5"
    writer = subprocess.Popen(
        [sys.executable, "-c", _WRITER, str(out)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert writer.stdout.readline().strip() == "writing"
    finally:
        writer.kill()  # SIGKILL: no clean-up runs
        writer.wait(30)
    left = stale_temporaries(out)
    assert len(left) == 1 and left[0].name.startswith(".seed0.h5.") and not out.exists()
    sibling = tmp_path / ".seed0.h5x.abcd1234.h5"  # another output's temporary
    sibling.write_bytes(b"not ours")
    with hdf5_atomic(out, "packings_series", provenance("h")) as f:
        f["a"] = 1
    assert not left[0].exists() and out.exists() and sibling.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".seed0.h5x.abcd1234.h5", "seed0.h5"]


def test_check_writable_finds_an_unwritable_output_before_the_work(tmp_path, monkeypatch):
    from jamming.io import OutputError, check_writable

    check_writable(tmp_path / "new" / "deeper" / "out.csv")
    assert (tmp_path / "new" / "deeper").is_dir() and not any((tmp_path / "new/deeper").iterdir())
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        check_writable(blocker / "out.csv", what="--out")
    with pytest.raises(OutputError, match="is a folder, expected a file path"):
        check_writable(tmp_path)
    import tempfile

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    with pytest.raises(OutputError, match=r"--out .*cannot write in .*Permission denied"):
        check_writable(tmp_path / "out.csv", what="--out")


def test_require_finite_names_the_file_and_what(tmp_path):
    from jamming.io import require_finite

    x = np.zeros((4, 2))
    assert require_finite(x, "s.h5", "positions").shape == (4, 2)
    x[2, 1] = np.nan
    with pytest.raises(FileFormatError, match=r"s\.h5: positions of step k=3 hold 1 NaN"):
        require_finite(x, "s.h5", "positions of step k=3")
