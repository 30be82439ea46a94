"""What the scaling stage does with failed, missing, cut, corrupt and misplaced inputs.

Issue 17: a failed force-volume step is counted and named, never shrinks an error bar; a
series without any usable step is refused; an empty series is counted and the others
still give their constants; a cut, corrupt or misplaced file is refused with one line and
the outputs are left as they were.
"""

from __future__ import annotations

import dataclasses
import io as _io
import math

import numpy as np
import pandas as pd
import pytest

from jamming import scaling
from jamming.cli import main
from jamming.scaling import FitOptions
from jamming.testsystems import SCALING_MODEL, synthetic_system, write_synthetic_files


def options(**overrides) -> FitOptions:
    return FitOptions.from_config(**overrides)


def noisy(n_series=2, **kw):
    return synthetic_system(
        n_series=n_series,
        noise_dz=2.0,
        noise_lv=0.4,
        integer_dz=True,
        rng=np.random.default_rng(5),
        **kw,
    )


def edit_rows(path, change):
    """Rewrite the data rows of a jamming CSV by hand, keeping its header lines as they are."""
    lines = path.read_text().splitlines(keepends=True)
    header = [line for line in lines if line.startswith("#")]
    frame = pd.read_csv(_io.StringIO("".join(lines[len(header) :])))
    frame = change(frame)
    path.write_text("".join(header) + frame.to_csv(index=False, lineterminator="\n"))


def blank_force_volumes(frame):
    """What the forcevolume stage writes for a step that failed: no value, not converged."""
    for column in ("V_f", "log_V_f", "V_f_err", "log_V_f_err"):
        frame[column] = np.nan
    frame["converged"] = False
    return frame


def scaling_args(files, tmp_path):
    out = tmp_path / "out"
    return out, [
        "scaling",
        "--rigidity", *map(str, files.rigidity),
        "--forcevolume", *map(str, files.forcevolume),
        "--angoricity", *map(str, files.angoricity),
        "--estimator", "logistic", "--n-bootstrap", "20",
        "--out", str(out / "summary.csv"),
        "--fits-out", str(out / "fits.json"),
        "--entropy-out", str(out / "entropy.csv"),
    ]  # fmt: skip


@pytest.fixture
def two_series(tmp_path, monkeypatch):
    sd = noisy(n_series=2)
    files = write_synthetic_files(tmp_path, [sd])
    monkeypatch.setattr("jamming.rigidity.load_rigidity", files.load_rigidity)
    return sd, files


# ------------------------------------------------------------- failed force-volume steps


def test_a_series_whose_every_force_volume_failed_is_refused(two_series, tmp_path, capsys):
    """Blanked V_f columns of one series: today n_series 2, empty notes, gamma_err 5.8e-17."""
    _, files = two_series
    out, args = scaling_args(files, tmp_path)
    assert main(args) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    edit_rows(files.forcevolume[1], blank_force_volumes)
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("jamming scaling: error: ") and "\n" not in err
    assert "seed1.csv: none of its" in err and "force-volume steps is usable" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # outputs untouched


def test_failed_steps_are_counted_named_and_left_out(two_series):
    sd, files = two_series
    path = files.forcevolume[0]

    def fail_two(frame):
        frame.loc[[1, 3], ["V_f", "log_V_f"]] = np.nan
        frame.loc[[1, 3], "converged"] = False
        frame["note"] = frame["note"].astype(object)
        frame.loc[[1, 3], "note"] = "failed: budget"
        return frame

    edit_rows(path, fail_two)
    (system,) = scaling.load_systems(files.rigidity, files.forcevolume)
    assert len(system.fv_failed) == 2 and set(system.fv_failed["note"]) == {"failed: budget"}
    row, diag = scaling.fit_system(system, options(n_bootstrap=20))
    assert row["n_fv_failed"] == 2 and row["n_fv_series"] == 2
    assert "2 force-volume steps failed or did not converge" in row["notes"]
    assert "seed 0 k=" in row["notes"] and "(failed: budget)" in row["notes"]
    assert len(diag["force_volume_fit"]["failed_steps"]) == 2
    # the failed steps are simply not in the fit: the same as leaving the rows out
    kept = sd.forcevolume.drop(index=sd.forcevolume.index[sd.forcevolume.series == 0][[1, 3]])
    plain, _ = scaling.fit_system(
        dataclasses.replace(sd, forcevolume=kept, curve=None, angoricity_fit=None),
        options(n_bootstrap=20),
    )
    for key in ("gamma", "gamma_err", "C", "C_err", "B", "B_err"):
        assert row[key] == pytest.approx(plain[key], rel=1e-12), key


def test_a_series_without_force_volumes_never_shrinks_an_error_bar():
    """One of two series without force volumes: gamma and C errors are NaN (today ~1e-17),
    B and its error stay exactly those of the intact system."""
    sd = noisy(n_series=2)
    intact, _ = scaling.fit_system(sd, options(n_bootstrap=40))
    only0 = sd.forcevolume[sd.forcevolume.series == 0]
    row, diag = scaling.fit_system(
        dataclasses.replace(sd, forcevolume=only0, fv_empty=(1,)), options(n_bootstrap=40)
    )
    assert row["n_series"] == 2 and row["n_fv_series"] == 1
    assert math.isnan(row["gamma_err"]) and math.isnan(row["C_err"]) and math.isnan(row["h_f_err"])
    assert math.isfinite(row["gamma"])
    assert row["B"] == intact["B"] and row["B_err"] == intact["B_err"] > 0
    assert "1 series without any force-volume step" in row["notes"] and "seeds [1]" in row["notes"]
    assert "1 series with force volumes: no bootstrap errors for gamma" in row["notes"]


