"""Sparse direct solvers for matrices that live on a contact network.

Two stages factor such matrices: the rigidity stage K = R'^T R' (its sparse route to
the states of self stress) and the ladder the Newton Hessian of a packing. Both have
d x d blocks per particle and couple two particles only where they touch, so one nested
dissection of the particle graph (:mod:`jamming.linalg.ordering`) orders both, and one
multifrontal Cholesky with LAPACK fronts (:mod:`jamming.linalg.cholesky`) factors both.
:func:`network_cholesky` puts the two together.

This package must not know about contacts, forces or R: it takes a graph, a matrix and
the particles' positions.
"""

from __future__ import annotations

import numpy as np

from jamming.linalg.cholesky import MultifrontalCholesky, NotPositiveDefinite, SingularPivotBlock
from jamming.linalg.ordering import nested_dissection, particle_graph

__all__ = ["MultifrontalCholesky", "NotPositiveDefinite", "SingularPivotBlock", "network_cholesky"]


def network_cholesky(
    K,
    pairs: np.ndarray,
    n_particles: int,
    d: int,
    coords=None,
    box_length=None,
    pinned=None,
    indefinite: bool = False,
) -> MultifrontalCholesky:
    """Multifrontal Cholesky of ``K`` in a nested-dissection order of its particles.

    ``K`` has d dofs per particle, in particle order (particle p: rows p d .. p d + d - 1),
    except that a ``pinned`` particle (its index, or None) has no rows and the later
    particles move up by d. ``pairs`` (n, 2) are the particle pairs K couples (indices
    below ``n_particles``); ``coords`` and ``box_length`` make the split geometric.
    Raises :class:`NotPositiveDefinite` where K is not positive definite; with
    ``indefinite`` it factors any nonsingular symmetric K as L D L^T (and counts its
    negative eigenvalues) and raises :class:`SingularPivotBlock` where K is singular.
    """
    graph = particle_graph(np.asarray(pairs, dtype=np.int64).reshape(-1, 2), n_particles)
    dissection = nested_dissection(graph, coords, box_length)
    dofs = (dissection.order[:, None] * d + np.arange(d)).ravel()
    sizes = np.diff(dissection.start) * d
    if pinned is not None:
        # the node that holds the pinned particle loses its d dofs
        node = np.searchsorted(
            dissection.start, np.flatnonzero(dissection.order == pinned)[0], "right"
        )
        sizes[node - 1] -= d
        dofs = dofs[dofs // d != pinned]
        dofs = dofs - d * (dofs // d > pinned)
    start = np.concatenate([[0], np.cumsum(sizes)])
    return MultifrontalCholesky(K, dofs, start, dissection.parent, indefinite=indefinite)
