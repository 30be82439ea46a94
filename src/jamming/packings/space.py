"""The periodic box: the one minimum-image rule of the package.

A separation component t in a box of side L is wrapped to its minimum image

    t - L * floor(t / L + 0.5),  which lies in [-L/2, L/2),

computed as ``floor(t * (1 / L) + 0.5)`` with the inverse taken once per box (a
multiplication in the pair loops instead of a division). Every stage that needs a
minimum image calls this module, so that "the nearest image" means one thing
everywhere: the NumPy functions for arrays (any float dtype, longdouble included),
the Numba scalar helpers inside compiled kernels. The scalar helpers are inlined into
their callers at Numba IR level (``inline="always"``): a called helper made the O(N^2)
Verlet build in d = 5 1.5x slower. Inlined, the compiled code is the arithmetic it
replaced, and the packings are bitwise those of the hand-written minimum images.

The two ways of rounding t / L to an integer (this one and round-half-to-even) differ
only where |t| is an odd multiple of L/2, a separation at which no pair interacts
(box side > 2 largest diameters): the choice never changes a force or a contact.

This module must not know about particles, diameters or contacts.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["image_count", "minimum_image", "minimum_image_component", "nearest_image"]


def nearest_image(separations, box_length) -> np.ndarray:
    """The number of boxes n (as floats) with separations - n L the minimum image."""
    separations = np.asarray(separations)
    return np.floor(separations * (1 / box_length) + 0.5)


def minimum_image(separations, box_length) -> np.ndarray:
    """Wrap separation vectors into [-L/2, L/2) in every component (vectorised)."""
    separations = np.asarray(separations)
    return separations - box_length * nearest_image(separations, box_length)


@njit(inline="always", cache=True)
def image_count(t, inverse_box):
    """Scalar :func:`nearest_image` for compiled kernels: floor(t / L + 0.5) from 1 / L."""
    return np.floor(t * inverse_box + 0.5)


@njit(inline="always", cache=True)
def minimum_image_component(t, box_length, inverse_box):
    """Scalar :func:`minimum_image` of one component for compiled kernels (1 / L given)."""
    return t - box_length * np.floor(t * inverse_box + 0.5)
