"""Bad input at the command line: one line on stderr, exit status 2, before any work.

Issue 17: memory estimated and refused before allocation (17.7); tracebacks for
OSError, KeyError, TypeError and LinAlgError (17.8); an unwritable output found before
the work (17.8); two `jamming packings` on one --out (17.11).
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from jamming.cli import main

JAMMING = Path(sys.executable).parent / "jamming"
TEST_DATA = Path(__file__).resolve().parent / "data"
# The memory tests pin the limit, so that a machine with more memory than the jobs they
# start would need still refuses them (instead of trying).
LIMIT = {"JAMMING_MAX_MEMORY_MB": "16000"}


def run(*args, env=None, timeout=120):
    full = {**os.environ, "JAMMING_TRACEBACK": "0", **(env or {})}
    return subprocess.run(
        [str(JAMMING), *map(str, args)], capture_output=True, text=True, timeout=timeout, env=full
    )


def one_line_error(result, command: str) -> str:
    """The stderr of a refused command: exactly one line, the project's error format."""
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"jamming {command}: error: ")
    assert "Traceback" not in result.stderr
    return lines[0]


def packings_file(path, positions, diameters, box, ks=(0,)):
    """A packings series file by its contract (docs/contracts.md), each step one packing."""
    from jamming.io import hdf5_atomic, provenance
    from jamming.packings.series import KIND, SCALAR_FIELDS, step_name

    n, d = positions.shape
    table = np.zeros(len(ks), dtype=list(SCALAR_FIELDS))
    with hdf5_atomic(path, KIND, provenance(None, 0)) as f:
        f.attrs.update({"d": d, "N": n, "seed": 0, "settings": "{}"})
        steps = f.create_group("steps")
        for row, k in enumerate(ks):
            g = steps.create_group(step_name(k))
            g["positions"] = positions
            g["positions_lo"] = np.zeros_like(positions)
            g["diameters"] = diameters
            g.attrs["box_length"] = box
            table[row]["k"], table[row]["P"], table[row]["box_length"] = k, 1e-3 * (row + 1), box
        f["table"] = table
    return path


def reference_packing():
    step = np.load(TEST_DATA / "ladder_d2_N128_seed2_k-51.npz")
    return step["positions"].copy(), step["diameters"].copy(), float(step["box_length"])


# ------------------------------------------------------------------ memory (17.7)


def test_a_huge_packing_is_refused_with_its_memory_before_allocating(tmp_path):
    """`jamming packings --N 100000000` grew to 5.6 GB before failing."""
    out = tmp_path / "s.h5"
    start = time.monotonic()
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    result = run("packings", "--d", 3, "--N", 100_000_000, "--seed", 0, "--out", out, env=LIMIT)
    line = one_line_error(result, "packings")
    from jamming.memory import format_mb, memory_need_mb

    need = format_mb(memory_need_mb("packings", 3, 100_000_000))
    assert f"d=3, N=100000000 needs at least {need} of memory, more than the 15.6 GB" in line
    assert time.monotonic() - start < 60
    assert resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss < max(before, 1_000_000)  # < 1 GB
    assert not out.exists() and not Path(f"{out}.partial").exists()


def test_the_memory_limit_can_be_set_and_is_checked(tmp_path):
    out = tmp_path / "s.h5"
    result = run(
        "packings", "--d", 2, "--N", 64, "--seed", 0, "--out", out,
        env={"JAMMING_MAX_MEMORY_MB": "100"},
    )  # fmt: skip
    line = one_line_error(result, "packings")
    assert "more than the 100 MB available (JAMMING_MAX_MEMORY_MB=100)" in line
    bad = run(
        "packings", "--d", 2, "--N", 64, "--seed", 0, "--out", out,
        env={"JAMMING_MAX_MEMORY_MB": "lots"},
    )  # fmt: skip
    assert "JAMMING_MAX_MEMORY_MB='lots': expected a positive number of MB" in one_line_error(
        bad, "packings"
    )


def test_a_huge_number_of_clusters_is_refused_before_sampling(tmp_path, capsys, monkeypatch):
    """`n_clusters 1e9` tried 7.45 GiB."""
    monkeypatch.setenv("JAMMING_MAX_MEMORY_MB", LIMIT["JAMMING_MAX_MEMORY_MB"])
    positions, diameters, box = reference_packing()
    packings = packings_file(tmp_path / "p.h5", positions, diameters, box, ks=range(-40, 0))
    out = tmp_path / "lp.h5"
    args = ["localpressure", "--input", str(packings), "--output", str(out)]
    assert main([*args, "--n-clusters", "1000000000", "--m", "20"]) == 2
    err = capsys.readouterr().err
    assert "--n-clusters 1000000000 on 40 ladder steps" in err and "596 GB of memory" in err
    assert not out.exists()


