"""Harmonic soft-sphere energy, forces, pressure and Hessian in a periodic box.

Two unit conventions, one switch (docs/science.md section 1):

- ``"paper"`` (Corwin lab, the paper's P): U = sum_pairs (1 - r/s)^2,
  f = (2/s)(1 - r/s), P = Vp/(d V) * sum f r with Vp the mean particle volume of the
  actual diameters; P does not depend on the length unit.
- ``"ohern"`` (O'Hern et al. 2003, jax-md, the Goodrich fixtures): U = sum (1/2)(1 - r/s)^2,
  f = (1/s)(1 - r/s), p = sum f r/(d V).  So P_paper = 2 Vp p_ohern.

s = (D_i + D_j)/2, minimum-image separations. The Numba kernels work on a pair list
from :mod:`jamming.packings.neighbors` and always compute the paper convention; the public
functions convert. :func:`table_forces` is the minimiser's hot loop: the same forces
from a :func:`jamming.packings.neighbors.pair_table`, compiled once per dimension so that the
loops over the d components unroll into registers (1.7-4.4x faster than
:func:`harmonic_forces`, results/benchmarks/packings.csv).

This module must not move particles or decide what a rattler is.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import carray, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from jamming.constants import unit_ball_volume
from jamming.packings.neighbors import build_pairs
from jamming.packings.space import minimum_image_component

CONVENTIONS = ("paper", "ohern")


def _check_convention(convention: str) -> None:
    if convention not in CONVENTIONS:
        raise ValueError(f"convention must be one of {CONVENTIONS}, got {convention!r}")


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
            t = minimum_image_component(positions[j, a] - positions[i, a], box_length, inverse_box)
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


@intrinsic
def _stack_array(typingctx, size):
    """Pointer to ``size`` float64 on the stack; ``size`` must be a compile-time constant.

    A d-vector there, indexed by unrolled loops, is promoted to registers by LLVM; a
    heap array (np.empty) is not, and its loads and stores cost ~2x in the pair loop.
    """
    if not isinstance(size, types.IntegerLiteral):
        return None

    def codegen(context, builder, signature, args):
        count = context.get_constant(types.intp, size.literal_value)
        return cgutils.alloca_once(builder, context.get_value_type(types.float64), size=count)

    return types.CPointer(types.float64)(size), codegen


def _make_table_forces(dim: int):
    """harmonic_forces on a pair table, for positions of exactly ``dim`` components."""

    def table_forces_dim(x, row_start, partner, image_shift, inverse_sigma, forces, v, box_length):
        # x, forces, v: (N * dim) flat views of C-ordered (N, dim) arrays; v may be empty.
        # Rows run in ascending i and partners are j > i, so F_i is complete once row i
        # is done: the minimiser's sums over F and v are taken right there.
        # box_length > 0: minimum image afresh per evaluation instead of image_shift.
        n = row_start.shape[0] - 1
        with_velocities = v.shape[0] > 0
        minimum_image = box_length > 0.0
        inverse_box = 1.0 / box_length if minimum_image else 0.0
        for k in range(n * dim):
            forces[k] = 0.0
        energy = 0.0
        fsum = 0.0  # of overlap * w; the sum of f is twice that
        n_contacts = 0
        fmax_sq = 0.0
        ff = 0.0
        power = 0.0
        vv = 0.0
        xi = carray(_stack_array(dim), dim)
        fi = carray(_stack_array(dim), dim)
        dx = carray(_stack_array(dim), dim)
        for i in range(n):
            for a in range(dim):
                xi[a] = x[i * dim + a]
                fi[a] = 0.0
            for q in range(row_start[i], row_start[i + 1]):
                j = partner[q]
                r2 = 0.0
                if minimum_image:
                    for a in range(dim):
                        t = minimum_image_component(x[j * dim + a] - xi[a], box_length, inverse_box)
                        dx[a] = t
                        r2 += t * t
                else:
                    for a in range(dim):
                        t = x[j * dim + a] - xi[a] + image_shift[q * dim + a]
                        dx[a] = t
                        r2 += t * t
                w = inverse_sigma[q]
                if r2 * w * w >= 1.0:
                    continue
                # f / r = 2 w (1 / r - w): one product fewer than f * (1 / r), and the
                # same rounding class as overlap = 1 - r w (both cancel at small overlap)
                inverse_r = 1.0 / np.sqrt(r2)
                overlap = 1.0 - r2 * inverse_r * w
                energy += overlap * overlap
                fsum += overlap * w
                n_contacts += 1
                c = 2.0 * w * (inverse_r - w)
                for a in range(dim):
                    g = c * dx[a]
                    forces[j * dim + a] += g
                    fi[a] -= g
            s2 = 0.0
            for a in range(dim):
                fa = forces[i * dim + a] + fi[a]
                forces[i * dim + a] = fa
                s2 += fa * fa
            if with_velocities:
                p = 0.0
                w2 = 0.0
                for a in range(dim):
                    va = v[i * dim + a]
                    p += forces[i * dim + a] * va
                    w2 += va * va
                power += p
                vv += w2
            ff += s2
            if s2 > fmax_sq:
                fmax_sq = s2
        return energy, 2.0 * fsum, n_contacts, fmax_sq, ff, power, vv

    return compile_per_dimension(table_forces_dim, dim)


def compile_per_dimension(function, dim: int):
    """njit (cached, FMA) a kernel made for one dimension, under a name of its own.

    Closures of one factory share a qualified name, and Numba's symbol names then
    differ only by a per-process counter: a kernel loaded from the cache could link
    against another dimension's kernel compiled in this process under the same symbol
    (seen as FIRE going astray after a run in another d). A name per d rules that out.
    Only ``contract`` (FMA) of fast-math: ~1.7x in the pair loop, and without
    reassociation every sum keeps its order.
    """
    function.__name__ = f"{function.__name__}_{dim}"
    function.__qualname__ = (
        f"{function.__qualname__.split('.<locals>.')[0]}_{dim}.{function.__name__}"
    )
    return njit(cache=True, error_model="numpy", boundscheck=False, fastmath={"contract"})(function)


# one compiled kernel per dimension (module globals, so that Numba can cache callers)
_table_forces_2 = _make_table_forces(2)
_table_forces_3 = _make_table_forces(3)
_table_forces_4 = _make_table_forces(4)
_table_forces_5 = _make_table_forces(5)
_table_forces_6 = _make_table_forces(6)
_table_forces_7 = _make_table_forces(7)
_table_forces_8 = _make_table_forces(8)


@njit(cache=True)
def table_forces(
    positions, row_start, partner, image_shift, inverse_sigma, forces, velocities, box_length
):
    """harmonic_forces from a pair table (jamming.packings.neighbors.pair_table), 2 <= d <= 8.

    Fills ``forces`` (N, d); returns (U, sum f, n_contacts, max_i |F_i|^2, F.F, F.v,
    v.v), the last two 0 when ``velocities`` is empty (shape (0, d)). No virial: the
    minimiser does not need it (harmonic_forces has it).
    All arrays must be C-contiguous. ``box_length`` 0 uses the table's fixed images;
    > 0 finds each pair's minimum image afresh (boxes too narrow for fixed images) and
    does not read ``image_shift``.
    """
    n, d = positions.shape
    args = (
        positions.reshape(n * d),
        row_start,
        partner,
        image_shift,
        inverse_sigma,
        forces.reshape(n * d),
        velocities.reshape(velocities.shape[0] * d),
        box_length,
    )
    if d == 2:
        return _table_forces_2(*args)
    if d == 3:
        return _table_forces_3(*args)
    if d == 4:
        return _table_forces_4(*args)
    if d == 5:
        return _table_forces_5(*args)
    if d == 6:
        return _table_forces_6(*args)
    if d == 7:
        return _table_forces_7(*args)
    if d == 8:
        return _table_forces_8(*args)
    raise ValueError("table_forces: d must be between 2 and 8")


@njit(cache=True)
def harmonic_energy(positions, diameters, box_length, pairs):
    """Paper convention energy and virial sum f r, without forces."""
    d = positions.shape[1]
    inverse_box = 1.0 / box_length
    energy = 0.0
    virial = 0.0
    for q in range(pairs.shape[0]):
        i = pairs[q, 0]
        j = pairs[q, 1]
        s = 0.5 * (diameters[i] + diameters[j])
        r2 = 0.0
        for a in range(d):
            dx = minimum_image_component(positions[j, a] - positions[i, a], box_length, inverse_box)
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
    inverse_box = 1.0 / box_length
    n_c = 0
    for q in range(pairs.shape[0]):
        i = pairs[q, 0]
        j = pairs[q, 1]
        s = 0.5 * (diameters[i] + diameters[j])
        r2 = 0.0
        for a in range(d):
            dx = minimum_image_component(positions[j, a] - positions[i, a], box_length, inverse_box)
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
            dx = minimum_image_component(positions[j, a] - positions[i, a], box_length, inverse_box)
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
    from jamming.packings.contacts import validate_packing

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
        positions,
        diameters,
        box_length,
        _all_contact_pairs(positions, diameters, box_length),
        forces,
    )
    if convention == "ohern":
        return 0.5 * energy, 0.5 * forces
    return energy, forces


def pressure_from_virial(
    virial: float, diameters, box_length: float, d: int, convention: str
) -> float:
    """P from the paper-convention sum f r (paper), or p_ohern (ohern)."""
    volume = float(box_length) ** d
    if convention == "ohern":
        return 0.5 * virial / (d * volume)
    return mean_particle_volume(diameters, d) * virial / (d * volume)


def energy_and_pressure(
    positions, diameters, box_length, convention: str = "paper"
) -> tuple[float, float]:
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
