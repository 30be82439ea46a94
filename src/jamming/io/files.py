"""File layout helpers: provenance, atomic writes, and checked reads.

Every results file of the workflow goes through this module, so that each one carries
the same provenance (package version, git commit, config hash, seed, library versions,
UTC creation time) and is written atomically (temporary file in the same folder, then
``os.replace``), so a killed job never leaves a half-written output behind.

HDF5 files carry provenance as root attributes and a ``jamming_kind`` attribute naming
what the file holds; CSV files carry it as ``# key: value`` header lines. Readers check
the kind, so a foreign or corrupt file stops with a message that names it, and that the
file is complete: a CSV records its number of data rows (``# rows: N``, the last header
line) and ends with a newline, HDF5 refuses a file shorter than its superblock says, a
JSON document must parse. A file whose d, N or seed contradict the workflow path it was
found at is refused too (:mod:`jamming.io.layout`).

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
import re
import subprocess
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from jamming import __version__

PROVENANCE_PREFIX = "provenance_"


class FileFormatError(ValueError):
    """A file is missing, corrupt, or not the kind of jamming file the caller expected."""


class LayoutError(FileFormatError):
    """A file's d, N or seed disagree with the workflow path it was found at."""


#: The header line of a CSV that records its number of data rows (written last).
ROWS_KEY = "rows"


def check_layout(path: str | os.PathLike, attrs: Mapping[str, Any]) -> None:
    """Raise :class:`LayoutError` when ``attrs`` contradict the workflow path ``path``."""
    from jamming.io.layout import layout_mismatch

    message = layout_mismatch(path, attrs)
    if message:
        raise LayoutError(message)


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


#: What :func:`tempfile.mkstemp` puts between the prefix and the suffix.
_TEMP_RANDOM = r"[a-z0-9_]{8}"


def stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """The hidden temporaries ``.NAME.XXXXXXXX.ext`` that atomic writes of ``path`` left behind.

    Only names :func:`atomic_path` makes for exactly this output match (not those of a
    sibling output whose name starts alike).
    """
    path = Path(path)
    pattern = re.compile(rf"\.{re.escape(path.name)}\.{_TEMP_RANDOM}\.[A-Za-z0-9]+")
    if not path.parent.is_dir():
        return []
    return sorted(p for p in path.parent.iterdir() if pattern.fullmatch(p.name) and p.is_file())


def remove_stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """Remove what :func:`stale_temporaries` finds; returns the removed paths."""
    removed = []
    for tmp in stale_temporaries(path):
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
            removed.append(tmp)
    return removed


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    On an exception the temporary file is removed and ``path`` is left as it was. A
    ``kill -9`` cannot run that clean-up, so the temporaries an earlier, killed write of
    the same ``path`` left behind are removed first: an output has one writer at a time
    (Snakemake runs one job per output; the per-series stages also hold the step store's
    lock), so a temporary of ``path`` that exists now is a leftover.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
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
        # A truncated file is refused here: HDF5 compares the size with its superblock.
        f = h5py.File(path, mode)
    except OSError as exc:
        raise FileFormatError(
            f"{path}: not a readable HDF5 file ({_one_line(exc)}); expected a jamming"
            f" '{kind}' file (a truncated or foreign file?)"
        ) from None
    try:
        found = f.attrs.get("jamming_kind")
        if isinstance(found, bytes):
            found = found.decode()
        if found != kind:
            raise FileFormatError(
                f"{path}: holds jamming_kind={found!r}, expected {kind!r}"
                " (a foreign file, or the output of another stage)"
            )
        check_layout(path, f.attrs)
    except BaseException:
        f.close()
        raise
    return f


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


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
    """Write a pandas DataFrame atomically with provenance as ``# key: value`` lines.

    The last header line is ``# rows: <number of data rows>``, so that a reader can tell
    a complete file from a cut one (:func:`read_csv`).
    """
    if ROWS_KEY in record or "jamming_kind" in record:
        raise ValueError(f"header keys {ROWS_KEY!r} and 'jamming_kind' are written by write_csv")
    buf = _io.StringIO()
    buf.write(f"# jamming_kind: {kind}\n")
    for key, value in record.items():
        # a line break would end the header line and start a (corrupt) data row
        text = " ".join(str(value).splitlines())
        buf.write(f"# {key}: {text}\n")
    buf.write(f"# {ROWS_KEY}: {len(frame)}\n")
    if len(frame.columns):
        frame.to_csv(buf, index=False, float_format=float_format, lineterminator="\n")
    with atomic_path(path, suffix=".csv") as tmp:
        tmp.write_text(buf.getvalue())
    return Path(path)


