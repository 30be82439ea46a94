"""Nested dissection of a contact network: the fill-reducing order of a matrix on it.

The matrices are K = R'^T R' of the rigidity stage and the Newton Hessian of the
ladder; both couple two particles only where they touch. The particles are split
recursively into two parts and a vertex separator (the particles of one part that touch
the other); the order puts each part before the separator that splits it, so a Cholesky
factor fills only within a part, its separators and the separators above it. The recursion gives the assembly tree of the
multifrontal factor (``jamming.linalg.cholesky``): node t owns the particles
``order[start[t]:start[t + 1]]`` and its children come before it (postorder).

With particle positions in the periodic box the split is geometric: along the axis whose
cut has the fewest separator particles, at the median (a still periodic axis is cut at
two planes, after which it is an interval). Without positions (a hand-made network) the
split is by breadth-first distance from a far particle, valid but with larger
separators. Either way the separator property is exact (no contact joins two parts),
which :func:`check_dissection` verifies.

This module must not build a matrix or factor anything.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

# Parts of at most this many particles are not split further (one dense front each):
# below ~30 particles the Python cost per node exceeds the saved fill.
LEAF_PARTICLES = 32


class Dissection(NamedTuple):
    """A nested dissection: particle order, node ranges in it, parent of each node."""

    order: np.ndarray  # (n,) particle indices, each separator after the parts it splits
    start: np.ndarray  # (n_nodes + 1,) node t owns order[start[t]:start[t + 1]]
    parent: np.ndarray  # (n_nodes,) parent node, -1 for a root; children precede parents


def particle_graph(pairs: np.ndarray, n: int) -> sp.csr_matrix:
    """Symmetric 0/1 adjacency (n x n, CSR) of the contact pairs (compact particle indices)."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    ones = np.ones(pairs.shape[0], dtype=np.int8)
    graph = sp.coo_matrix((ones, (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    graph = (graph + graph.T).tocsr()
    graph.data[:] = 1
    return graph


def _touching(graph, members: np.ndarray, other: np.ndarray, n: int) -> np.ndarray:
    """Mask over ``members``: which have a contact with a particle of ``other``."""
    flag = np.zeros(n, dtype=np.float64)
    flag[other] = 1.0
    return (graph[members] @ flag) > 0


def _separate(graph, left_mask, idx, n):
    """(separator, part A, part B): the smaller one-sided boundary of the split ``left_mask``."""
    A, B = idx[left_mask], idx[~left_mask]
    touch_a = _touching(graph, A, B, n)
    touch_b = _touching(graph, B, A, n)
    if touch_a.sum() <= touch_b.sum():
        return A[touch_a], A[~touch_a], B
    return B[touch_b], A, B[~touch_b]


def _geometric_splits(idx, coords, box, periodic, origin):
    """Candidate (axis, left mask, new origin) splits of the part ``idx``, one per axis."""
    x = np.mod(coords[idx] - origin, box)
    for axis in range(coords.shape[1]):
        new_origin = origin.copy()
        if periodic[axis]:
            # A periodic axis is a circle: cut at the median and at the median of the
            # rest, which leaves two intervals (unwrapped from the first cut).
            first = np.median(x[:, axis])
            shifted = np.mod(x[:, axis] - first, box)
            left = shifted < np.median(shifted)
            new_origin[axis] = np.mod(origin[axis] + first, box)
        else:
            left = x[:, axis] < np.median(x[:, axis])
        yield axis, left, new_origin


def _graph_split(graph, idx):
    """Left mask of a breadth-first bisection of the part ``idx`` (no coordinates)."""
    sub = graph[idx][:, idx]
    start = 0
    for _ in range(3):  # walk to a pseudo-peripheral particle
        dist = dijkstra(sub, indices=start, unweighted=True)
        finite = np.isfinite(dist)
        start = int(np.argmax(np.where(finite, dist, -1.0)))
    dist = dijkstra(sub, indices=start, unweighted=True)
    dist[~np.isfinite(dist)] = np.inf  # other components go to the right
    order = np.argsort(dist, kind="stable")
    left = np.zeros(idx.size, dtype=bool)
    left[order[: idx.size // 2]] = True
    return left


def nested_dissection(
    graph: sp.csr_matrix,
    coords: np.ndarray | None = None,
    box_length: float | None = None,
    leaf: int = LEAF_PARTICLES,
) -> Dissection:
    """Nested dissection of the particle graph (``particle_graph``); see the module doc.

    ``coords`` (n, d) and ``box_length`` give the geometric split; without them the split
    is breadth-first. Parts of at most ``leaf`` particles are leaves.
    """
    n = graph.shape[0]
    if coords is not None:
        coords = np.asarray(coords, dtype=np.float64)
        if coords.shape[0] != n or box_length is None:
            raise ValueError(f"coords must have shape ({n}, d) and come with box_length")
    pieces: list[np.ndarray] = []
    parents: list[int] = []

    def emit(members, children) -> int:
        node = len(pieces)
        pieces.append(members)
        parents.append(-1)
        for child in children:
            parents[child] = node
        return node

    def recurse(idx, periodic, origin) -> int | None:
        if idx.size == 0:
            return None
        if idx.size <= leaf:
            return emit(idx, [])
        if coords is None:
            best = _separate(graph, _graph_split(graph, idx), idx, n)
            periodic_a = periodic_b = periodic
            origin_a = origin_b = origin
        else:
            best, best_axis, best_origin = None, 0, origin
            for axis, left, new_origin in _geometric_splits(
                idx, coords, box_length, periodic, origin
            ):
                candidate = _separate(graph, left, idx, n)
                if best is None or candidate[0].size < best[0].size:
                    best, best_axis, best_origin = candidate, axis, new_origin
            periodic_a = periodic.copy()
            periodic_a[best_axis] = False
            periodic_b = periodic_a
            origin_a = origin_b = best_origin
        separator, part_a, part_b = best
        if part_a.size == 0 or part_b.size == 0:  # no progress (degenerate geometry)
            return emit(idx, [])
        children = [
            c
            for c in (
                recurse(part_a, periodic_a, origin_a),
                recurse(part_b, periodic_b, origin_b),
            )
            if c is not None
        ]
        return emit(separator, children)

    d = coords.shape[1] if coords is not None else 0
    recurse(np.arange(n), np.ones(d, dtype=bool), np.zeros(d))
    sizes = np.array([p.size for p in pieces], dtype=np.int64)
    start = np.concatenate([[0], np.cumsum(sizes)])
    order = np.concatenate(pieces) if pieces else np.zeros(0, dtype=np.int64)
    return Dissection(order.astype(np.int64), start, np.array(parents, dtype=np.int64))


def check_dissection(graph: sp.csr_matrix, dissection: Dissection) -> None:
    """Raise ValueError unless every contact joins a node to itself or to an ancestor."""
    order, start, parent = dissection
    n = graph.shape[0]
    if np.sort(order).tolist() != list(range(n)):
        raise ValueError("dissection order is not a permutation of the particles")
    node_of = np.empty(n, dtype=np.int64)
    for t in range(parent.size):
        node_of[order[start[t] : start[t + 1]]] = t
    coo = sp.triu(graph, k=1).tocoo()
    low = np.minimum(node_of[coo.row], node_of[coo.col])
    high = np.maximum(node_of[coo.row], node_of[coo.col])
    # Walk each lower node up the tree until it reaches the higher one or passes it.
    current = low.copy()
    while True:
        moving = (current != high) & (current != -1) & (current < high)
        if not moving.any():
            break
        current[moving] = parent[current[moving]]
    if np.any(current != high):
        bad = int(np.flatnonzero(current != high)[0])
        raise ValueError(
            f"contact {coo.row[bad]}-{coo.col[bad]} joins nodes {low[bad]} and {high[bad]},"
            " neither an ancestor of the other"
        )
