"""Files of the workflow: provenance, atomic writes, checked reads, and the step store.

- :mod:`jamming.io.files`: provenance records, atomic writes, HDF5/CSV/JSON writers and
  readers that check a file's kind;
- :mod:`jamming.io.store`: the one resumable checkpoint of every per-series stage;
- :mod:`jamming.io.layout`: where the workflow keeps a file, checked against what the
  file records;
- :mod:`jamming.io.checks`: checks a command makes before its work (outputs writable,
  values read finite);
- :mod:`jamming.io.references`: readers of external reference data (tests only).

The reader of each stage's own files lives with the stage that writes them. This
package must not contain science: it knows nothing about packings or forces.
"""

from jamming.io.checks import OutputError, check_writable, require_finite
from jamming.io.files import (
    PROVENANCE_PREFIX,
    ROWS_KEY,
    FileFormatError,
    LayoutError,
    atomic_path,
    canonical_json,
    check_layout,
    config_hash,
    git_commit,
    hdf5_atomic,
    library_versions,
    open_hdf5,
    provenance,
    read_csv,
    read_hdf5_provenance,
    read_json,
    remove_stale_temporaries,
    stale_temporaries,
    write_csv,
    write_json,
    write_provenance_attrs,
)
from jamming.io.references import GoodrichPacking, load_goodrich
from jamming.io.store import SettingsMismatch, StepStore, StoreLocked, partial_dir

__all__ = [
    "PROVENANCE_PREFIX",
    "ROWS_KEY",
    "FileFormatError",
    "GoodrichPacking",
    "LayoutError",
    "OutputError",
    "SettingsMismatch",
    "StepStore",
    "StoreLocked",
    "atomic_path",
    "canonical_json",
    "check_layout",
    "check_writable",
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
    "remove_stale_temporaries",
    "require_finite",
    "stale_temporaries",
    "write_csv",
    "write_json",
    "write_provenance_attrs",
]
