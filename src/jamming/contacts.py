"""Contacts of a soft-sphere packing and iterative rattler removal, shared by every stage.

The ladder counts Delta Z after every step, the rigidity stage builds its matrix on the
same contacts, and the local-pressure stage needs the same force moments: they all call
this module so that "contact" and "rattler" mean one thing everywhere.

Conventions (SCIENCE.md sections 1-3): periodic hypercubic box of side L, pair contact
distance s_ij = (D_i + D_j)/2, contact when r_ij < s_ij, minimum-image separation
vectors pointing from i to j, rattlers removed iteratively while any remaining
particle has fewer than d + 1 contacts.

This module must not minimise, fit or write files.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class Contacts:
    """Contacts of a packing: pairs (i < j), separation vectors i -> j, distances, s_ij."""

    pairs: np.ndarray  # (n_contacts, 2) int64, i < j
    separations: np.ndarray  # (n_contacts, d) float64, minimum image r_j - r_i
    distances: np.ndarray  # (n_contacts,) float64
    contact_distances: np.ndarray  # (n_contacts,) float64, s_ij = (D_i + D_j)/2

    @property
    def n_contacts(self) -> int:
        return int(self.pairs.shape[0])

    @property
    def overlaps(self) -> np.ndarray:
        """Relative overlaps 1 - r_ij/s_ij (positive for every contact)."""
        return 1.0 - self.distances / self.contact_distances

    @property
    def normals(self) -> np.ndarray:
        """Unit normals n_ij pointing from i to j."""
        return self.separations / self.distances[:, None]

    def restrict(self, keep: np.ndarray) -> "Contacts":
        """The contacts selected by a boolean mask or index array."""
        return Contacts(
            self.pairs[keep], self.separations[keep], self.distances[keep], self.contact_distances[keep]
        )


def validate_packing(positions, diameters, box_length) -> tuple[np.ndarray, np.ndarray, float]:
    """Check shapes and values of a packing; return float64 copies.

    Raises ValueError naming the offending argument and what was expected.
    """
    positions = np.asarray(positions, dtype=np.float64)
    diameters = np.asarray(diameters, dtype=np.float64)
    if positions.ndim != 2:
        raise ValueError(f"positions must be an (N, d) array, got shape {positions.shape}")
    n, d = positions.shape
    if d < 2 or d > 8:
        raise ValueError(f"dimension d={d} is not supported (expected 2 <= d <= 8)")
    if diameters.shape != (n,):
        raise ValueError(f"diameters must have shape ({n},), got {diameters.shape}")
    if not np.all(np.isfinite(positions)):
        raise ValueError("positions contain NaN or infinite values")
    if not np.all(diameters > 0):
        raise ValueError(f"diameters must be positive, smallest is {diameters.min()!r}")
    box_length = float(box_length)
    if not np.isfinite(box_length) or box_length <= 0:
        raise ValueError(f"box_length must be a positive number, got {box_length!r}")
    if 2 * diameters.max() >= box_length:
        # Minimum image is only unambiguous if no pair can touch two images at once.
        raise ValueError(
            f"box_length={box_length:g} is too small for diameters up to {diameters.max():g}"
            " (expected box_length > 2 * largest diameter)"
        )
    return positions, diameters, box_length


def minimum_image(separations: np.ndarray, box_length: float) -> np.ndarray:
    """Wrap separation vectors into [-L/2, L/2) in every component."""
    return separations - box_length * np.round(separations / box_length)


def find_contacts(positions, diameters, box_length) -> Contacts:
    """All pairs with r_ij < s_ij under periodic minimum image, sorted by (i, j)."""
    positions, diameters, box_length = validate_packing(positions, diameters, box_length)
    wrapped = np.mod(positions, box_length)
    # cKDTree's periodic box needs coordinates in [0, L); mod can return L itself.
    wrapped[wrapped >= box_length] = 0.0
    tree = cKDTree(wrapped, boxsize=box_length)
    candidate = tree.query_pairs(r=float(diameters.max()), output_type="ndarray")
    if candidate.size == 0:
        d = positions.shape[1]
        return Contacts(
            np.zeros((0, 2), np.int64), np.zeros((0, d)), np.zeros(0), np.zeros(0)
        )
    candidate = np.sort(candidate.astype(np.int64), axis=1)
    i, j = candidate[:, 0], candidate[:, 1]
    sep = minimum_image(positions[j] - positions[i], box_length)
    dist = np.sqrt(np.einsum("ij,ij->i", sep, sep))
    sigma = 0.5 * (diameters[i] + diameters[j])
    touching = dist < sigma
    order = np.lexsort((j[touching], i[touching]))
    return Contacts(
        candidate[touching][order], sep[touching][order], dist[touching][order], sigma[touching][order]
    )


def stable_mask(n_particles: int, d: int, pairs: np.ndarray) -> np.ndarray:
    """Non-rattlers: iteratively drop particles with fewer than d + 1 contacts."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    stable = np.ones(n_particles, dtype=bool)
    alive = np.ones(pairs.shape[0], dtype=bool)
    while True:
        degree = np.bincount(pairs[alive].ravel(), minlength=n_particles)
        drop = stable & (degree < d + 1)
        if not drop.any():
            return stable
        stable &= ~drop
        alive &= stable[pairs[:, 0]] & stable[pairs[:, 1]]


@dataclass(frozen=True)
class ContactCount:
    """Isostaticity counting of a packing (SCIENCE.md section 3)."""

    n_stable: int
    n_contacts: int  # among stable particles
    n_min: int  # d (n_stable - 1) + 1
    delta_z: int  # n_contacts - n_min

    @property
    def is_jammed(self) -> bool:
        return self.n_stable > 0 and self.delta_z >= 0


def count_contacts(positions, diameters, box_length) -> tuple[Contacts, np.ndarray, ContactCount]:
    """Contacts among stable particles, the stable mask, and the Delta Z counting."""
    contacts = find_contacts(positions, diameters, box_length)
    n, d = np.shape(positions)
    stable = stable_mask(n, d, contacts.pairs)
    kept = contacts.restrict(stable[contacts.pairs[:, 0]] & stable[contacts.pairs[:, 1]])
    n_stable = int(stable.sum())
    n_min = d * (n_stable - 1) + 1 if n_stable > 0 else 0
    count = ContactCount(n_stable, kept.n_contacts, n_min, kept.n_contacts - n_min)
    return kept, stable, count
