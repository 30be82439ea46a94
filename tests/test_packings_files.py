"""Bad input to the packings stage's readers and packing checks: corrupt or fake series
files and coincident particles are refused with one line naming what is wrong."""

from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest

from jamming.io import FileFormatError, hdf5_atomic, provenance
from jamming.packings.contacts import count_contacts, find_contacts, validate_packing
from jamming.packings.ladder import LadderSettings, run_ladder
from jamming.packings.series import KIND, load_series, step_name


@pytest.fixture(scope="module")
def series_file(tmp_path_factory):
    settings = LadderSettings.from_config(
        d=2, N=32, seed=0, P_start=1e-2, P_max=1e-2, P_min=5e-3, n_per_decade=5
    )
    out = tmp_path_factory.mktemp("files") / "seed0.h5"
    run_ladder(settings, out, log=lambda _: None)
    return out


def _copy(series_file, tmp_path):
    path = tmp_path / "copy.h5"
    shutil.copy(series_file, path)
    return path


@pytest.mark.parametrize("field", ["positions", "positions_lo", "diameters"])
def test_a_non_finite_array_is_refused_naming_file_step_and_field(series_file, tmp_path, field):
    path = _copy(series_file, tmp_path)
    k = min(load_series(path).ks)
    with h5py.File(path, "r+") as f:
        data = f["steps"][step_name(k)][field]
        values = data[()]
        values.flat[3] = np.nan if field != "diameters" else np.inf
        data[...] = values
    series = load_series(path)
    readers = [series.step, series.packing_extended]
    if field != "positions_lo":
        readers.append(series.packing)
    for read in readers:
        with pytest.raises(FileFormatError, match=rf"copy\.h5: {field} of ladder step k={k}"):
            read(k)
    # the other steps still read
    other = max(series.ks)
    assert np.isfinite(series.packing(other)[0]).all()


def test_a_non_finite_box_length_is_refused(series_file, tmp_path):
    path = _copy(series_file, tmp_path)
    k = max(load_series(path).ks)
    with h5py.File(path, "r+") as f:
        f["steps"][step_name(k)].attrs["box_length"] = np.nan
    with pytest.raises(FileFormatError, match=rf"box_length of ladder step k={k}"):
        load_series(path).packing(k)


def _fake(path, with_table=True, with_steps=False, drop=None):
    with hdf5_atomic(path, KIND, provenance(None, 0)) as f:
        if with_table:
            f.create_dataset("table", data=np.zeros(1, dtype=[("k", np.int64), ("P", float)]))
        if with_steps:
            g = f.create_group("steps").create_group(step_name(0))
            for name in ("positions", "positions_lo", "diameters"):
                if name != drop:
                    g.create_dataset(name, data=np.zeros((4, 2) if name != "diameters" else 4))
            g.attrs["box_length"] = 5.0
    return path


def test_a_fake_file_without_a_table_is_a_file_format_error(tmp_path):
    path = _fake(tmp_path / "fake.h5", with_table=False)
    with pytest.raises(FileFormatError, match=r"fake\.h5: reading the step table: missing"):
        load_series(path)


def test_a_fake_file_without_steps_or_datasets_is_a_file_format_error(tmp_path):
    path = _fake(tmp_path / "nosteps.h5")
    series = load_series(path)
    with pytest.raises(FileFormatError, match=r"nosteps\.h5: reading ladder step k=0"):
        series.packing(0)
    path = _fake(tmp_path / "nopos.h5", with_steps=True, drop="positions")
    with pytest.raises(FileFormatError, match=r"nopos\.h5: reading ladder step k=0: missing"):
        load_series(path).packing(0)
    with pytest.raises(FileFormatError, match=r"nopos\.h5"):
        load_series(path).step(0)


def test_a_step_the_file_does_not_hold_is_still_a_key_error(series_file):
    series = load_series(series_file)
    with pytest.raises(KeyError, match="no ladder step k=99"):
        series.packing(99)


def _packing():
    rng = np.random.default_rng(3)
    positions = rng.uniform(0.0, 6.0, size=(20, 3))
    return positions, np.ones(20), 6.0


@pytest.mark.parametrize("shift", [0.0, 6.0, -6.0])
def test_coincident_particles_are_refused_before_any_work(shift):
    positions, diameters, box = _packing()
    positions[11] = positions[4] + np.array([shift, 0.0, 0.0])  # the same point, or its image
    with pytest.raises(ValueError, match=r"particles 4 and 11 coincide \(distance 0") as info:
        validate_packing(positions, diameters, box)
    assert "\n" not in str(info.value)
    for work in (find_contacts, count_contacts):
        with pytest.raises(ValueError, match="coincide"):
            work(positions, diameters, box)


def test_nearly_coincident_particles_pass():
    positions, diameters, box = _packing()
    positions[11] = positions[4] + 1e-12
    validate_packing(positions, diameters, box)
    contacts = find_contacts(positions, diameters, box)
    assert (4, 11) in {tuple(p) for p in contacts.pairs.tolist()}
