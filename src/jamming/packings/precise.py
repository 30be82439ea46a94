"""Pair overlaps and forces of a double-double packing, to full float64 relative precision.

Near jamming the overlap 1 - r/s of a contact is ~P, a tiny difference of two numbers
near 1: from float64 positions it carries an absolute error ~eps L/s (relative error
~1e-15 L/P), and from ``longdouble`` separations ~1e-19/P, which caps the residual of
force balance near 1e-10 at P ~ 1e-9. Here the difference is formed in double-double
arithmetic instead: positions are (hi, lo) pairs of float64, separations are exact
(TwoSum), r^2 is summed with exact products (Dekker's split), and s^2 - r^2 is formed
before any rounding, so

    overlap = (s^2 - r^2) / (s (s + r))

has float64 *relative* precision at any P. Forces f n are then float64 numbers with
relative error ~1e-16, so the net force on a particle, and with it the residual, is
resolved to ~1e-15 of a contact force whatever P is. What is left is the resolution of
the positions themselves, ~2^-104 L, which bounds the overlaps that can be told apart:
:func:`overlap_resolution`.

The kernels are plain loops (``cache=True``); ``tests/test_potential.py`` checks them
against an exact rational evaluation. This module must not decide which pairs form the
network or move particles (:mod:`jamming.packings.newton` does).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from jamming.packings.space import image_count

__all__ = ["DD_EPS", "accumulate_forces", "overlap_resolution", "pair_geometry"]

DD_EPS = 2.0**-104  # relative resolution of a double-double number
_SPLIT = 134217729.0  # 2^27 + 1, Dekker's splitter for float64


@njit(inline="always", cache=True)
def _two_sum(a, b):
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


@njit(inline="always", cache=True)
def _two_prod(a, b):
    p = a * b
    c = _SPLIT * a
    a_hi = c - (c - a)
    a_lo = a - a_hi
    c = _SPLIT * b
    b_hi = c - (c - b)
    b_lo = b - b_hi
    return p, ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo


@njit(cache=True)
def pair_geometry(hi, lo, diameters, box_length, pairs):
    """Per pair (i, j) of ``pairs``: (overlap 1 - r/s, r, unit normal i -> j (M, d)).

    Minimum image of the float64 part ``hi`` (|image| <= 1 box for positions near
    [0, L)); the overlap is accurate to float64 relative precision (module docstring),
    r and the normal to float64.
    """
    m = pairs.shape[0]
    d = hi.shape[1]
    overlap = np.empty(m)
    distance = np.empty(m)
    normal = np.empty((m, d))
    inverse_box = 1.0 / box_length
    sep = np.empty(d)
    for q in range(m):
        i = pairs[q, 0]
        j = pairs[q, 1]
        r2_hi = 0.0
        r2_lo = 0.0
        for a in range(d):
            s, e = _two_sum(hi[j, a], -hi[i, a])
            t = image_count(s, inverse_box) * box_length  # exact for |n| <= 1
            s2, e2 = _two_sum(s, -t)
            c = e + e2 + (lo[j, a] - lo[i, a])
            sep[a] = s2 + c
            p, pe = _two_prod(s2, s2)
            r2_hi, err = _two_sum(r2_hi, p)
            r2_lo += err + pe + 2.0 * s2 * c + c * c
        sigma = 0.5 * (diameters[i] + diameters[j])
        ss, ss_lo = _two_prod(sigma, sigma)
        diff, err = _two_sum(ss, -r2_hi)
        diff_lo = err + ss_lo - r2_lo
        r = np.sqrt(r2_hi + r2_lo)
        overlap[q] = (diff + diff_lo) / (sigma * (sigma + r))
        distance[q] = r
        for a in range(d):
            normal[q, a] = sep[a] / r
    return overlap, distance, normal


@njit(cache=True)
def accumulate_forces(n_particles, pairs, use, magnitude, normal):
    """Net forces (N, d): +f n on j and -f n on i for every pair with ``use`` set;
    ``magnitude`` holds f for those pairs, in the order they appear."""
    d = normal.shape[1]
    forces = np.zeros((n_particles, d))
    k = 0
    for q in range(pairs.shape[0]):
        if not use[q]:
            continue
        i = pairs[q, 0]
        j = pairs[q, 1]
        f = magnitude[k]
        k += 1
        for a in range(d):
            forces[j, a] += f * normal[q, a]
            forces[i, a] -= f * normal[q, a]
    return forces


def overlap_resolution(box_length: float, smallest_diameter: float) -> float:
    """The smallest overlap 1 - r/s that double-double positions resolve to 1 part in
    1e6: the error of an overlap is ~ DD_EPS L / s (the positions' resolution), so
    overlaps below ~1e6 DD_EPS L / s carry more than 1e-6 relative error."""
    return 1e6 * DD_EPS * float(box_length) / float(smallest_diameter)
