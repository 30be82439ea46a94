"""The model's fixed numbers: species, packing fractions near jamming, ball volumes.

One place for the conventions of docs/science.md section 1 that more than one stage
needs (the ladder's start, the config's box check, the cost model). Pure arithmetic;
nothing here reads files or depends on a stage.
"""

from __future__ import annotations

import math

import numpy as np

# Packing fractions near jamming (docs/science.md section 2), used to size the box.
PHI_JAMMING = {2: 0.84, 3: 0.64, 4: 0.46, 5: 0.31, 6: 0.20, 7: 0.13, 8: 0.078}

# The random start of a ladder sits at phi = START_ABOVE_JAMMING phi_J.
START_ABOVE_JAMMING = 1.03

# 2D is a 50:50 bidisperse mixture of diameters 1 and 1.4; d >= 3 is monodisperse.
BIDISPERSE_RATIO = 1.4


def unit_ball_volume(d: int) -> float:
    """Volume of the d-ball of radius 1."""
    return math.pi ** (d / 2) / math.gamma(d / 2 + 1)


def base_diameters(d: int, n: int) -> np.ndarray:
    """Unscaled diameters: 50:50 of 1 and 1.4 in 2D (small first), 1 for d >= 3."""
    if d == 2:
        return np.where(np.arange(n) < n // 2, 1.0, BIDISPERSE_RATIO)
    return np.ones(n)


def largest_diameter(d: int) -> float:
    """The largest unscaled diameter of the species of dimension d."""
    return BIDISPERSE_RATIO if d == 2 else 1.0


def base_box_length(d: int, n: int) -> float:
    """Box side that puts the unscaled diameters at phi_J."""
    vp = unit_ball_volume(d) * np.mean((0.5 * base_diameters(d, n)) ** d)
    return float((n * vp / PHI_JAMMING[d]) ** (1.0 / d))


# A lower bound of dP/dphi of the harmonic packings above jamming: the default scene's
# series give P / (phi - phi_J) = 0.83-1.03 at P = 0.316 over d = 2..5, so
# phi(P) <= phi_J + P / PRESSURE_SLOPE_BOUND.
PRESSURE_SLOPE_BOUND = 0.8


def diameter_growth(d: int, P: float = 0.0) -> float:
    """An upper bound of the diameters at pressure P over the unscaled ones (at phi_J).

    They grow as (phi / phi_J)^(1/d) with phi <= phi_J + P / PRESSURE_SLOPE_BOUND; at
    the ladder's start at least START_ABOVE_JAMMING (more than the start's 1.03^(1/d):
    a random start that does not jam is compressed further).
    """
    grown = (1.0 + P / (PRESSURE_SLOPE_BOUND * PHI_JAMMING[d])) ** (1.0 / d)
    return max(START_ABOVE_JAMMING, grown)


def box_is_wide_enough(d: int, n: int, P_max: float = 0.0) -> bool:
    """Whether N particles leave a box wider than twice the largest diameter, at the
    ladder's start and at its top pressure ``P_max`` (:func:`diameter_growth`).

    Below that a particle can overlap two periodic images of one partner, which the
    minimum-image model of the pair potential cannot represent.
    """
    return base_box_length(d, n) > 2 * largest_diameter(d) * diameter_growth(d, P_max)


def smallest_n(d: int, P_max: float = 0.0) -> int:
    """The smallest N with :func:`box_is_wide_enough` up to ``P_max`` (and N >= d + 2)."""
    n = d + 2
    while not box_is_wide_enough(d, n, P_max):
        n += 1
    return n