def test_force_volumes_are_resampled_over_their_own_series():
    """Three series, one without force volumes: the gamma error is a bootstrap over the two
    series that have them, about as large as with those two alone (not smaller)."""
    sd = noisy(n_series=3)
    two = sd.forcevolume[sd.forcevolume.series < 2]
    row, _ = scaling.fit_system(
        dataclasses.replace(sd, forcevolume=two, fv_empty=(2,)), options(n_bootstrap=400)
    )
    alone = dataclasses.replace(sd, ladder=sd.ladder[sd.ladder.series < 2], forcevolume=two)
    ref, _ = scaling.fit_system(alone, options(n_bootstrap=400, seed=9))
    assert row["n_fv_series"] == 2
    assert row["gamma_err"] == pytest.approx(ref["gamma_err"], rel=0.2)
    assert row["gamma"] == ref["gamma"]


def test_a_resample_whose_force_volume_fit_fails_keeps_its_B():
    """Series 1 has force volumes at one Delta Z only: a resample of it alone cannot fit
    V_f, but its B is kept, so B_err equals that of a system whose every resample fits."""
    sd = noisy(n_series=3)
    fv = sd.forcevolume
    broken = fv[(fv.series != 1) | (fv.delta_z == fv[fv.series == 1].delta_z.max())]
    row, diag = scaling.fit_system(
        dataclasses.replace(sd, forcevolume=broken), options(n_bootstrap=200)
    )
    intact, _ = scaling.fit_system(sd, options(n_bootstrap=200))
    assert diag["bootstrap_failures"]["gamma"] > 0 and diag["bootstrap_failures"]["B"] == 0
    assert row["B_err"] == intact["B_err"]
    assert "bootstrap resamples could not be fitted" in row["notes"]


# ------------------------------------------------------------- empty series (issue 17.10)


def test_an_empty_force_volume_series_is_counted_and_the_others_fit(two_series, tmp_path, capsys):
    """A ladder that ends above the force-volume range: a CSV with its header and no rows.
    Today: TypeError in entropy_curves, and the scene stops."""
    sd, files = two_series
    edit_rows(files.forcevolume[1], lambda frame: frame.iloc[:0])
    # the row count of the header no longer matches: rewrite it through the writer
    from jamming.forcevolume import load_forcevolume, write_forcevolume

    with pytest.raises(ValueError, match="holds 0 data rows, but its header says"):
        load_forcevolume(files.forcevolume[1])
    full = load_forcevolume(files.forcevolume[0])
    write_forcevolume(
        files.forcevolume[1], full.table.iloc[:0], {"d": 2, "N": 128, "seed": 1}, None, {}
    )
    out, args = scaling_args(files, tmp_path)
    assert main(args) == 0, capsys.readouterr().err
    table = scaling.load_summary(out / "summary.csv").table
    assert table.loc[0, "n_series"] == 2 and table.loc[0, "n_fv_series"] == 1
    assert "seeds [1]" in table.loc[0, "notes"]
    assert table.loc[0, "gamma"] == pytest.approx(SCALING_MODEL.gamma, rel=0.3)
    assert math.isfinite(table.loc[0, "B"]) and math.isfinite(table.loc[0, "B_err"])
    assert not scaling.load_entropy_curves(out / "entropy.csv").table.empty


# ------------------------------------------------------------- cut, corrupt, misplaced files


def test_a_cut_force_volume_file_is_refused_and_nothing_is_written(two_series, tmp_path, capsys):
    """Half a force-volume CSV moved gamma from 0.377 +- 0.012 to 0.385 +- 0.005, exit 0."""
    _, files = two_series
    out, args = scaling_args(files, tmp_path)
    assert main(args) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    text = files.forcevolume[0].read_text()
    for cut in (text[: len(text) // 2], text[: text.rindex("\n", 0, len(text) // 2) + 1]):
        files.forcevolume[0].write_text(cut)
        capsys.readouterr()
        assert main(args) == 2
        err = capsys.readouterr().err
        assert "seed0.csv" in err and ("truncated" in err or "data rows, but its header" in err)
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_garbage_under_a_valid_header_is_refused_with_one_line(two_series, tmp_path, capsys):
    """Today a TypeError traceback."""
    _, files = two_series

    def garbage(frame):
        frame["P"] = "garbage"
        return frame

    edit_rows(files.forcevolume[0], garbage)
    _, args = scaling_args(files, tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "seed0.csv" in err and "column 'P' holds 'garbage'" in err


def test_a_file_at_another_systems_path_is_refused(two_series, tmp_path, capsys):
    """A d = 3 series copied under a d = 2 path was mixed in (B 1.76 -> 4.26)."""
    sd, files = two_series
    other = synthetic_system(d=3, N=128, n_series=1)
    moved = write_synthetic_files(tmp_path / "other", [other])
    # the d = 3 series of seed 0 put where the workflow keeps the d = 2 one
    files.forcevolume[0].write_text(moved.forcevolume[0].read_text())
    _, args = scaling_args(files, tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert (
        "d2/N128/seed0.csv: the file records d=3, but the workflow keeps it at the path of d=2"
        in err
    )


def test_temporaries_of_a_killed_scaling_run_are_removed_by_the_next(two_series, tmp_path):
    """A kill during an atomic write leaves `.NAME.XXXXXXXX.ext`; reruns never removed it."""
    _, files = two_series
    out, args = scaling_args(files, tmp_path)
    out.mkdir()
    left = [out / ".summary.csv.k2j4h6g8.csv", out / ".fits.json.ab_cd123.json"]
    for path in left:
        path.write_text("half written")
    assert main(args) == 0
    assert not any(p.exists() for p in left)
    assert sorted(p.name for p in out.iterdir()) == ["entropy.csv", "fits.json", "summary.csv"]