def read_csv(path: str | os.PathLike, kind: str, numeric: Iterable[str] = ()):
    """Read a CSV written by :func:`write_csv`; returns (DataFrame, provenance dict).

    Refused with :class:`FileFormatError` naming the file: a missing, unreadable or
    foreign file, one without its ``# rows:`` line (an older version, or a cut header),
    one whose last line is cut (no final newline) or whose number of data rows differs
    from its header, one whose d, N or seed contradict its workflow path, and one whose
    columns ``numeric`` hold something other than numbers (empty cells are NaN).
    """
    import pandas as pd

    path = Path(path)
    if not path.exists():
        raise FileFormatError(f"{path}: no such file (expected a jamming '{kind}' CSV)")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise FileFormatError(
            f"{path}: not a text file (expected a jamming '{kind}' CSV)"
        ) from None
    except OSError as exc:
        raise FileFormatError(f"{path}: cannot be read ({_one_line(exc)})") from None
    record: dict[str, str] = {}
    found = None
    n_header = 0
    lines = text.split("\n")
    for line in lines:
        if not line.startswith("#"):
            break
        n_header += 1
        key, _, value = line[1:].strip().partition(":")
        value = value.strip()
        if key == "jamming_kind":
            found = value
        else:
            record[key] = value
    if found != kind:
        raise FileFormatError(f"{path}: holds jamming_kind={found!r}, expected {kind!r}")
    rows = record.pop(ROWS_KEY, None)
    if rows is None or not rows.isdigit():
        raise FileFormatError(
            f"{path}: no '# {ROWS_KEY}: N' header line (written by an older version of"
            " jamming, or the file was cut in its header); rerun the stage that writes it"
        )
    if not text.endswith("\n"):
        raise FileFormatError(
            f"{path}: truncated (its last line is cut off); rerun the stage that writes it"
        )
    check_layout(path, record)
    body = "\n".join(lines[n_header:])
    if body.strip():
        try:
            frame = pd.read_csv(_io.StringIO(body))
        except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
            raise FileFormatError(f"{path}: not a readable table ({_one_line(exc)})") from None
    else:
        frame = pd.DataFrame()
    if len(frame) != int(rows):
        raise FileFormatError(
            f"{path}: holds {len(frame)} data rows, but its header says {rows} (the file was"
            " cut or edited); rerun the stage that writes it"
        )
    for column in numeric:
        if column in frame.columns:
            frame[column] = _numeric_column(path, frame[column], column)
    return frame, record


def _numeric_column(path: Path, values, column: str):
    import pandas as pd

    parsed = pd.to_numeric(values, errors="coerce")
    bad = parsed.isna() & values.notna() & (values.astype(str).str.strip() != "")
    bad &= ~values.astype(str).str.strip().str.lower().isin(["nan", "inf", "-inf"])
    if bad.any():
        row = int(bad.to_numpy().argmax())
        raise FileFormatError(
            f"{path}: column {column!r} holds {values.iloc[row]!r} in data row {row + 1},"
            " expected a number"
        )
    return parsed.astype(float)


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
    """Read a JSON document written by :func:`write_json` and check its kind.

    A missing, cut (unparsable), non-text or foreign document is refused with
    :class:`FileFormatError` naming it, as is one whose d, N or seed contradict its
    workflow path.
    """
    path = Path(path)
    if not path.exists():
        raise FileFormatError(f"{path}: no such file (expected a jamming '{kind}' JSON)")
    try:
        doc = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise FileFormatError(
            f"{path}: not valid JSON ({_one_line(exc)}; a truncated file?)"
        ) from None
    except OSError as exc:
        raise FileFormatError(f"{path}: cannot be read ({_one_line(exc)})") from None
    if not isinstance(doc, dict) or doc.get("jamming_kind") != kind:
        found = doc.get("jamming_kind") if isinstance(doc, dict) else type(doc).__name__
        raise FileFormatError(f"{path}: holds jamming_kind={found!r}, expected {kind!r}")
    check_layout(path, doc)
    return doc
