"""Energy minimisation of a soft-sphere packing: FIRE 2.0, then Newton polish.

FIRE 2.0 (Guenole et al., Comput. Mater. Sci. 175, 109584 (2020); LAMMPS defaults:
delay 20, dt growth 1.1, shrink 0.5, alpha0 0.25, alpha shrink 0.99, dt_min = 0.02 dt_0,
half step back on P = F.v <= 0, semi-implicit Euler, max step dmax; but dt_max = 3 dt_0,
not 10: with dt_0 = 0.1 diameters (sqrt(3/d) in d > 3) a 10x dt_max exceeds the
stability limit of the stiffest contacts, and near jamming that made FIRE 10-30x slower
in our measurements) runs in one Numba kernel per dimension, Verlet list and pair table
rebuilt inside (forces from jamming.packings.potential.table_forces), to a loose relative
residual. Newton polish then solves H dx = F on the sparse Hessian of the current
contact network (one stable particle pinned, so the d global translations are gone),
re-finds contacts after every step, and stops when

    residual = max |net force on a non-rattler| / mean contact force <= tolerance.

Why extended precision: near jamming forces are ~P while float64 positions are only
resolved to ~eps * L, so in float64 the residual cannot go below ~1e-15 L / P (1e-9 at
P = 1e-6). Newton therefore keeps positions as numpy ``longdouble`` (x86: 64-bit
mantissa) and evaluates forces there; the linear solves stay in float64 (iterative
refinement). The result is returned as float64 ``positions`` plus the float64
remainder ``positions_lo`` (positions + positions_lo is the extended-precision packing).

If Newton's contact set keeps changing (marginal contacts flicker, rearrangements),
FIRE is rerun with a 10x tighter tolerance and Newton retried; when all retries fail a
:class:`MinimizationError` reports the residual reached.

This module must not change the density or decide the target pressure.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit

from jamming.packings.contacts import stable_mask
from jamming.packings.neighbors import build_pairs, pair_table, two_largest_displacements_sq
from jamming.packings.potential import compile_per_dimension, harmonic_forces, hessian_blocks, table_forces

LONG = np.longdouble


class MinimizationError(RuntimeError):
    """A minimisation did not reach its residual within its budget."""

    def __init__(self, message: str, residual: float, fire_iterations: int, newton_iterations: int):
        super().__init__(message)
        self.residual = residual
        self.fire_iterations = fire_iterations
        self.newton_iterations = newton_iterations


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


@dataclass(frozen=True)
class MinimizeOptions:
    tolerance: float = 1e-10
    fire_tolerance: float = 1e-4
    max_fire_iterations: int = 2_000_000
    max_newton_iterations: int = 30
    max_contact_changes: int = 20
    fire_retries: int = 3
    newton_first_below: float = 1.0  # start with Newton when the start residual is below this
    newton_first_iterations: int = 5
    skin: float = 0.3
    fire: FireParameters = field(default_factory=FireParameters)


@dataclass(frozen=True)
class MinimizeResult:
    positions: np.ndarray  # float64, wrapped into [0, L)
    positions_lo: np.ndarray  # float64 remainder: positions + positions_lo in longdouble
    energy: float  # paper convention
    virial: float  # sum over contacts f r, paper convention
    residual: float
    n_stable: int
    jammed: bool
    fire_iterations: int
    newton_iterations: int
    pair_evaluations: int


@njit(cache=True)
def _max_force_sq(forces):
    best = 0.0
    n, d = forces.shape
    for i in range(n):
        s = 0.0
        for a in range(d):
            s += forces[i, a] * forces[i, a]
        if s > best:
            best = s
    return best


def _make_fire_kernel(dim: int):
    """The FIRE 2.0 kernel for positions of exactly ``dim`` components.

    Compiled once per dimension (like jamming.packings.potential.table_forces), so that the
    loops over components unroll: the passes over the N d arrays were otherwise a
    quarter of an iteration, each bound by one long floating-point add chain. The sums
    over F and v that FIRE needs come out of the force kernel itself.
    """

    def fire_kernel_dim(
        x, diameters, box_length, skin, tolerance, max_iter, dt0, dt_max, dt_min, dmax,
        n_delay, f_inc, f_dec, alpha0, f_alpha, n_negative_max, energy_floor, minimum_image_each_step,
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
                row_start, partner, image_shift, inverse_sigma = pair_table(x, diameters, box_length, pairs)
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


def fire(positions, diameters, box_length, tolerance: float, max_iterations: int,
         params: FireParameters = FireParameters(), skin: float = 0.3):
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
        x, diameters, float(box_length), skin, float(tolerance), int(max_iterations),
        dt0, params.dt_max_factor * dt0, params.dt_min_factor * dt0, params.dmax * dmin,
        params.n_delay, params.f_inc, params.f_dec, params.alpha0, params.f_alpha,
        params.n_negative_max, n * 1e-28, minimum_image_each_step,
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


# --- extended-precision forces on a fixed candidate pair list (Newton polish) ---------
#
# Positions are double-double pairs (hi, lo) of float64. Separations are formed exactly
# (TwoSum) before rounding to longdouble, so their error is ~1e-19 of a diameter however
# wide the box is; forces, overlaps and residuals are then evaluated in longdouble.


def _two_diff(a, b):
    s = a - b
    bb = s - a
    return s, (a - (s - bb)) - (b + bb)


def dd_add(hi, lo, v):
    """(hi, lo) + v for float64 arrays, renormalised."""
    s = hi + v
    bb = s - hi
    e = (hi - (s - bb)) + (v - bb) + lo
    h = s + e
    return h, e - (h - s)


def separations(hi, lo, box_length, pairs) -> np.ndarray:
    """Minimum-image r_j - r_i in longdouble from double-double positions."""
    i, j = pairs[:, 0], pairs[:, 1]
    s, e = _two_diff(hi[j], hi[i])
    t = np.floor(s / box_length + 0.5) * box_length  # |n| <= 1 for positions near [0, L): exact
    s2, e2 = _two_diff(s, t)
    return s2.astype(LONG) + (e + e2 + (lo[j] - lo[i])).astype(LONG)


@dataclass
class _State:
    forces: np.ndarray  # (N, d) longdouble, from the pairs in ``pairs``
    pairs: np.ndarray  # the network the forces come from
    mask: np.ndarray  # that network as a mask over the candidate pairs
    contacts: np.ndarray  # the pairs that actually overlap (r < s)
    stable: np.ndarray  # (N,) bool, from ``contacts``
    stable_key: bytes  # identity of the contact set among stable particles
    residual: float  # max |F| on stable / mean stable contact force
    norm: float  # 2-norm of all net forces (line-search merit)
    energy: float
    virial: float
    tension_max: float = 0.0  # largest |f|/r in the network


def _state(hi, lo, diameters, box_length, candidates, active=None) -> _State:
    """Forces from the ``active`` pairs (stretched ones pull; default: overlapping ones)."""
    n, d = hi.shape
    sep = separations(hi, lo, box_length, candidates)
    r = np.sqrt(np.einsum("ij,ij->i", sep, sep))
    s = LONG(0.5) * (diameters[candidates[:, 0]].astype(LONG) + diameters[candidates[:, 1]].astype(LONG))
    touching = r < s
    use = touching if active is None else active
    overlap = 1 - r[use] / s[use]
    f = 2 * overlap / s[use]
    forces = np.zeros((n, d), dtype=LONG)
    fv = (f / r[use])[:, None] * sep[use]
    network = candidates[use]
    np.add.at(forces, network[:, 1], fv)
    np.add.at(forces, network[:, 0], -fv)
    contacts = candidates[touching]
    # Stability and residual refer to the network the forces come from (for the true
    # state, active=None, that is the set of overlapping pairs).
    stable = stable_mask(n, d, network)
    among = stable[network[:, 0]] & stable[network[:, 1]]
    if among.any():
        net = np.sqrt(np.einsum("ij,ij->i", forces[stable], forces[stable]))
        residual = float(net.max()) / float(np.mean(np.abs(f[among])))
    else:
        residual = np.inf
    norm = float(np.sqrt(np.sum(forces * forces)))
    return _State(
        forces, network, use, contacts, stable, network[among].tobytes(), residual, norm,
        float(np.sum(overlap * overlap)), float(np.sum(f * r[use])),
        float(np.max(np.abs(f) / r[use])) if len(f) else 0.0,
    )


def _factor(hi, diameters, box_length, state: _State):
    """Sparse LU of the Hessian of the network of ``state``, one stable particle pinned."""
    n, d = hi.shape
    stable = stable_mask(n, d, state.pairs)
    # Pairs that involve a rattler get only their positive part k n n^T (Gauss-Newton):
    # with its negative stress term a rattler's block is indefinite, and Newton would
    # push it sideways instead of out of the contact.
    inner = stable[state.pairs[:, 0]] & stable[state.pairs[:, 1]]
    rows, cols, vals = hessian_blocks(hi, diameters, float(box_length), state.pairs[inner], True)
    r2, c2, v2 = hessian_blocks(hi, diameters, float(box_length), state.pairs[~inner], True, True)
    hess = sp.csr_matrix(
        (np.concatenate([vals, v2]), (np.concatenate([rows, r2]), np.concatenate([cols, c2]))),
        shape=(n * d, n * d),
    )
    in_network = np.zeros(n, dtype=bool)
    in_network[state.pairs.ravel()] = True
    pinned = int(np.flatnonzero(stable)[0])
    in_network[pinned] = False
    particles = np.flatnonzero(in_network)
    dofs = (particles[:, None] * d + np.arange(d)[None, :]).ravel()
    a = hess[dofs][:, dofs].tocsc()
    # A rattler touching one particle has no stiffness sideways: a small spring there.
    rattler = np.repeat(~stable[particles], d)
    if rattler.any():
        mu = 1e-6 * 2.0 / float(diameters.max()) ** 2
        a = (a + sp.diags(np.where(rattler, mu, 0.0))).tocsc()
    if len(dofs) > LU_MAX_DOFS:
        return _BlockJacobiCG(a, d), dofs
    lu = spla.splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                   options=dict(SymmetricMode=True))
    return lu, dofs


# Above this many degrees of freedom the sparse LU fills in too much (d = 5, N = 4096:
# > 1.3 GB), so the Newton system is solved by conjugate gradients instead (inexact
# Newton: each solve to CG_RTOL, the outer iteration corrects the rest).
LU_MAX_DOFS = 12_000
CG_RTOL = 1e-6


class _BlockJacobiCG:
    """``solve(b)`` by preconditioned CG; preconditioner: inverse d x d diagonal blocks."""

    def __init__(self, a, d):
        self.a = a.tocsr()
        m = a.shape[0] // d
        coo = a.tocoo()
        same = coo.row // d == coo.col // d
        blocks = np.zeros((m, d, d))
        blocks[coo.row[same] // d, coo.row[same] % d, coo.col[same] % d] = coo.data[same]
        blocks += 1e-12 * np.eye(d)
        inv = np.linalg.inv(blocks)
        rows = (np.arange(m)[:, None, None] * d + np.arange(d)[None, :, None]).repeat(d, 2)
        cols = (np.arange(m)[:, None, None] * d + np.arange(d)[None, None, :]).repeat(d, 1)
        self.m = sp.csr_matrix((inv.ravel(), (rows.ravel(), cols.ravel())), shape=a.shape)

    def solve(self, b):
        x, info = spla.cg(self.a, b, rtol=CG_RTOL, atol=0.0, maxiter=20 * len(b), M=self.m)
        return x


def _solve(factor, state: _State, shape) -> np.ndarray:
    lu, dofs = factor
    rhs = state.forces.reshape(-1)[dofs].astype(np.float64)
    dx = np.zeros(shape[0] * shape[1])
    dx[dofs] = lu.solve(rhs)
    return dx.reshape(shape)


def _newton_step(hi, diameters, box_length, state: _State) -> np.ndarray:
    """Solve H dx = F on the network of ``state``, one stable particle pinned."""
    return _solve(_factor(hi, diameters, box_length, state), state, hi.shape)


def newton_polish(hi, lo, diameters, box_length, tolerance: float, max_iterations: int,
                  max_contact_changes: int, skin: float, margin: float = 0.0):
    """Active-set Newton on the contact network in extended precision.

    The first network is every pair with r < s (1 + margin): after the diameters shrank,
    the contacts that are about to open still hold the packing together (stretched) for
    the first step, so its Hessian stays positive. After every step the network becomes
    the set of pairs that overlap. Returns (hi, lo, state, iterations, converged).
    """
    hi = np.array(hi, dtype=np.float64, copy=True)
    lo = np.zeros_like(hi) if lo is None else np.array(lo, dtype=np.float64, copy=True)
    skin = skin * float(diameters.min()) + margin * float(diameters.max())
    candidates = build_pairs(hi, diameters, float(box_length), skin)
    reference = hi.copy()

    def evaluate(hi, lo, candidates, active_pairs=None):
        active = None
        if active_pairs is not None:
            sep = separations(hi, lo, box_length, candidates)
            r = np.sqrt(np.einsum("ij,ij->i", sep, sep)).astype(np.float64)
            s = 0.5 * (diameters[candidates[:, 0]] + diameters[candidates[:, 1]])
            active = r < s * (1 + active_pairs)
        return _state(hi, lo, diameters, box_length, candidates, active)

    true = _state(hi, lo, diameters, box_length, candidates)
    network = evaluate(hi, lo, candidates, margin) if margin > 0 else true
    changes = 0
    iterations = 0
    factor, factor_key, last_ratio = None, None, 1.0
    while True:
        if true.residual <= tolerance:
            return hi, lo, true, iterations, True
        if iterations >= max_iterations or not network.stable.any():
            return hi, lo, true, iterations, False
        # Reuse the last factorisation while the network is the same and the previous
        # step converged fast (chord Newton): a solve costs far less than a factorisation.
        key = network.pairs.tobytes()
        reused = not (factor is None or factor_key != key or last_ratio > 0.05)
        if not reused:
            try:
                factor = _factor(hi, diameters, box_length, network)
            except (RuntimeError, ValueError):  # singular factor
                return hi, lo, true, iterations, False
            factor_key = key
        dx = _solve(factor, network, hi.shape)
        if not np.all(np.isfinite(dx)):
            return hi, lo, true, iterations, False
        iterations += 1
        t = 1.0
        for _ in range(12):
            new_hi, new_lo = dd_add(hi, lo, t * dx)
            # the merit is evaluated on the same network the step was computed on
            trial_network = _state(new_hi, new_lo, diameters, box_length, candidates, network.mask)
            if trial_network.norm < network.norm:
                break
            t *= 0.5
            factor_key = None  # a damped step: refactorise next time
        else:
            if reused:  # the stale Jacobian was not good enough: refactorise and retry
                factor_key = None
                continue
            return hi, lo, true, iterations, False
        first, second = two_largest_displacements_sq(new_hi, reference)
        if np.sqrt(first) + np.sqrt(second) > skin:
            candidates = build_pairs(new_hi, diameters, float(box_length), skin)
            reference = new_hi.copy()
        last_ratio = trial_network.norm / network.norm if network.norm > 0 else 0.0
        hi, lo = new_hi, new_lo
        new_true = _state(hi, lo, diameters, box_length, candidates)
        if new_true.stable_key != network.stable_key:
            changes += 1
            if changes > max_contact_changes:
                return hi, lo, new_true, iterations, False
        true = network = new_true


def _wrap(hi, lo, box_length):
    """Shift whole boxes so that hi lies in [0, L); the rounding error goes into lo."""
    shift = np.floor(hi / box_length) * box_length
    h, e = _two_diff(hi, shift)
    h, l = dd_add(h, lo, e)
    h = np.where(h >= box_length, h - box_length, h)  # exact (Sterbenz)
    return h, l


def extended_positions(positions, positions_lo=None) -> np.ndarray:
    """positions + positions_lo rounded to longdouble (the packing as minimised)."""
    x = np.asarray(positions, dtype=np.float64).astype(LONG)
    if positions_lo is not None:
        x = x + np.asarray(positions_lo, dtype=np.float64).astype(LONG)
    return x


def residual(positions, diameters, box_length, positions_lo=None) -> float:
    """max |net force on a non-rattler| / mean contact force, in extended precision."""
    hi = np.ascontiguousarray(positions, dtype=np.float64)
    lo = np.zeros_like(hi) if positions_lo is None else np.asarray(positions_lo, dtype=np.float64)
    diameters = np.ascontiguousarray(diameters, dtype=np.float64)
    pairs = build_pairs(hi, diameters, float(box_length), 0.05 * float(diameters.min()))
    return _state(hi, lo, diameters, box_length, pairs).residual


def contact_forces(positions, diameters, box_length, positions_lo=None):
    """Contacts (pairs i < j) and their forces f_ij (paper convention), in extended precision."""
    hi = np.ascontiguousarray(positions, dtype=np.float64)
    lo = np.zeros_like(hi) if positions_lo is None else np.asarray(positions_lo, dtype=np.float64)
    diameters = np.ascontiguousarray(diameters, dtype=np.float64)
    pairs = build_pairs(hi, diameters, float(box_length), 0.05 * float(diameters.min()))
    sep = separations(hi, lo, box_length, pairs)
    r = np.sqrt(np.einsum("ij,ij->i", sep, sep))
    s = LONG(0.5) * (diameters[pairs[:, 0]].astype(LONG) + diameters[pairs[:, 1]].astype(LONG))
    touching = r < s
    f = 2 * (1 - r[touching] / s[touching]) / s[touching]
    return pairs[touching], f.astype(np.float64)


def minimize(positions, diameters, box_length, options: MinimizeOptions = MinimizeOptions(),
             positions_lo=None, previous_diameters=None) -> MinimizeResult:
    """Minimise the energy at fixed diameters and box; raises MinimizationError on failure.

    ``previous_diameters``: the diameters at which ``positions`` was a minimum; Newton's
    first network then keeps the contacts that the change of diameters is opening.
    An unjammed result (energy reaches zero) is returned with ``jammed=False``.
    """
    diameters = np.ascontiguousarray(diameters, dtype=np.float64)
    box_length = float(box_length)
    hi = np.array(positions, dtype=np.float64, order="C", copy=True)
    lo = np.zeros_like(hi) if positions_lo is None else np.array(positions_lo, dtype=np.float64)
    margin = 0.0
    if previous_diameters is not None:
        # pairs in contact at the previous diameters: r < s_prev = s (D_prev / D)
        margin = max(0.0, float(np.max(np.asarray(previous_diameters) / diameters)) - 1.0)
    fire_iterations = newton_iterations = pair_evals = 0
    best_residual = np.inf

    def finish(hi, lo, state, jammed):
        hi, lo = _wrap(hi, lo, box_length)
        return MinimizeResult(
            hi, lo, state.energy if jammed else 0.0, state.virial if jammed else 0.0,
            state.residual if jammed else 0.0, int(state.stable.sum()) if jammed else 0, jammed,
            fire_iterations, newton_iterations, pair_evals,
        )

    def polish(hi, lo, iterations, margin):
        return newton_polish(
            hi, lo, diameters, box_length, options.tolerance, iterations,
            options.max_contact_changes, options.skin / 6, margin,
        )

    forces = np.empty_like(hi)
    pairs = build_pairs(hi, diameters, box_length, 0.0)
    _, _, fsum, n_c = harmonic_forces(hi, diameters, box_length, pairs, forces)
    start_residual = np.sqrt(_max_force_sq(forces)) / (fsum / n_c) if n_c else np.inf
    if start_residual <= options.newton_first_below or margin > 0:
        new_hi, new_lo, state, its, ok = polish(hi, lo, options.newton_first_iterations, margin)
        newton_iterations += its
        best_residual = min(best_residual, state.residual)
        if ok:
            return finish(new_hi, new_lo, state, True)
    fire_tol = options.fire_tolerance
    for _attempt in range(options.fire_retries + 1):
        budget = options.max_fire_iterations - fire_iterations
        hi, its, status, fire_res, evals = fire(hi, diameters, box_length, fire_tol, budget, options.fire, options.skin)
        lo = np.zeros_like(hi)
        fire_iterations += its
        pair_evals += evals
        if status == 2:
            pairs = build_pairs(hi, diameters, box_length, 0.0)
            return finish(hi, lo, _state(hi, lo, diameters, box_length, pairs), False)
        best_residual = min(best_residual, fire_res)
        if status == 1:
            break
        new_hi, new_lo, state, its, ok = polish(hi, lo, options.max_newton_iterations, 0.0)
        newton_iterations += its
        best_residual = min(best_residual, state.residual)
        if ok:
            return finish(new_hi, new_lo, state, True)
        if not state.stable.any() and status == 0:
            return finish(hi, lo, state, False)
        fire_tol *= 0.1
    raise MinimizationError(
        f"minimisation did not converge: residual reached {best_residual:.3g} (target"
        f" {options.tolerance:.3g}) after {fire_iterations} FIRE and {newton_iterations} Newton"
        f" iterations (FIRE budget {options.max_fire_iterations})",
        best_residual, fire_iterations, newton_iterations,
    )
