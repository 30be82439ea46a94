"""Checks on paths and values that a command makes before its work, naming the file.

- :func:`check_writable`: an output can be written where it is asked for (its folder can
  be made and takes a new file), so that a job does not compute for hours and then fail
  to save;
- :func:`require_finite`: an array read from a file holds only finite numbers, with a
  message naming the file and what in it (e.g. the ladder step) is broken.

This module must not contain science, nor write anything but a probe file it removes.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np

from jamming.io.files import FileFormatError

__all__ = ["OutputError", "check_writable", "require_finite"]


class OutputError(ValueError):
    """An output path cannot be written (its folder is missing and cannot be made, or is
    read-only, or the path is a folder)."""


def _reason(exc: OSError) -> str:
    return exc.strerror or exc.__class__.__name__


def check_writable(path: str | os.PathLike, directory: bool = False, what: str = "") -> None:
    """Raise :class:`OutputError` unless a file (``directory``: files inside a folder) can be
    written at ``path``.

    Makes the missing parent folders (a job's writer would make them anyway) and creates
    and removes one hidden probe file, which also catches a read-only file system and
    missing rights for every user, root included.
    """
    path = Path(path)
    label = f"{what} {path}" if what else str(path)
    folder = path if directory else path.parent
    if not directory and path.is_dir():
        raise OutputError(f"output {label}: is a folder, expected a file path")
    if directory and path.exists() and not path.is_dir():
        raise OutputError(f"output {label}: is a file, expected a folder")
    for above in (folder, *folder.parents):
        if above.exists():
            if not above.is_dir():
                raise OutputError(
                    f"output {label}: {above} is a file, not a folder; choose another path"
                )
            break
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".jamming-write-probe.")
    except OSError as exc:
        raise OutputError(
            f"output {label}: cannot write in {folder} ({_reason(exc)}); choose another path"
        ) from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)


def require_finite(values, path: str | os.PathLike, what: str) -> np.ndarray:
    """``values`` as a float array; FileFormatError naming ``path`` and ``what`` if any entry
    is NaN or infinite (e.g. ``what="positions of ladder step k=-12"``)."""
    array = np.asarray(values, dtype=float)
    bad = ~np.isfinite(array)
    if bad.any():
        first = np.unravel_index(int(np.argmax(bad)), array.shape)
        raise FileFormatError(
            f"{path}: {what} hold {int(bad.sum())} NaN or infinite values (first at index"
            f" {tuple(int(i) for i in first)}); the file is corrupt: rerun the stage that writes it"
        )
    return array
