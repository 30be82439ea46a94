"""Contacts of a soft-sphere packing and iterative rattler removal, shared by every stage.

The ladder counts Delta Z after every step, the rigidity stage builds its matrix on the
same contacts, and the local-pressure stage needs the same force moments: they all call
this module so that "contact" and "rattler" mean one thing everywhere.

Conventions (docs/science.md sections 1-3): periodic hypercubic box of side L, pair contact
distance s_ij = (D_i + D_j)/2, contact when r_ij < s_ij, minimum-image separation
vectors pointing from i to j, rattlers removed iteratively while any remaining
particle has fewer than d + 1 contacts.

This module must not minimise, fit or write files.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from jamming.packings.space import minimum_image

__all__ = [
    "ContactCount",
    "Contacts",
    "count_contacts",
    "find_contacts",
    "shrink_to_delta_z",
    "stable_mask",
    "validate_packing",
]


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

    def restrict(self, keep: np.ndarray) -> Contacts:
        """The contacts selected by a boolean mask or index array."""
        return Contacts(
            self.pairs[keep],
            self.separations[keep],
            self.distances[keep],
            self.contact_distances[keep],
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
    coincident = _coincident_pair(positions, box_length)
    if coincident is not None:
        i, j = coincident
        raise ValueError(
            f"particles {i} and {j} coincide (distance 0 under the minimum image, both at"
            f" {positions[i].tolist()}): expected distinct positions (a contact normal is"
            " undefined)"
        )
    return positions, diameters, box_length


def _coincident_pair(positions, box_length) -> tuple[int, int] | None:
    """The first pair (i < j) at distance 0 under the minimum image, or None."""
    wrapped = np.mod(positions, box_length)
    wrapped[wrapped >= box_length] = 0.0  # mod can return L itself
    pairs = cKDTree(wrapped, boxsize=box_length).query_pairs(r=0.0, output_type="ndarray")
    if len(pairs) == 0:
        return None
    first = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))[0]]
    return int(first[0]), int(first[1])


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
        return Contacts(np.zeros((0, 2), np.int64), np.zeros((0, d)), np.zeros(0), np.zeros(0))
    candidate = np.sort(candidate.astype(np.int64), axis=1)
    i, j = candidate[:, 0], candidate[:, 1]
    sep = minimum_image(positions[j] - positions[i], box_length)
    dist = np.sqrt(np.einsum("ij,ij->i", sep, sep))
    sigma = 0.5 * (diameters[i] + diameters[j])
    touching = dist < sigma
    order = np.lexsort((j[touching], i[touching]))
    return Contacts(
        candidate[touching][order],
        sep[touching][order],
        dist[touching][order],
        sigma[touching][order],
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
    """Isostaticity counting of a packing (docs/science.md section 3)."""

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


def shrink_to_delta_z(
    positions, diameters, box_length, target: int, lowest: float = 0.5
) -> np.ndarray:
    """Diameters times one common factor in [lowest, 1] (positions fixed) for which the
    stable network has Delta Z = target: the weakest contacts go first.

    A way to make test and benchmark networks of a chosen Delta Z from one packing
    (they are not force balanced). Bisection on the factor; Delta Z changes in steps,
    so a target that is skipped (two contacts opening at once, rattlers cascading) or
    out of range raises ValueError naming it.
    """
    _, _, count = count_contacts(positions, diameters, box_length)
    if not 0 <= target <= count.delta_z:
        raise ValueError(
            f"target Delta Z = {target} must be in [0, {count.delta_z}] (the unshrunk network's)"
        )
    if count.delta_z == target:
        return np.asarray(diameters, dtype=np.float64).copy()
    lo, hi = lowest, 1.0
    for _ in range(100):
        c = 0.5 * (lo + hi)
        _, _, count = count_contacts(positions, c * diameters, box_length)
        if count.delta_z > target:
            hi = c
        elif count.delta_z < target:
            lo = c
        else:
            return c * np.asarray(diameters, dtype=np.float64)
    raise ValueError(
        f"Delta Z = {target} is not reached by shrinking the diameters by a factor in"
        f" [{lowest}, 1] (d = {np.shape(positions)[1]}, N = {len(positions)}): it is skipped"
    )
