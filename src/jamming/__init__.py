"""jamming: force configurational entropy of jammed soft-sphere packings.

A plain Python package (the science) that the Snakemake workflow in this repository
wires into a DAG. Modules, one concern each: potential, neighbors, minimize, ladder,
contacts, rigidity, forcevolume, localpressure, angoricity, scaling, figures, io, cli.

Importing the package points Numba's on-disk cache at a directory of its own for this
exact version of the package's sources (see :func:`_numba_cache_per_source`).
"""

import hashlib
import os
import sys
from pathlib import Path

__version__ = "0.1.0"


def _numba_cache_per_source() -> None:
    """Give each version of the sources its own Numba cache directory.

    Numba checks a cached function against its own file's timestamp only. A compiled
    caller in one module (minimize.py) that calls a kernel of another (neighbors.py)
    keeps running the old kernel after that other file changes: we met stale code that
    crashed with "NRT_adapt_ndarray_to_python: descr is NULL". One subdirectory per
    hash of all the package's .py files rules that out; ~2 ms per import.
    """
    root = Path(__file__).resolve().parent
    digest = hashlib.sha1(__version__.encode())
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    base = os.environ.get("NUMBA_CACHE_DIR") or str(root / "__pycache__")
    tag = f"jamming-{digest.hexdigest()[:12]}"
    if Path(base).name.startswith("jamming-"):  # set by an earlier import in this process tree
        base = str(Path(base).parent)
    os.environ["NUMBA_CACHE_DIR"] = str(Path(base) / tag)
    if "numba" in sys.modules:  # otherwise Numba reads the variable when first imported
        sys.modules["numba"].core.config.reload_config()


_numba_cache_per_source()
