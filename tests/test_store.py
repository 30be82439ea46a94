"""The one step store (jamming.io.store): round trip, resume, mismatch, lock, leftovers."""

import multiprocessing
import os

import numpy as np
import pytest

from jamming.io import SettingsMismatch, StepStore, StoreLocked, partial_dir, provenance

RECORD = provenance("test", 0)


def _step(k):
    rng = np.random.default_rng(k + 10)
    return {
        "positions": rng.random((300, 3)),
        "contacts": rng.integers(0, 9, size=(5, 2)),
        "P": float(rng.random()),
        "delta_z": 3 + k,
        "converged": True,
        "note": "a note",
        "sss": None,
        "signature": {"a": [1, 2]},
    }


def _same(a, b):
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], np.ndarray):
            assert a[key].dtype == b[key].dtype and np.array_equal(a[key], b[key])
        else:
            assert a[key] == b[key] and type(a[key]) is type(b[key]), key


def test_round_trip_is_bitwise_and_typed(tmp_path):
    out = tmp_path / "series.h5"
    with StepStore(out, "demo", {"x": 1}, RECORD) as store:
        for k in (-2, 0, 3):
            store.save(k, _step(k))
    with StepStore(out, "demo", {"x": 1}, RECORD) as store:
        steps = store.load()
    assert sorted(steps) == [-2, 0, 3]
    for k, step in steps.items():
        _same(step, _step(k))


def test_other_settings_are_refused_by_key_and_no_resume_starts_afresh(tmp_path):
    out = tmp_path / "series.h5"
    with StepStore(out, "demo", {"x": 1, "y": "a"}, RECORD) as store:
        store.save(0, _step(0))
    with pytest.raises(SettingsMismatch, match=r"x: saved 1, now 2.*--no-resume"):
        StepStore(out, "demo", {"x": 2, "y": "a"}, RECORD).__enter__()
    assert (partial_dir(out) / "k+0000.h5").exists()  # nothing was thrown away
    with StepStore(out, "demo", {"x": 2, "y": "a"}, RECORD, resume=False) as store:
        assert store.load() == {}


def _hold(out, ready, release):
    with StepStore(out, "demo", {}, RECORD):
        ready.set()
        release.wait(30)


def test_second_writer_is_refused_while_the_first_holds_the_lock(tmp_path):
    out = tmp_path / "series.h5"
    ctx = multiprocessing.get_context("fork")
    ready, release = ctx.Event(), ctx.Event()
    holder = ctx.Process(target=_hold, args=(out, ready, release))
    holder.start()
    try:
        assert ready.wait(30)
        with pytest.raises(StoreLocked, match=str(holder.pid)):
            StepStore(out, "demo", {}, RECORD).__enter__()
    finally:
        release.set()
        holder.join(30)
    with StepStore(out, "demo", {}, RECORD):  # free again once the holder is gone
        pass


def test_leftover_temporaries_of_a_killed_write_are_removed(tmp_path):
    out = tmp_path / "series.h5"
    stale_out = tmp_path / ".series.h5.abcd1234.h5"
    stale_out.write_bytes(b"half")
    other = tmp_path / ".other.h5.abcd1234.h5"
    other.write_bytes(b"not ours")
    folder = partial_dir(out)
    folder.mkdir()
    stale_step = folder / ".k+0001.h5.xyz.h5"
    stale_step.write_bytes(b"half")
    with StepStore(out, "demo", {}, RECORD):
        pass
    assert not stale_out.exists() and not stale_step.exists() and other.exists()


def test_discard_removes_the_folder(tmp_path):
    out = tmp_path / "series.h5"
    with StepStore(out, "demo", {}, RECORD) as store:
        store.save(1, {"a": 1.0})
        store.discard()
    assert not partial_dir(out).exists()
    assert not os.path.exists(out)


def test_a_job_killed_while_discarding_leaves_a_folder_the_rerun_resumes(tmp_path, monkeypatch):
    """A walltime kill while the finished folder is deleted (seen on SLURM; Snakemake then
    removes the output): the rerun resumes from the steps left, instead of refusing
    "saved steps without settings.json"."""
    import pathlib

    out = tmp_path / "series.h5"
    with StepStore(out, "demo", {"n": 1}, RECORD) as store:
        for k in range(4):
            store.save(k, {"a": float(k)})
    unlink, calls = pathlib.Path.unlink, []

    def killed(self, missing_ok=False):
        calls.append(self.name)
        if len(calls) == 3:  # the job dies during the deletion
            raise KeyboardInterrupt
        unlink(self, missing_ok=missing_ok)

    with StepStore(out, "demo", {"n": 1}, RECORD) as store:
        monkeypatch.setattr(pathlib.Path, "unlink", killed)
        with pytest.raises(KeyboardInterrupt):
            store.discard()
        monkeypatch.setattr(pathlib.Path, "unlink", unlink)
    assert (partial_dir(out) / "settings.json").exists()
    with StepStore(out, "demo", {"n": 1}, RECORD) as store:
        left = store.load()
    assert sorted(left) == [0, 1] and left[1]["a"] == 1.0