# ------------------------------------------------------------------ one-line errors (17.8)


def test_a_fake_file_of_the_right_kind_gives_one_line(tmp_path):
    """An HDF5 file tagged packings_series but holding nothing: one line naming the file and
    what is missing (once a KeyError traceback)."""
    import h5py

    fake = tmp_path / "fake.h5"
    with h5py.File(fake, "w") as f:
        f.attrs["jamming_kind"] = "packings_series"
    out = tmp_path / "r.h5"
    line = one_line_error(run("rigidity", fake, out), "rigidity")
    assert str(fake) in line and "'table' doesn't exist" in line
    assert "not a packings series" in line
    assert not out.exists()


def test_an_input_that_is_a_folder_gives_one_line(tmp_path):
    folder = tmp_path / "summary.csv"
    folder.mkdir()
    line = one_line_error(
        run("figure", "fig4_constants", "--summary", folder, "--out", tmp_path / "f"), "figure"
    )
    assert "summary.csv" in line


def test_os_type_and_linalg_errors_of_library_code_give_one_line(monkeypatch, capsys):
    import jamming.scaling

    for error, expected in (
        (PermissionError(13, "Permission denied", "/data/x.h5"), "Permission denied: '/data/x.h5'"),
        (OSError(28, "No space left on device"), "No space left on device"),
        (TypeError("loop of ufunc does not support argument 0"), "TypeError: loop of ufunc"),
        (np.linalg.LinAlgError("Singular matrix"), "LinAlgError: Singular matrix (a degenerate"),
        (KeyError("positions"), "KeyError: 'positions' (an input file lacks a field"),
    ):

        def broken(*args, error=error, **kwargs):
            raise error

        monkeypatch.setattr(jamming.scaling, "load_systems", broken)
        code = main(
            ["scaling", "--rigidity", "r.h5", "--forcevolume", "f.csv", "--out", "/tmp/s.csv"]
            + ["--fits-out", "/tmp/f.json", "--entropy-out", "/tmp/e.csv"]
        )
        err = capsys.readouterr().err.strip()
        assert code == 2 and "\n" not in err and expected in err, err


def test_coincident_particles_give_one_line(tmp_path):
    positions, diameters, box = reference_packing()
    positions[1] = positions[0]
    packings = packings_file(tmp_path / "p.h5", positions, diameters, box)
    out = tmp_path / "r.h5"
    result = run("rigidity", packings, out, timeout=300)
    # refused by the packing's validation, before any linear algebra
    assert result.returncode == 2 and "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("jamming rigidity: error: particles 0 and 1 coincide")
    assert "expected distinct positions" in lines[0]
    assert not out.exists()
    assert not out.exists()


def test_an_unwritable_output_is_found_before_the_work(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    start = time.monotonic()
    line = one_line_error(
        run("packings", "--d", 2, "--N", 64, "--seed", 0, "--out", blocker / "s.h5"), "packings"
    )
    assert f"output --out {blocker}/s.h5: {blocker} is a file, not a folder" in line
    assert time.monotonic() - start < 60  # refused at once, not after the ladder
    line = one_line_error(
        run(
            "scaling", "--rigidity", "r.h5", "--forcevolume", "f.csv",
            "--out", tmp_path / "s.csv", "--fits-out", tmp_path / "f.json",
            "--entropy-out", blocker / "e.csv",
        ),
        "scaling",
    )  # fmt: skip
    assert "output --entropy-out" in line
    assert not (tmp_path / "s.csv").exists()


# ------------------------------------------------------------------ one writer (17.11)


@pytest.mark.slow
def test_two_packings_jobs_on_one_output_the_second_is_refused(tmp_path):
    out = tmp_path / "seed0.h5"
    lock = Path(f"{out}.partial") / ".lock"
    env = {**os.environ, "JAMMING_TRACEBACK": "0"}
    args = [str(JAMMING), "packings", "--d", "2", "--N", "256", "--seed", "0", "--out", str(out)]
    first = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    try:
        deadline = time.monotonic() + 240
        while not (lock.exists() and lock.read_text().strip()) and time.monotonic() < deadline:
            assert first.poll() is None, first.stderr.read().decode()
            time.sleep(0.2)
        assert lock.read_text().strip() == str(first.pid)
        second = subprocess.run(args, capture_output=True, text=True, timeout=240, env=env)
        assert first.poll() is None  # the first still runs: the refusal was at once
        line = one_line_error(second, "packings")
        assert f"another job (pid {first.pid}) is writing this output" in line
    finally:
        first.kill()
        first.wait(30)
    assert not out.exists()
