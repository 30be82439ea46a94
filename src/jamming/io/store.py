"""One resumable step store for every stage that loops over the steps of a ladder series.

A long job must not lose its finished work: each finished step is saved at once, as
one atomic HDF5 file in ``<out>.partial/``, and a rerun of the same job picks the saved
steps up again. The same rules hold for every stage (packings, rigidity, forcevolume):

- the folder records the settings its steps depend on (``settings.json``, canonical
  JSON, written once when the folder is created);
- a rerun with the same settings resumes: :meth:`StepStore.load` returns every saved
  step, bitwise as it was computed;
- a rerun with other settings is refused (:class:`SettingsMismatch`) with the keys that
  differ, before any work starts; ``resume=False`` (``--no-resume``) clears the folder
  and starts afresh. Nothing is ever discarded silently;
- one writer at a time: a second job on the same output is refused
  (:class:`StoreLocked`) while the first one holds the folder's lock;
- hidden temporary files of a killed write (``.NAME.XXXXXXXX.h5`` beside the output or
  inside the folder) are removed when the store is opened, since only the lock holder
  can have written them.

A step is a flat mapping: arrays become datasets, numbers, booleans and strings become
attributes, ``None`` and JSON-able lists or dicts are recorded as such. This module
knows nothing about what a step holds.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from jamming.io.files import (
    FileFormatError,
    canonical_json,
    hdf5_atomic,
    open_hdf5,
    remove_stale_temporaries,
)

SETTINGS_FILE = "settings.json"
LOCK_FILE = ".lock"


class SettingsMismatch(FileFormatError):
    """A checkpoint folder holds steps computed with other settings."""


class StoreLocked(FileFormatError):
    """Another job is writing the same output (it holds the checkpoint folder's lock)."""


def partial_dir(out: str | os.PathLike) -> Path:
    """The checkpoint folder of output ``out``: ``<out>.partial/``."""
    out = Path(out)
    return out.with_name(out.name + ".partial")


def step_file_name(k: int) -> str:
    return f"k{int(k):+05d}.h5"


def _differences(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    keys = sorted(set(old) | set(new))
    return [
        f"{key}: saved {old.get(key)!r}, now {new.get(key)!r}"
        for key in keys
        if old.get(key) != new.get(key)
    ]


class StepStore:
    """The checkpoint of one output: use as a context manager around the stage's loop.

    ``kind`` names the stage's file kind (step files are tagged ``<kind>_step``),
    ``settings`` is everything the saved steps depend on (JSON-able), ``record`` the
    provenance written into every step file.
    """

    def __init__(
        self,
        out: str | os.PathLike,
        kind: str,
        settings: Mapping[str, Any],
        record: Mapping[str, str],
        resume: bool = True,
    ):
        self.out = Path(out)
        self.folder = partial_dir(out)
        self.kind = f"{kind}_step"
        self.settings = json.loads(canonical_json(dict(settings)))
        self.record = dict(record)
        self.resume = resume
        self._lock_fd: int | None = None

    # -- lifetime -----------------------------------------------------------------------
    def __enter__(self) -> StepStore:
        self.folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.folder / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise StoreLocked(
                f"{self.out}: another job (pid {holder}) is writing this output and holds"
                f" {self.folder / LOCK_FILE}; wait for it or stop it first"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        self._lock_fd = fd
        try:
            remove_stale_temporaries(self.out)
            for path in self.folder.glob(".*"):
                if path.name != LOCK_FILE and path.is_file():
                    path.unlink(missing_ok=True)
            if not self.resume:
                self._clear()
            self._check_settings()
        except BaseException:
            self._release()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self._release()

    def _release(self) -> None:
        if self._lock_fd is not None:
            with contextlib.suppress(OSError):
                fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            os.close(self._lock_fd)
            self._lock_fd = None

    def _clear(self) -> None:
        for path in self.folder.iterdir():
            if path.name != LOCK_FILE:
                path.unlink() if path.is_file() else shutil.rmtree(path)

    def _check_settings(self) -> None:
        path = self.folder / SETTINGS_FILE
        if not path.exists():
            if any(self.folder.glob("k*.h5")):
                raise SettingsMismatch(
                    f"{self.folder}: saved steps without {SETTINGS_FILE}; remove the folder"
                    " (or rerun with --no-resume) to start afresh"
                )
            tmp = path.with_name(f".{SETTINGS_FILE}.tmp")
            tmp.write_text(json.dumps(self.settings, indent=1, sort_keys=True) + "\n")
            os.replace(tmp, path)
            return
        try:
            saved = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise SettingsMismatch(
                f"{path}: unreadable ({exc}); remove {self.folder} to start afresh"
            ) from None
        if saved != self.settings:
            raise SettingsMismatch(
                f"{self.folder}: the saved steps were computed with other settings ("
                + "; ".join(_differences(saved, self.settings))
                + f"). Remove {self.folder} (or rerun with --no-resume) to start afresh,"
                " or rerun with the settings of the saved steps to resume"
            )

    def discard(self) -> None:
        """Remove the folder once the stage's final output is written.

        The step files go first and ``settings.json`` last: a job killed while deleting
        (a walltime limit; Snakemake then removes the output too) leaves a folder that
        still names its settings, so the retry resumes from the steps that are left
        instead of refusing "saved steps without settings.json".
        """
        if not self.folder.exists():
            return
        for path in sorted(self.folder.glob("k*.h5"), reverse=True):
            path.unlink(missing_ok=True)
        for path in self.folder.iterdir():
            if path.name not in (SETTINGS_FILE, LOCK_FILE):
                path.unlink() if path.is_file() else shutil.rmtree(path, ignore_errors=True)
        (self.folder / SETTINGS_FILE).unlink(missing_ok=True)
        shutil.rmtree(self.folder, ignore_errors=True)

    # -- steps --------------------------------------------------------------------------
    def save(self, k: int, step: Mapping[str, Any]) -> None:
        """Save step ``k`` atomically (a rerun sees it complete or not at all)."""
        with hdf5_atomic(self.folder / step_file_name(k), self.kind, self.record) as f:
            f.attrs["__k__"] = int(k)
            write_fields(f, step)

    def load(self) -> dict[int, dict[str, Any]]:
        """Every saved step, by k."""
        steps = {}
        for path in sorted(self.folder.glob("k*.h5")):
            with open_hdf5(path, self.kind) as f:
                steps[int(f.attrs["__k__"])] = read_fields(f)
        return steps


# -- flat mappings <-> one HDF5 group ---------------------------------------------------


def write_fields(group, fields: Mapping[str, Any]) -> None:
    """Arrays as datasets (compressed when large), scalars and strings as attributes."""
    none, as_json = [], []
    for name, value in fields.items():
        if value is None:
            none.append(name)
        elif isinstance(value, np.ndarray):
            big = value.size >= 256 and value.dtype.kind in "fiub"
            opts = (
                {"chunks": True, "compression": "gzip", "compression_opts": 4, "shuffle": True}
                if big
                else {}
            )
            group.create_dataset(name, data=value, **opts)
        elif isinstance(value, (bool, int, float, str, np.generic)):
            group.attrs[name] = value
        else:
            group.attrs[name] = canonical_json(value)
            as_json.append(name)
    group.attrs["__none__"] = canonical_json(none)
    group.attrs["__json__"] = canonical_json(as_json)


def read_fields(group) -> dict[str, Any]:
    """The mapping :func:`write_fields` stored (numpy scalars become Python scalars)."""
    none = json.loads(group.attrs.get("__none__", "[]"))
    as_json = set(json.loads(group.attrs.get("__json__", "[]")))
    out: dict[str, Any] = {}
    for name, value in group.attrs.items():
        if name in ("__none__", "__json__", "__k__", "jamming_kind") or name.startswith(
            "provenance_"
        ):
            continue
        if isinstance(value, bytes):
            value = value.decode()
        elif isinstance(value, np.generic):
            value = value.item()
        out[name] = json.loads(value) if name in as_json else value
    for name in group:
        out[name] = group[name][()]
    for name in none:
        out[name] = None
    return out
