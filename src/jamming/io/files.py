"""File layout helpers: provenance, atomic writes, and checked reads.

Every results file of the workflow goes through this module, so that each one carries
the same provenance (package version, git commit, config hash, seed, library versions,
UTC creation time) and is written atomically (temporary file in the same folder, then
``os.replace``), so a killed job never leaves a half-written output behind.

HDF5 files carry provenance as root attributes and a ``jamming_kind`` attribute naming
what the file holds; CSV files carry it as ``# key: value`` header lines. Readers check
the kind, so a foreign or corrupt file stops with a message that names it.

This module must not contain science: it knows nothing about packings or forces.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import functools
import hashlib
import io as _io
import json
import os
import platform
import subprocess
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from jamming import __version__

PROVENANCE_PREFIX = "provenance_"


class FileFormatError(ValueError):
    """A file is missing, corrupt, or not the kind of jamming file the caller expected."""


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys and no whitespace, numpy scalars and arrays converted."""

    def default(o):
        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, Path):
            return str(o)
        raise TypeError(f"not JSON serialisable: {type(o).__name__}")

    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=default)


def config_hash(config: Mapping[str, Any] | None) -> str:
    """First 16 hex digits of the SHA-256 of the canonical JSON of ``config``."""
    if config is None:
        return "none"
    return hashlib.sha256(canonical_json(config).encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def git_commit() -> str:
    """Commit of the checkout the package runs from (``-dirty`` if modified), or 'unknown'.

    ``JAMMING_GIT_COMMIT`` overrides it, for installs outside a git checkout.
    """
    env = os.environ.get("JAMMING_GIT_COMMIT")
    if env:
        return env
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10
        )
        if commit.returncode != 0:
            return "unknown"
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=10,
        )
        suffix = "-dirty" if dirty.returncode == 0 and dirty.stdout.strip() else ""
        return commit.stdout.strip() + suffix
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def library_versions() -> dict[str, str]:
    """Versions of the libraries whose numerics the results depend on."""
    import h5py
    import numba
    import scipy

    versions = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "h5py": h5py.__version__,
    }
    try:
        import pandas

        versions["pandas"] = pandas.__version__
    except ImportError:  # pragma: no cover - pandas is a core dependency
        pass
    return versions


def provenance(
    config: Mapping[str, Any] | str | None = None,
    seed: int | None = None,
    **extra: Any,
) -> dict[str, str]:
    """The provenance record every output carries (all values are strings).

    ``config`` is the config mapping, or its hash already computed (the workflow passes
    the hash of the whole validated config to every job as ``--config-hash``).
    """
    record = {
        "package": "jamming",
        "package_version": __version__,
        "git_commit": git_commit(),
        "config_hash": config if isinstance(config, str) else config_hash(config),
        "seed": "none" if seed is None else str(int(seed)),
        "library_versions": canonical_json(library_versions()),
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
    for key, value in extra.items():
        record[key] = value if isinstance(value, str) else canonical_json(value)
    return record


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    On an exception the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix or ".tmp")
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        # mkstemp makes the file private (0600); results are meant to be shared.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def write_provenance_attrs(h5obj, record: Mapping[str, str], kind: str) -> None:
    """Store ``record`` as HDF5 attributes of ``h5obj`` and tag it with ``kind``."""
    h5obj.attrs["jamming_kind"] = kind
    for key, value in record.items():
        h5obj.attrs[PROVENANCE_PREFIX + key] = value


@contextlib.contextmanager
def hdf5_atomic(path: str | os.PathLike, kind: str, record: Mapping[str, str]):
    """Open a new HDF5 file for writing that appears at ``path`` only when complete."""
    import h5py

    with atomic_path(path, suffix=".h5") as tmp:
        with h5py.File(tmp, "w") as f:
            write_provenance_attrs(f, record, kind)
            yield f


def open_hdf5(path: str | os.PathLike, kind: str, mode: str = "r"):
    """Open a jamming HDF5 file and check that it holds ``kind``.

    Raises FileFormatError naming the file when it is missing, unreadable or foreign.
    """
    import h5py

    path = Path(path)
    if not path.exists():
        raise FileFormatError(f"{path}: no such file (expected a jamming '{kind}' file)")
    try:
        f = h5py.File(path, mode)
    except OSError as exc:
        raise FileFormatError(
            f"{path}: not a readable HDF5 file ({exc}); expected a jamming '{kind}' file"
        ) from None
    found = f.attrs.get("jamming_kind")
    if isinstance(found, bytes):
        found = found.decode()
    if found != kind:
        f.close()
        raise FileFormatError(
            f"{path}: holds jamming_kind={found!r}, expected {kind!r}"
            " (a foreign file, or the output of another stage)"
        )
    return f


def read_hdf5_provenance(h5obj) -> dict[str, str]:
    """The provenance record stored on an HDF5 file or group."""
    out = {}
    for key, value in h5obj.attrs.items():
        if key.startswith(PROVENANCE_PREFIX):
            out[key[len(PROVENANCE_PREFIX) :]] = (
                value.decode() if isinstance(value, bytes) else str(value)
            )
    return out


def write_csv(
    path: str | os.PathLike,
    frame,
    kind: str,
    record: Mapping[str, str],
    float_format: str = "%.17g",
) -> Path:
    """Write a pandas DataFrame atomically with provenance as ``# key: value`` lines."""
    buf = _io.StringIO()
    buf.write(f"# jamming_kind: {kind}\n")
    for key, value in record.items():
        buf.write(f"# {key}: {value}\n")
    frame.to_csv(buf, index=False, float_format=float_format, lineterminator="\n")
    with atomic_path(path, suffix=".csv") as tmp:
        tmp.write_text(buf.getvalue())
    return Path(path)


def read_csv(path: str | os.PathLike, kind: str):
    """Read a CSV written by :func:`write_csv`; returns (DataFrame, provenance dict)."""
    import pandas as pd

    path = Path(path)
    if not path.exists():
        raise FileFormatError(f"{path}: no such file (expected a jamming '{kind}' CSV)")
    record: dict[str, str] = {}
    found = None
    with path.open() as fh:
        for line in fh:
            if not line.startswith("#"):
                break
            key, _, value = line[1:].strip().partition(":")
            value = value.strip()
            if key == "jamming_kind":
                found = value
            else:
                record[key] = value
    if found != kind:
        raise FileFormatError(f"{path}: holds jamming_kind={found!r}, expected {kind!r}")
    return pd.read_csv(path, comment="#"), record


def write_json(
    path: str | os.PathLike, data: Mapping[str, Any], kind: str, record: Mapping[str, str]
) -> Path:
    """Write a JSON document atomically, with ``jamming_kind`` and ``provenance`` keys."""
    doc = {"jamming_kind": kind, "provenance": dict(record), **data}
    with atomic_path(path, suffix=".json") as tmp:
        tmp.write_text(
            json.dumps(
                doc,
                indent=2,
                sort_keys=True,
                default=lambda o: o.item() if isinstance(o, np.generic) else str(o),
            )
            + "\n"
        )
    return Path(path)


def read_json(path: str | os.PathLike, kind: str) -> dict[str, Any]:
    """Read a JSON document written by :func:`write_json` and check its kind."""
    path = Path(path)
    if not path.exists():
        raise FileFormatError(f"{path}: no such file (expected a jamming '{kind}' JSON)")
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise FileFormatError(f"{path}: not valid JSON ({exc})") from None
    if doc.get("jamming_kind") != kind:
        raise FileFormatError(
            f"{path}: holds jamming_kind={doc.get('jamming_kind')!r}, expected {kind!r}"
        )
    return doc
