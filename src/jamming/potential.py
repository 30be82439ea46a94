"""Harmonic soft-sphere energy, forces, pressure and Hessian in a periodic box.

Two unit conventions, one switch (SCIENCE.md section 1):

- ``"paper"`` (Corwin lab, the paper's P): U = sum_pairs (1 - r/s)^2,
  f = (2/s)(1 - r/s), P = Vp/(d V) * sum f r with Vp the mean particle volume of the
  actual diameters; P does not depend on the length unit.
- ``"ohern"`` (O'Hern et al. 2003, jax-md, the Goodrich fixtures): U = sum (1/2)(1 - r/s)^2,
  f = (1/s)(1 - r/s), p = sum f r/(d V).  So P_paper = 2 Vp p_ohern.

s = (D_i + D_j)/2, minimum-image separations. The Numba kernels work on a pair list
from :mod:`jamming.neighbors` and always compute the paper convention; the public
functions convert.

This module must not move particles or decide what a rattler is.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from numba import njit

from jamming.neighbors import build_pairs

CONVENTIONS = ("paper", "ohern")


def _check_convention(convention: str) -> None:
    if convention not in CONVENTIONS:
        raise ValueError(f"convention must be one of {CONVENTIONS}, got {convention!r}")


def unit_ball_volume(d: int) -> float:
    return math.pi ** (d / 2) / math.gamma(d / 2 + 1)


def mean_particle_volume(diameters, d: int) -> float:
    """Vp = mean over particles of the volume of a d-ball of diameter D_i."""
    diameters = np.asarray(diameters, dtype=np.float64)
    return float(unit_ball_volume(d) * np.mean((0.5 * diameters) ** d))


def packing_fraction(diameters, box_length: float, d: int) -> float:
    return float(len(diameters) * mean_particle_volume(diameters, d) / float(box_length) ** d)


@njit(cache=True)
def harmonic_forces(positions, diameters, box_length, pairs, forces):
    """Paper convention. Fills ``forces`` (N, d); returns (U, sum f r, sum f, n_contacts)."""
    n, d = positions.shape
    for i in range(n):
        for a in range(d):
            forces[i, a] = 0.0
    inverse_box = 1.0 / box_length
    energy = 0.0
    virial = 0.0
    fsum = 0.0
    n_contacts = 0
    dx = np.empty(d)
    for q in range(pairs.shape[0]):
        i = pairs[q, 0]
        j = pairs[q, 1]
        s = 0.5 * (diameters[i] + diameters[j])
        r2 = 0.0
        for a in range(d):
            t = positions[j, a] - positions[i, a]
            t -= box_length * np.floor(t * inverse_box + 0.5)
            dx[a] = t
            r2 += t * t
        if r2 >= s * s:
            continue
        r = np.sqrt(r2)
        overlap = 1.0 - r / s
        f = 2.0 * overlap / s
        energy += overlap * overlap
        virial += f * r
        fsum += f
        n_contacts += 1
        c = f / r
        for a in range(d):
            forces[j, a] += c * dx[a]
            forces[i, a] -= c * dx[a]
    return energy, virial, fsum, n_contacts


@njit(cache=True)
def harmonic_energy(positions, diameters, box_length, pairs):
    """Paper convention energy and virial sum f r, without forces."""
    d = positions.shape[1]
    energy = 0.0
    virial = 0.0
    for q in range(pairs.shape[0]):
        i = pairs[q, 0]
        j = pairs[q, 1]
        s = 0.5 * (diameters[i] + diameters[j])
        r2 = 0.0
        for a in range(d):
            dx = positions[j, a] - positions[i, a]
            dx -= box_length * np.floor(dx / box_length + 0.5)
            r2 += dx * dx
        if r2 >= s * s:
            continue
        r = np.sqrt(r2)
        overlap = 1.0 - r / s
        energy += overlap * overlap
        virial += 2.0 * overlap / s * r
    return energy, virial


@njit(cache=True)
def hessian_blocks(positions, diameters, box_length, pairs, all_pairs=False, gauss_newton=False):
    """COO triplets of the paper-convention Hessian (duplicates to be summed).

    Only overlapping pairs count, unless ``all_pairs`` (a fixed network in which a pair
    may also be stretched, as Newton's active set allows). ``gauss_newton`` drops the
    stress term -(f/r)(I - n n^T), keeping the positive k n n^T part only.
    """
    n, d = positions.shape
    n_c = 0
    for q in range(pairs.shape[0]):
        i = pairs[q, 0]
        j = pairs[q, 1]
        s = 0.5 * (diameters[i] + diameters[j])
        r2 = 0.0
        for a in range(d):
            dx = positions[j, a] - positions[i, a]
            dx -= box_length * np.floor(dx / box_length + 0.5)
            r2 += dx * dx
        if all_pairs or r2 < s * s:
            n_c += 1
    size = n_c * 4 * d * d
    rows = np.empty(size, dtype=np.int64)
    cols = np.empty(size, dtype=np.int64)
    vals = np.empty(size, dtype=np.float64)
    nvec = np.empty(d)
    k = 0
    for q in range(pairs.shape[0]):
        i = pairs[q, 0]
        j = pairs[q, 1]
        s = 0.5 * (diameters[i] + diameters[j])
        r2 = 0.0
        for a in range(d):
            dx = positions[j, a] - positions[i, a]
            dx -= box_length * np.floor(dx / box_length + 0.5)
            nvec[a] = dx
            r2 += dx * dx
        if r2 >= s * s and not all_pairs:
            continue
        r = np.sqrt(r2)
        for a in range(d):
            nvec[a] /= r
        stiffness = 2.0 / (s * s)  # d^2U/dr^2
        tension = -2.0 * (1.0 - r / s) / s / r  # (dU/dr)/r = -f/r
        if gauss_newton:
            tension = 0.0
        for a in range(d):
            for b in range(d):
                block = (stiffness - tension) * nvec[a] * nvec[b]
                if a == b:
                    block += tension
                # rows/cols of particle blocks (i,i), (j,j), (i,j), (j,i)
                rows[k] = i * d + a
                cols[k] = i * d + b
                vals[k] = block
                rows[k + 1] = j * d + a
                cols[k + 1] = j * d + b
                vals[k + 1] = block
                rows[k + 2] = i * d + a
                cols[k + 2] = j * d + b
                vals[k + 2] = -block
                rows[k + 3] = j * d + a
                cols[k + 3] = i * d + b
                vals[k + 3] = -block
                k += 4
    return rows, cols, vals


def _prepare(positions, diameters, box_length):
    from jamming.contacts import validate_packing

    positions, diameters, box_length = validate_packing(positions, diameters, box_length)
    return np.ascontiguousarray(positions), np.ascontiguousarray(diameters), box_length


def _all_contact_pairs(positions, diameters, box_length):
    return build_pairs(positions, diameters, box_length, 0.0)


def energy_and_forces(positions, diameters, box_length, convention: str = "paper"):
    """(U, forces (N, d)) in the chosen convention; forces = -dU/dx."""
    _check_convention(convention)
    positions, diameters, box_length = _prepare(positions, diameters, box_length)
    forces = np.empty_like(positions)
    energy, _, _, _ = harmonic_forces(
        positions, diameters, box_length, _all_contact_pairs(positions, diameters, box_length), forces
    )
    if convention == "ohern":
        return 0.5 * energy, 0.5 * forces
    return energy, forces


def pressure_from_virial(virial: float, diameters, box_length: float, d: int, convention: str) -> float:
    """P from the paper-convention sum f r (paper), or p_ohern (ohern)."""
    volume = float(box_length) ** d
    if convention == "ohern":
        return 0.5 * virial / (d * volume)
    return mean_particle_volume(diameters, d) * virial / (d * volume)


def energy_and_pressure(positions, diameters, box_length, convention: str = "paper") -> tuple[float, float]:
    """(energy, pressure) of a packing: (U, P) for "paper", (U_ohern, p_ohern) for "ohern"."""
    _check_convention(convention)
    positions, diameters, box_length = _prepare(positions, diameters, box_length)
    d = positions.shape[1]
    energy, virial = harmonic_energy(
        positions, diameters, box_length, _all_contact_pairs(positions, diameters, box_length)
    )
    if convention == "ohern":
        energy *= 0.5
    return float(energy), pressure_from_virial(virial, diameters, box_length, d, convention)


def hessian(positions, diameters, box_length, convention: str = "paper") -> sp.csr_matrix:
    """Sparse (N d) x (N d) Hessian d^2U/dx dx of the contact network."""
    _check_convention(convention)
    positions, diameters, box_length = _prepare(positions, diameters, box_length)
    n, d = positions.shape
    rows, cols, vals = hessian_blocks(
        positions, diameters, box_length, _all_contact_pairs(positions, diameters, box_length)
    )
    if convention == "ohern":
        vals = 0.5 * vals
    return sp.csr_matrix((vals, (rows, cols)), shape=(n * d, n * d))
