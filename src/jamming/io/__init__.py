"""Files of the workflow: provenance, atomic writes, checked reads, and the step store.

- :mod:`jamming.io.files`: provenance records, atomic writes, HDF5/CSV/JSON writers and
  readers that check a file's kind;
- :mod:`jamming.io.store`: the one resumable checkpoint of every per-series stage;
- :mod:`jamming.io.references`: readers of external reference data (tests only).

The reader of each stage's own files lives with the stage that writes them. This
package must not contain science: it knows nothing about packings or forces.
"""

from jamming.io.files import (
    PROVENANCE_PREFIX,
    FileFormatError,
    atomic_path,
    canonical_json,
    config_hash,
    git_commit,
    hdf5_atomic,
    library_versions,
    open_hdf5,
    provenance,
    read_csv,
    read_hdf5_provenance,
    read_json,
    write_csv,
    write_json,
    write_provenance_attrs,
)
from jamming.io.references import GoodrichPacking, load_goodrich
from jamming.io.store import SettingsMismatch, StepStore, StoreLocked, partial_dir

__all__ = [
    "PROVENANCE_PREFIX",
    "FileFormatError",
    "GoodrichPacking",
    "SettingsMismatch",
    "StepStore",
    "StoreLocked",
    "atomic_path",
    "canonical_json",
    "config_hash",
    "git_commit",
    "hdf5_atomic",
    "library_versions",
    "load_goodrich",
    "open_hdf5",
    "partial_dir",
    "provenance",
    "read_csv",
    "read_hdf5_provenance",
    "read_json",
    "write_csv",
    "write_json",
    "write_provenance_attrs",
]
