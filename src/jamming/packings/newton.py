"""Newton polish in extended precision, the second stage of every minimisation.

Newton solves H dx = F on the sparse Hessian of the current contact network (one
stable particle pinned, so the d global translations are gone), re-finds the contacts
after every step, and stops when

    residual = max |net force on a non-rattler| / mean contact force <= tolerance.

Why extended precision: near jamming forces are ~P while float64 positions are only
resolved to ~eps * L, so in float64 the residual cannot go below ~1e-15 L / P (1e-9 at
P = 1e-6). Positions are therefore double-double pairs (hi, lo) of float64, forces are
evaluated in numpy ``longdouble`` (x86: 64-bit mantissa) from separations formed
exactly; the linear solves stay in float64 (iterative refinement).

This module must not run FIRE, change the density or decide what to do when the
polish fails (:mod:`jamming.packings.minimize` does).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from jamming.packings.contacts import stable_mask
from jamming.packings.neighbors import build_pairs, two_largest_displacements_sq
from jamming.packings.potential import hessian_blocks
from jamming.packings.space import nearest_image

LONG = np.longdouble

__all__ = [
    "CG_RTOL",
    "LONG",
    "LU_MAX_DOFS",
    "NetworkState",
    "dd_add",
    "network_state",
    "newton_polish",
    "separations",
    "wrap_into_box",
]


# --- extended-precision forces on a fixed candidate pair list ---------------------------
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
    t = nearest_image(s, box_length) * box_length  # |n| <= 1 for positions near [0, L): exact
    s2, e2 = _two_diff(s, t)
    return s2.astype(LONG) + (e + e2 + (lo[j] - lo[i])).astype(LONG)


@dataclass
class NetworkState:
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


def network_state(hi, lo, diameters, box_length, candidates, active=None) -> NetworkState:
    """Forces from the ``active`` pairs (stretched ones pull; default: overlapping ones)."""
    n, d = hi.shape
    sep = separations(hi, lo, box_length, candidates)
    r = np.sqrt(np.einsum("ij,ij->i", sep, sep))
    s = LONG(0.5) * (
        diameters[candidates[:, 0]].astype(LONG) + diameters[candidates[:, 1]].astype(LONG)
    )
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
    return NetworkState(
        forces,
        network,
        use,
        contacts,
        stable,
        network[among].tobytes(),
        residual,
        norm,
        float(np.sum(overlap * overlap)),
        float(np.sum(f * r[use])),
        float(np.max(np.abs(f) / r[use])) if len(f) else 0.0,
    )


# --- Newton on the contact network ------------------------------------------------------


def _factor(hi, diameters, box_length, state: NetworkState):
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
    lu = spla.splu(
        a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True)
    )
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


def _solve(factor, state: NetworkState, shape) -> np.ndarray:
    lu, dofs = factor
    rhs = state.forces.reshape(-1)[dofs].astype(np.float64)
    dx = np.zeros(shape[0] * shape[1])
    dx[dofs] = lu.solve(rhs)
    return dx.reshape(shape)


def newton_polish(
    hi,
    lo,
    diameters,
    box_length,
    tolerance: float,
    max_iterations: int,
    max_contact_changes: int,
    skin: float,
    margin: float = 0.0,
):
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
        return network_state(hi, lo, diameters, box_length, candidates, active)

    true = network_state(hi, lo, diameters, box_length, candidates)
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
            trial_network = network_state(
                new_hi, new_lo, diameters, box_length, candidates, network.mask
            )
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
        new_true = network_state(hi, lo, diameters, box_length, candidates)
        if new_true.stable_key != network.stable_key:
            changes += 1
            if changes > max_contact_changes:
                return hi, lo, new_true, iterations, False
        true = network = new_true


def wrap_into_box(hi, lo, box_length):
    """Shift whole boxes so that hi lies in [0, L); the rounding error goes into lo."""
    shift = np.floor(hi / box_length) * box_length
    h, e = _two_diff(hi, shift)
    h, l = dd_add(h, lo, e)
    h = np.where(h >= box_length, h - box_length, h)  # exact (Sterbenz)
    return h, l
