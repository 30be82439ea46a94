"""Readers of external reference data that nobody here made (data/goodrich_packings).

These files are checks, not inputs of the workflow: the stages never read them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from jamming.io.files import FileFormatError


@dataclass(frozen=True)
class GoodrichPacking:
    """One packing of the external Goodrich/jax-md reference files (O'Hern units)."""

    positions: np.ndarray  # (N, d), real coordinates
    diameters: np.ndarray  # (N,), = 2 x the file's radii
    box_length: float
    energy_ohern: float  # the file's Energy, U = sum (1/2)(1 - r/s)^2
    pressure_ohern: float  # -trace(Stress)/d


def load_goodrich(path: str | os.PathLike, index: int) -> GoodrichPacking:
    """Packing ``index`` of a Goodrich NetCDF-4 file (data/goodrich_packings).

    Positions are stored in fractional box coordinates and the box as a d x d matrix;
    only cubic boxes are accepted (the periodic code here assumes one box length).
    """
    import h5py

    path = Path(path)
    if not path.exists():
        raise FileFormatError(f"{path}: no such file (expected a Goodrich packing file)")
    with h5py.File(path, "r") as f:
        missing = {"pos", "rad", "box", "Energy", "Stress"} - set(f)
        if missing:
            raise FileFormatError(
                f"{path}: not a Goodrich packing file (missing {sorted(missing)})"
            )
        d = int(round(np.sqrt(f["box"].shape[1])))
        box = f["box"][index].reshape(d, d)
        if not (np.allclose(box, np.diag(np.diag(box))) and np.ptp(np.diag(box)) == 0):
            raise FileFormatError(f"{path}: packing {index} has a non-cubic box {box.tolist()}")
        return GoodrichPacking(
            positions=f["pos"][index].reshape(-1, d) @ box,
            diameters=2.0 * f["rad"][index],
            box_length=float(box[0, 0]),
            energy_ohern=float(f["Energy"][index]),
            pressure_ohern=float(-np.trace(f["Stress"][index].reshape(d, d)) / d),
        )
