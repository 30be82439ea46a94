"""FIRE 2.0, the first stage of every minimisation: one Numba kernel per dimension.

FIRE 2.0 (Guenole et al., Comput. Mater. Sci. 175, 109584 (2020)) with the LAMMPS
defaults: delay 20, dt growth 1.1, shrink 0.5, alpha0 0.25, alpha shrink 0.99,
dt_min = 0.02 dt_0, half step back on P = F.v <= 0, semi-implicit Euler, max step dmax;
but dt_max = 3 dt_0, not 10: with dt_0 = 0.1 diameters (sqrt(3/d) in d > 3) a 10x
dt_max exceeds the stability limit of the stiffest contacts, and near jamming that made
FIRE 10-30x slower in our measurements. The Verlet list and pair table are rebuilt
inside the kernel (forces from :func:`jamming.packings.potential.table_forces`); FIRE
runs to a loose relative residual, and :mod:`jamming.packings.newton` polishes from there.

This module must not change the density, polish in extended precision or decide
when a minimisation has failed (:mod:`jamming.packings.minimize` does).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jamming.packings.neighbors import build_pairs, pair_table, two_largest_displacements_sq
from jamming.packings.potential import compile_per_dimension, table_forces

__all__ = ["FIRE_KERNELS", "FireParameters", "fire", "fire_kernel", "spatial_order"]


@dataclass(frozen=True)
class FireParameters:
    """FIRE 2.0 settings; times in units of the smallest diameter (mass 1, eps 1)."""

    dt0: float = 0.1
    dt_max_factor: float = 3.0  # LAMMPS uses 10; above ~3 the steps pass the stability limit
    dt_min_factor: float = 0.02
    dmax: float = 0.1
    n_delay: int = 20
    f_inc: float = 1.1
    f_dec: float = 0.5
    alpha0: float = 0.25
    f_alpha: float = 0.99
    n_negative_max: int = 2000


def _make_fire_kernel(dim: int):
    """The FIRE 2.0 kernel for positions of exactly ``dim`` components.

    Compiled once per dimension (like jamming.packings.potential.table_forces), so that the
    loops over components unroll: the passes over the N d arrays were otherwise a
    quarter of an iteration, each bound by one long floating-point add chain. The sums
    over F and v that FIRE needs come out of the force kernel itself.
    """

    def fire_kernel_dim(
        x,
        diameters,
        box_length,
        skin,
        tolerance,
        max_iter,
        dt0,
        dt_max,
        dt_min,
        dmax,
        n_delay,
        f_inc,
        f_dec,
        alpha0,
        f_alpha,
        n_negative_max,
        energy_floor,
        minimum_image_each_step,
    ):
        n = x.shape[0]
        v = np.zeros_like(x)
        forces = np.empty_like(x)
        xf = x.reshape(n * dim)
        vf = v.reshape(n * dim)
        forces_flat = forces.reshape(n * dim)
        pairs = build_pairs(x, diameters, box_length, skin)
        row_start, partner, image_shift, inverse_sigma = pair_table(x, diameters, box_length, pairs)
        list_builds = 1
        xref = xf.copy()
        image_box = box_length if minimum_image_each_step else 0.0
        energy, fsum, n_c, fmax_sq, ff, power, vv = table_forces(
            x, row_start, partner, image_shift, inverse_sigma, forces, v, image_box
        )
        pair_evals = pairs.shape[0]
        dt = dt0
        alpha = alpha0
        n_pos = 0
        n_neg = 0
        status = 1
        residual = np.inf
        it = 0
        while True:
            if n_c == 0 or energy < energy_floor:
                status = 2
                residual = 0.0
                break
            # max |F_i|^2, P = F.v, F.F and v.v came with the forces
            residual = np.sqrt(fmax_sq) / (fsum / n_c)
            if residual <= tolerance:
                status = 0
                break
            if it >= max_iter:
                status = 1
                break
            if power > 0.0:
                n_pos += 1
                n_neg = 0
                if n_pos > n_delay:
                    dt = min(dt * f_inc, dt_max)
                    alpha *= f_alpha
            else:
                n_pos = 0
                n_neg += 1
                if n_neg > n_negative_max:
                    status = 3
                    break
                if it >= n_delay:
                    if dt * f_dec >= dt_min:
                        dt *= f_dec
                    alpha = alpha0
                for k in range(n * dim):
                    xf[k] -= 0.5 * dt * vf[k]
                    vf[k] = 0.0
            # v <- v + dt F, then (P > 0) v <- (1 - alpha) v + alpha |v|/|F| F, in one pass;
            # |v + dt F|^2 = v.v + 2 dt P + dt^2 F.F (all terms >= 0 when P > 0)
            keep = 1.0
            mix = 0.0
            if power > 0.0 and ff > 0.0:
                vv_new = vv + 2.0 * dt * power + dt * dt * ff
                keep = 1.0 - alpha
                mix = alpha * np.sqrt(vv_new / ff)
            # mix and move in one pass with the full step dt; when that moves some particle
            # further than dmax (early on only) all are taken back to step dmax / vmax
            vmax_sq = 0.0
            disp_sq = 0.0  # the largest squared displacement since the Verlet build
            disp2_sq = 0.0  # the second largest
            for i in range(n):
                s2 = 0.0
                m2 = 0.0
                for a in range(dim):
                    k = i * dim + a
                    w = keep * (vf[k] + dt * forces_flat[k]) + mix * forces_flat[k]
                    vf[k] = w
                    s2 += w * w
                    xa = xf[k] + dt * w
                    xf[k] = xa
                    dx = xa - xref[k]
                    m2 += dx * dx
                if s2 > vmax_sq:
                    vmax_sq = s2
                if m2 > disp2_sq:
                    if m2 > disp_sq:
                        disp2_sq = disp_sq
                        disp_sq = m2
                    else:
                        disp2_sq = m2
            vmax = np.sqrt(vmax_sq)
            if vmax * dt > dmax:
                back = dt - dmax / vmax
                for k in range(n * dim):
                    xf[k] -= back * vf[k]
                disp_sq, disp2_sq = two_largest_displacements_sq(x, xref.reshape(n, dim))
            # a pair's separation has changed by at most the sum of its two particles'
            # displacements, so the list holds while the two largest add up to < skin
            if np.sqrt(disp_sq) + np.sqrt(disp2_sq) > skin:
                pairs = build_pairs(x, diameters, box_length, skin)
                row_start, partner, image_shift, inverse_sigma = pair_table(
                    x, diameters, box_length, pairs
                )
                list_builds += 1
                xref[:] = xf
            energy, fsum, n_c, fmax_sq, ff, power, vv = table_forces(
                x, row_start, partner, image_shift, inverse_sigma, forces, v, image_box
            )
            pair_evals += pairs.shape[0]
            it += 1
        return it, status, residual, energy, pair_evals, list_builds

    return compile_per_dimension(fire_kernel_dim, dim)


FIRE_KERNELS = {dim: _make_fire_kernel(dim) for dim in range(2, 9)}


def fire_kernel(x, *args):
    """FIRE 2.0 in place on x (C-ordered (N, d), 2 <= d <= 8; never re-wrapped, as the
    pair table's image shifts need).

    Arguments after x: diameters, box_length, skin, tolerance, max_iter, dt0, dt_max,
    dt_min, dmax, n_delay, f_inc, f_dec, alpha0, f_alpha, n_negative_max, energy_floor,
    minimum_image_each_step (for boxes too narrow for a fixed image per pair over a
    Verlet list's lifetime, L < 2 (max D + 2 skin): each evaluation then finds every
    pair's minimum image afresh).
    Returns (iterations, status, residual, energy, pair_evals, list_builds); status:
    0 converged, 1 out of iterations, 2 unjammed (energy below floor), 3 stuck; residual:
    max |F_i| over all particles / mean contact force.
    """
    return FIRE_KERNELS[x.shape[1]](x, *args)


def fire(
    positions,
    diameters,
    box_length,
    tolerance: float,
    max_iterations: int,
    params: FireParameters = FireParameters(),
    skin: float = 0.3,
):
    """Run FIRE 2.0 on a copy; returns (positions, iterations, status, residual, pair_evals)."""
    x = np.array(positions, dtype=np.float64, order="C", copy=True)
    diameters = np.ascontiguousarray(diameters, dtype=np.float64)
    # Work in a spatial (cell) order so that the neighbours of i sit near i in memory:
    # for N d * 16 bytes beyond L1 the random order made the pair loop ~3x slower.
    order = spatial_order(x, diameters, float(box_length))
    inverse = np.empty_like(order)
    inverse[order] = np.arange(len(order))
    x = np.ascontiguousarray(x[order])
    diameters = np.ascontiguousarray(diameters[order])
    dmin = float(diameters.min())
    # highest frequency ~ sqrt(k z), z ~ 2d: keep dt_max below the stability limit
    dt0 = params.dt0 * dmin * min(1.0, (3.0 / x.shape[1]) ** 0.5)
    n = x.shape[0]
    skin = skin * dmin
    minimum_image_each_step = float(box_length) < 2.0 * (float(diameters.max()) + 2.0 * skin)
    it, status, residual, energy, pair_evals, _ = fire_kernel(
        x,
        diameters,
        float(box_length),
        skin,
        float(tolerance),
        int(max_iterations),
        dt0,
        params.dt_max_factor * dt0,
        params.dt_min_factor * dt0,
        params.dmax * dmin,
        params.n_delay,
        params.f_inc,
        params.f_dec,
        params.alpha0,
        params.f_alpha,
        params.n_negative_max,
        n * 1e-28,
        minimum_image_each_step,
    )
    return np.ascontiguousarray(x[inverse]), int(it), int(status), float(residual), int(pair_evals)


def spatial_order(positions, diameters, box_length) -> np.ndarray:
    """Permutation sorting particles by the cell (side ~ largest diameter) they are in."""
    n, d = positions.shape
    m = max(1, int(box_length / float(diameters.max())))
    cells = np.floor(np.mod(positions, box_length) / box_length * m).astype(np.int64)
    np.clip(cells, 0, m - 1, out=cells)
    key = np.zeros(n, dtype=np.int64)
    for a in range(d):
        key = key * m + cells[:, a]
    return np.argsort(key, kind="stable")
