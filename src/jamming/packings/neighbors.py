"""Verlet neighbour lists for soft spheres in a periodic hypercubic box, any d from 2 to 8.

A Verlet list holds every pair (i < j) closer than s_ij + skin, where s_ij = (D_i + D_j)/2.
It stays valid while the two largest particle displacements since the build add up to
less than the skin (:func:`two_largest_displacements_sq`). The build
uses a cell list when the box holds at least 3 cells of side max(D) + skin per dimension;
otherwise (d = 5 boxes are only ~5 diameters wide) every cell would neighbour every
other one, so a plain O(N^2) loop over pairs is both simpler and faster.

Kernels are Numba ``@njit(cache=True)`` loops over plain arrays, so the minimiser can
rebuild lists inside its own compiled loop. :func:`pair_table` turns a list into the
form the fast force kernels read (rows by i, fixed periodic image of each pair, 1/s_ij).

This module must not compute energies or forces: it only says which pairs to look at.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from jamming.packings.space import image_count, minimum_image_component

DEFAULT_SKIN = 0.3  # in units of the smallest diameter


# inlined into the O(N^2) loop (called, it cost the d = 5 build 1.3-1.4x)
@njit(inline="always", cache=True)
def _pair_close(positions, diameters, box_length, inverse_box, i, j, skin):
    d = positions.shape[1]
    r2 = 0.0
    for a in range(d):
        dx = minimum_image_component(positions[j, a] - positions[i, a], box_length, inverse_box)
        r2 += dx * dx
    cut = 0.5 * (diameters[i] + diameters[j]) + skin
    return r2 < cut * cut


@njit(cache=True)
def _grow(pairs, k, need):
    cap = pairs.shape[0]
    while cap < need:
        cap = 2 * cap + 16
    bigger = np.empty((cap, 2), dtype=np.int64)
    bigger[:k] = pairs[:k]
    return bigger


@njit(cache=True)
def _brute_force_pairs(positions, diameters, box_length, skin):
    n = positions.shape[0]
    inverse_box = 1.0 / box_length
    # one pass into a growable buffer (doubling), already sorted by (i, j)
    pairs = np.empty((8 * n + 16, 2), dtype=np.int64)
    k = 0
    for i in range(n):
        for j in range(i + 1, n):
            if _pair_close(positions, diameters, box_length, inverse_box, i, j, skin):
                if k >= pairs.shape[0]:
                    pairs = _grow(pairs, k, k + 1)
                pairs[k, 0] = i
                pairs[k, 1] = j
                k += 1
    return pairs[:k].copy()


@njit(cache=True)
def _cell_pairs(positions, diameters, box_length, skin, m):
    """Pairs via a cell list with m >= 3 cells per side (3^d neighbour cells each).

    One pass: for each i the partners j > i from its 3^d cells are gathered, sorted
    (insertion sort; a few dozen at most) and appended, so the list comes out sorted by
    (i, j) without a global sort and is independent of the cells.
    """
    n, d = positions.shape
    n_cells = m**d
    cell = np.empty(n, dtype=np.int64)
    # wrapped copy: the cells need positions in [0, L)
    xw = np.empty((n, d))
    inverse_box = 1.0 / box_length
    for i in range(n):
        c = 0
        stride = 1
        for a in range(d):
            x = positions[i, a] - box_length * np.floor(positions[i, a] / box_length)
            xw[i, a] = x
            ca = int(x / box_length * m)
            if ca >= m:
                ca = m - 1
            if ca < 0:
                ca = 0
            c += ca * stride
            stride *= m
        cell[i] = c
    # counting sort of particles by cell (stable: ascending i within a cell)
    start = np.zeros(n_cells + 1, dtype=np.int64)
    for i in range(n):
        start[cell[i] + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    fill = start[:n_cells].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        order[fill[cell[i]]] = i
        fill[cell[i]] += 1
    n_off = 3**d
    offsets = np.empty((n_off, d), dtype=np.int64)
    for o in range(n_off):
        rem = o
        for a in range(d):
            offsets[o, a] = rem % 3 - 1
            rem //= 3
    # the 3^d neighbour cells of every cell, once (not once per particle)
    around = np.empty((n_cells, n_off), dtype=np.int64)
    cc = np.empty(d, dtype=np.int64)
    for c in range(n_cells):
        rem = c
        for a in range(d):
            cc[a] = rem % m
            rem //= m
        for o in range(n_off):
            other = 0
            stride = 1
            for a in range(d):
                ca = cc[a] + offsets[o, a]
                if ca < 0:
                    ca += m
                elif ca >= m:
                    ca -= m
                other += ca * stride
                stride *= m
            around[c, o] = other
    pairs = np.empty((8 * n + 16, 2), dtype=np.int64)
    buf = np.empty(n, dtype=np.int64)
    k = 0
    for i in range(n):
        nb = 0
        ci = cell[i]
        for o in range(n_off):
            c = around[ci, o]
            # members of a cell are in ascending order: skip to the first j > i
            first = start[c]
            end = start[c + 1]
            while first < end and order[first] <= i:
                first += 1
            for q in range(first, end):
                j = order[q]
                cut = 0.5 * (diameters[i] + diameters[j]) + skin
                cut2 = cut * cut
                r2 = 0.0
                for a in range(d):
                    dx = minimum_image_component(xw[j, a] - xw[i, a], box_length, inverse_box)
                    r2 += dx * dx
                if r2 < cut2:
                    buf[nb] = j
                    nb += 1
        for p in range(1, nb):
            v = buf[p]
            r = p - 1
            while r >= 0 and buf[r] > v:
                buf[r + 1] = buf[r]
                r -= 1
            buf[r + 1] = v
        if k + nb > pairs.shape[0]:
            pairs = _grow(pairs, k, k + nb)
        for p in range(nb):
            pairs[k, 0] = i
            pairs[k, 1] = buf[p]
            k += 1
    return pairs[:k].copy()


@njit(cache=True)
def cells_per_side(diameters, box_length, skin):
    return int(box_length / (diameters.max() + skin))


@njit(cache=True)
def build_pairs(positions, diameters, box_length, skin):
    """All pairs (i < j, sorted) with minimum-image distance below s_ij + skin."""
    m = cells_per_side(diameters, box_length, skin)
    if m >= 3:
        return _cell_pairs(positions, diameters, box_length, skin, m)
    return _brute_force_pairs(positions, diameters, box_length, skin)


@njit(cache=True)
def pair_table(positions, diameters, box_length, pairs):
    """The Verlet list ``pairs`` (i < j) in the form the force kernels read.

    Returns ``(row_start, partner, image_shift, inverse_sigma)``: the partners of i are
    ``partner[row_start[i]:row_start[i + 1]]``, nearest (in r / s_ij) first (uint32:
    unsigned indices spare Numba its negative-index checks), ``image_shift[q * d + a]``
    is the multiple of L that makes ``x_j - x_i + shift`` the minimum image at build
    time, and ``inverse_sigma`` is 2 / (D_i + D_j). The shift stays the minimum image
    while no pair separation changes by more than L/2 - (s_ij + skin), i.e. for the
    Verlet list's lifetime when L > 2 (max s_ij + 2 skin); positions must not be
    re-wrapped while the table is used. The table depends on the set of pairs only,
    not on their order.
    """
    n, d = positions.shape
    m = pairs.shape[0]
    row_start = np.zeros(n + 1, dtype=np.uint32)
    for q in range(m):
        row_start[min(pairs[q, 0], pairs[q, 1]) + 1] += 1
    for i in range(n):
        row_start[i + 1] += row_start[i]
    fill = np.empty(n, dtype=np.int64)
    for i in range(n):
        fill[i] = row_start[i]
    partner = np.empty(m, dtype=np.uint32)
    image_shift = np.empty(m * d)
    inverse_sigma = np.empty(m)
    gap = np.empty(m)  # (r / s_ij)^2 at build time, the sort key within a row
    shift = np.empty(d)
    inverse_box = 1.0 / box_length
    for q in range(m):
        i = min(pairs[q, 0], pairs[q, 1])
        j = max(pairs[q, 0], pairs[q, 1])
        r2 = 0.0
        for a in range(d):
            t = positions[j, a] - positions[i, a]
            shift[a] = -box_length * image_count(t, inverse_box)
            r2 += (t + shift[a]) ** 2
        w = 2.0 / (diameters[i] + diameters[j])
        key = r2 * w * w
        # insertion sort by r / s_ij (ties by j): the pairs in contact come first in each
        # row, so the force kernel's contact test mispredicts about once per row instead
        # of at random
        lo = np.int64(row_start[i])
        k = fill[i]
        fill[i] += 1
        while k > lo and (gap[k - 1] > key or (gap[k - 1] == key and partner[k - 1] > j)):
            gap[k] = gap[k - 1]
            partner[k] = partner[k - 1]
            inverse_sigma[k] = inverse_sigma[k - 1]
            for a in range(d):
                image_shift[k * d + a] = image_shift[(k - 1) * d + a]
            k -= 1
        gap[k] = key
        partner[k] = j
        inverse_sigma[k] = w
        for a in range(d):
            image_shift[k * d + a] = shift[a]
    return row_start, partner, image_shift, inverse_sigma


@njit(cache=True)
def two_largest_displacements_sq(positions, reference):
    """The two largest squared displacements of single particles (largest first).

    Their square roots summed bound how far any pair's separation has changed since
    ``reference``: a Verlet list with this skin stays complete while that is < skin
    (a weaker condition than the largest alone < skin / 2).
    """
    n, d = positions.shape
    first = 0.0
    second = 0.0
    for i in range(n):
        s = 0.0
        for a in range(d):
            dx = positions[i, a] - reference[i, a]
            s += dx * dx
        if s > second:
            if s > first:
                second = first
                first = s
            else:
                second = s
    return first, second


def verlet_pairs(positions, diameters, box_length, skin: float | None = None) -> np.ndarray:
    """Verlet list (n_pairs, 2) int64 with i < j; skin defaults to 0.3 smallest diameters."""
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    diameters = np.ascontiguousarray(diameters, dtype=np.float64)
    if positions.ndim != 2 or not 2 <= positions.shape[1] <= 8:
        raise ValueError(f"positions must be (N, d) with 2 <= d <= 8, got shape {positions.shape}")
    if skin is None:
        skin = DEFAULT_SKIN * float(diameters.min())
    if skin < 0:
        raise ValueError(f"skin must be >= 0, got {skin!r}")
    return build_pairs(positions, diameters, float(box_length), float(skin))
