"""From a packing to its rigidity matrix: the contact network, its forces and R.

The contacts and rattlers are those of ``jamming.packings.contacts`` (the same as the
ladder's); this module adds what the rigidity stage needs on top of them: the physical
contact forces f* = (2/s)(1 - r/s) and unit normals (from the minimiser's
extended-precision positions where given), and the rigidity matrix R whose left kernel
holds the states of self stress (docs/science.md section 3).

This module must not find contacts or rattlers itself, compute singular values or
kernels (``jamming.rigidity.kernel``), or judge the counting (``jamming.rigidity.analysis``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from jamming.packings.contacts import count_contacts, validate_packing
from jamming.packings.space import minimum_image


class ContactNetwork(NamedTuple):
    """Contacts among the stable particles of a packing, with their physical forces."""

    pairs: np.ndarray  # (n_c, 2) int64 particle indices, i < j
    normals: np.ndarray  # (n_c, d) unit vectors i -> j
    stable: np.ndarray  # (N,) bool, False for rattlers
    forces: np.ndarray  # (n_c,) f* = (2/s)(1 - r/s)


def contact_forces(distances: np.ndarray, contact_distances: np.ndarray) -> np.ndarray:
    """Physical contact forces f = (2 eps / s)(1 - r/s), eps = 1 (docs/science.md section 1)."""
    return 2.0 / contact_distances * (1.0 - distances / contact_distances)


def contact_network(positions, diameters, box_length) -> ContactNetwork:
    """The contact network of a packing: pairs and rattlers of ``count_contacts``, f*, n.

    ``positions`` may be longdouble (the ladder's ``packing_extended``): contacts and
    rattlers come from their float64 rounding, f* and the normals from the full precision.
    """
    extended = np.asarray(positions)
    extended = extended if extended.dtype == np.longdouble else None
    positions, diameters, box_length = validate_packing(positions, diameters, box_length)
    d = positions.shape[1]
    contacts, stable, _ = count_contacts(positions, diameters, box_length)
    forces = contact_forces(contacts.distances, contacts.contact_distances)
    normals = contacts.normals if contacts.n_contacts else np.zeros((0, d))
    if extended is not None and contacts.n_contacts:
        # Overlaps near jamming are ~P: float64 positions (round-off ~1e-16 L) would put
        # a relative error ~1e-16 L / P on f*, so f* and n are recomputed from the
        # minimiser's extended-precision positions on the same contact list.
        i, j = contacts.pairs[:, 0], contacts.pairs[:, 1]
        sep = minimum_image(extended[j] - extended[i], np.longdouble(box_length))
        r = np.sqrt(np.einsum("ij,ij->i", sep, sep))
        s = contacts.contact_distances.astype(np.longdouble)
        forces = (2 / s * (1 - r / s)).astype(np.float64)
        normals = (sep / r[:, None]).astype(np.float64)
    return ContactNetwork(contacts.pairs, normals, stable, forces)


def rigidity_matrix(pairs: np.ndarray, normals: np.ndarray, stable: np.ndarray) -> sp.csr_matrix:
    """R (n_c x d n_stable): row q has -n_ij in i's block and +n_ij in j's block.

    Columns are the stable particles in index order, d columns each; ``pairs`` must join
    stable particles only.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    normals = np.asarray(normals, dtype=np.float64)
    stable = np.asarray(stable, dtype=bool)
    d = normals.shape[1] if normals.ndim == 2 else 0
    if normals.shape != (pairs.shape[0], d):
        raise ValueError(f"normals must have shape ({pairs.shape[0]}, d), got {normals.shape}")
    if pairs.size and not (stable[pairs[:, 0]].all() and stable[pairs[:, 1]].all()):
        raise ValueError("pairs must join stable particles only (rattlers have no columns in R)")
    column = np.cumsum(stable) - 1  # compact index of each stable particle
    n_c, n_s = pairs.shape[0], int(stable.sum())
    rows = np.repeat(np.arange(n_c), 2 * d)
    ci = column[pairs[:, 0]][:, None] * d + np.arange(d)
    cj = column[pairs[:, 1]][:, None] * d + np.arange(d)
    cols = np.concatenate([ci, cj], axis=1).ravel()
    vals = np.concatenate([-normals, normals], axis=1).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(n_c, d * n_s))
