"""Newton polish in extended precision, the second stage of every minimisation.

Newton solves H dx = F on the sparse Hessian of the current contact network (one
stable particle pinned, so the d global translations are gone), re-finds the contacts
after every step, and stops when

    residual = max |net force on a non-rattler| / mean contact force <= tolerance.

Why extended precision: near jamming forces are ~P while float64 positions are only
resolved to ~eps * L, so in float64 the residual cannot go below ~1e-15 L / P (1e-9 at
P = 1e-6). Positions are therefore double-double pairs (hi, lo) of float64 and the
overlaps are formed in double-double arithmetic (:mod:`jamming.packings.precise`), so
forces have float64 relative precision at any P; the linear solves stay in float64
(iterative refinement). One factorisation (:class:`Factor`) serves several steps while
the dofs stay the same and the steps contract fast (chord Newton), also across calls
through ``workspace``; its pivots say whether the packing is a minimum.

This module must not run FIRE, change the density or decide what to do when the
polish fails (:mod:`jamming.packings.minimize` does).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from jamming.linalg import network_cholesky
from jamming.packings.contacts import stable_mask
from jamming.packings.neighbors import build_pairs, two_largest_displacements_sq
from jamming.packings.potential import hessian_blocks
from jamming.packings.precise import accumulate_forces, pair_geometry
from jamming.packings.space import nearest_image

LONG = np.longdouble
# The sideways spring on rattler dofs, relative to a contact's stiffness 2 / s^2: a rattler
# touching fewer than d particles has a singular block without it, and it need do no
# more than make that block invertible. At 1e-6 (before) it biased the step of a rattler
# on a nearly flat cage (weak stiffness about 5e-7 across it): Newton converged at about
# 2/3 per step and stalled above the tolerance (docs/stages/packings.md, "Rattlers in the
# Newton system"). The price of 1e-12: a right-hand side with a sideways part on a
# rattler is amplified by up to 1e12 (the Newton step's forces have almost none).
RATTLER_SPRING = 1e-12

__all__ = [
    "CG_RTOL",
    "LONG",
    "LU_MAX_DOFS",
    "MULTIFRONTAL_MIN_DOFS",
    "Factor",
    "NetworkState",
    "RATTLER_SPRING",
    "dd_add",
    "network_dofs",
    "network_hessian",
    "network_state",
    "newton_polish",
    "preconditioned_solve",
    "separations",
    "wrap_into_box",
]


# --- double-double helpers -------------------------------------------------------------
#
# Positions are double-double pairs (hi, lo) of float64. ``separations`` rounds exact
# (TwoSum) separations to longdouble: the reference the precise kernels are tested
# against, and what ``PackingSeries.packing_extended`` users get.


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
    forces: np.ndarray  # (N, d) float64, from the pairs in ``pairs``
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
    overlap: np.ndarray | None = None  # 1 - r/s of every candidate pair
    distance: np.ndarray | None = None  # r of every candidate pair
    normal: np.ndarray | None = None  # unit normals i -> j of every candidate pair


def network_state(hi, lo, diameters, box_length, candidates, active=None) -> NetworkState:
    """Forces from the ``active`` pairs (stretched ones pull; default: overlapping ones).

    Overlaps to float64 relative precision from the double-double positions
    (:mod:`jamming.packings.precise`), so the residual is resolved at any P.
    """
    n, d = hi.shape
    overlap, r, normal = pair_geometry(hi, lo, diameters, float(box_length), candidates)
    s = 0.5 * (diameters[candidates[:, 0]] + diameters[candidates[:, 1]])
    touching = overlap > 0
    use = touching if active is None else np.asarray(active, dtype=bool)
    f = 2 * overlap[use] / s[use]
    forces = accumulate_forces(n, candidates, use, f, normal)
    network = candidates[use]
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
    return NetworkState(
        forces,
        network,
        use,
        contacts,
        stable,
        network[among].tobytes(),
        residual,
        float(np.sqrt(np.sum(forces * forces))),
        float(np.sum(overlap[use] ** 2)),
        float(np.sum(f * r[use])),
        float(np.max(np.abs(f) / r[use])) if len(f) else 0.0,
        overlap,
        r,
        normal,
    )


# --- Newton on the contact network ------------------------------------------------------


def network_dofs(state: NetworkState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(dofs, particles, stable) of the Newton system of ``state``'s network: every
    particle in the network except one pinned stable particle (the d translations)."""
    n, d = state.forces.shape
    stable = stable_mask(n, d, state.pairs)
    in_network = np.zeros(n, dtype=bool)
    in_network[state.pairs.ravel()] = True
    if stable.any():
        in_network[int(np.flatnonzero(stable)[0])] = False
    particles = np.flatnonzero(in_network)
    return (particles[:, None] * d + np.arange(d)[None, :]).ravel(), particles, stable


def network_hessian(hi, diameters, box_length, state: NetworkState):
    """The Newton matrix of ``state``'s network on :func:`network_dofs` (CSC), and dofs."""
    n, d = hi.shape
    dofs, particles, stable = network_dofs(state)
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
    a = hess[dofs][:, dofs].tocsc()
    # A rattler touching one particle has no stiffness sideways: a small spring there.
    rattler = np.repeat(~stable[particles], d)
    if rattler.any():
        mu = RATTLER_SPRING * 2.0 / float(diameters.max()) ** 2
        a = (a + sp.diags(np.where(rattler, mu, 0.0))).tocsc()
    return a, dofs


class Factor:
    """A factorised Newton matrix: ``solve(rhs (N, d)) -> (N, d)`` on its dofs (zero
    elsewhere), ``dofs``, ``key`` (the network it was built on), ``method`` and
    ``negative``, the number of negative eigenvalues of the stable network's matrix
    (None when unknown, for the iterative solver). A packing is a minimum only where
    ``negative == 0``.

    In d >= 3 from :data:`MULTIFRONTAL_MIN_DOFS` dofs on the factor is a multifrontal
    L D L^T over a nested dissection (:func:`jamming.linalg.network_cholesky`, indefinite
    mode: a saddle costs no more than a minimum); elsewhere SuperLU's symmetric LU.
    Either way the inertia comes from the pivots (Sylvester)."""

    def __init__(self, hi, diameters, box_length, state: NetworkState):
        a, self.dofs = network_hessian(hi, diameters, box_length, state)
        self.key = state.pairs.tobytes()
        self.negative = None
        d = hi.shape[1]
        if len(self.dofs) > lu_max_dofs(d):
            self.solver, self.method = _BlockJacobiCG(a, d), "cg"
            return
        if d >= 3 and len(self.dofs) >= MULTIFRONTAL_MIN_DOFS:
            self.solver = _network_ldl(a, self.dofs, state.pairs, hi, box_length)
            self.negative, self.method = self.solver.negative, "multifrontal"
            return
        self.method = "superlu"
        self.solver = spla.splu(
            a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True)
        )
        if np.array_equal(self.solver.perm_r, self.solver.perm_c):
            self.negative = int(np.count_nonzero(self.solver.U.diagonal() <= 0))

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        n, d = rhs.shape
        out = np.zeros(n * d)
        out[self.dofs] = self.solver.solve(np.asarray(rhs, dtype=np.float64).reshape(-1)[self.dofs])
        return out.reshape(n, d)


# From this many dofs on (in d >= 3) the multifrontal factor is faster than SuperLU
# (benchmarks/bench_newton_factor.py, N = 1024: 2.4x in d = 3, 4.9x in d = 4, 5.1x in
# d = 5 with the inertia; below ~1000 dofs they differ by milliseconds, and in d = 2
# SuperLU wins).
MULTIFRONTAL_MIN_DOFS = 2500


def _network_ldl(a, dofs, pairs, hi, box_length):
    """Multifrontal L D L^T of the Newton matrix ``a`` on ``dofs`` (particle-major, d
    per particle), ordered by a nested dissection of the network's particles."""
    d = hi.shape[1]
    particles = dofs[::d] // d
    where = np.full(hi.shape[0], -1)
    where[particles] = np.arange(len(particles))
    local = where[pairs]
    local = local[(local >= 0).all(axis=1)]  # pairs with the pinned particle have no block
    coords = hi[particles] % box_length
    return network_cholesky(a, local, len(particles), d, coords, float(box_length), indefinite=True)


# Above this many degrees of freedom the sparse LU fills in too much (d = 5, N = 4096:
# > 1.3 GB), so the Newton system is solved by conjugate gradients instead (inexact
# Newton: each solve to CG_RTOL, the outer iteration corrects the rest).
LU_MAX_DOFS = 12_000
CG_RTOL = 1e-6


def lu_max_dofs(d: int) -> int:
    """The LU limit in d dimensions: in d <= 3 the contact graph is sparse enough for 4x
    as many dofs (N = 1024, d = 3: 1.4e6 nonzeros in L + U, 0.1 s; N = 4096 ~ 6x that)."""
    return LU_MAX_DOFS * (4 if d <= 3 else 1)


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


# Inexact Newton: each preconditioned solve to PCG_RTOL, the outer iteration does the
# rest. (A forcing term ~ the residual, Eisenstat-Walker, needed more CG iterations than
# PCG_MAX_ITERATIONS on the isostatic branch at N = 1024 and so more factorisations.)
PCG_RTOL = 1e-4
PCG_MAX_ITERATIONS = 30  # beyond this the preconditioner is too far off: factorise


def preconditioned_solve(a, dofs, rhs, preconditioner: Factor, rtol: float = PCG_RTOL):
    """Solve a y = rhs (on ``dofs``) by conjugate gradients preconditioned with the
    factorisation of a nearby packing (its dofs mapped onto these; dofs it lacks get
    the inverse diagonal). Returns (y, iterations, converged, negative): not converged
    also where a direction of negative curvature turns up (``negative``: the matrix is
    not positive)."""
    n_full = int(max(dofs.max(), preconditioner.dofs.max())) + 1 if len(dofs) else 0
    where = np.full(n_full, -1)
    where[dofs] = np.arange(len(dofs))
    shared = where[preconditioner.dofs]
    inside = shared >= 0
    missing = np.ones(len(dofs), dtype=bool)
    missing[shared[inside]] = False
    diagonal = a.diagonal()

    def apply(r):
        full = np.zeros(len(preconditioner.dofs))
        full[inside] = r[shared[inside]]
        z = np.zeros_like(r)
        z[shared[inside]] = preconditioner.solver.solve(full)[inside]
        z[missing] = r[missing] / diagonal[missing]
        return z

    y = np.zeros_like(rhs)
    r = rhs.copy()
    z = apply(r)
    p = z.copy()
    rz = float(r @ z)
    target = rtol * float(np.linalg.norm(rhs))
    for it in range(1, PCG_MAX_ITERATIONS + 1):
        ap = a @ p
        curvature = float(p @ ap)
        if not curvature > 0:
            return y, it, False, True
        alpha = rz / curvature
        y += alpha * p
        r -= alpha * ap
        if float(np.linalg.norm(r)) <= target:
            return y, it, True, False
        z = apply(r)
        rz_new = float(r @ z)
        p = z + (rz_new / rz) * p
        rz = rz_new
    return y, PCG_MAX_ITERATIONS, False, False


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
    workspace: dict | None = None,
):
    """Active-set Newton on the contact network in extended precision.

    The first network is every pair with r < s (1 + margin): after the diameters shrank,
    the contacts that are about to open still hold the packing together (stretched) for
    the first step, so its Hessian stays positive. After every step the network becomes
    the set of pairs that overlap. Returns (hi, lo, state, iterations, converged).

    ``workspace`` (a dict, optional): its ``"factor"`` (a :class:`Factor` of a nearby
    packing with the same dofs) is used for the first steps as in chord Newton, and on
    return holds the last factor used; its ``"preconditioner"`` (a :class:`Factor` of a
    nearby packing, any dofs) makes the solves preconditioned CG until that fails;
    ``"factorizations"`` and ``"pcg_iterations"`` count the work, and Newton gives up
    rather than factorise past ``"max_factorizations"`` (if given). With ``"recycle"``
    set, each new factorisation becomes the preconditioner of the solves after it. With
    ``"stop_if_indefinite"`` set, Newton gives up (``"indefinite"``) as soon as the
    network's Hessian shows a direction of negative curvature (in CG or as a negative
    pivot): a predicted packing on such a network is no minimum's neighbour, and every
    further factorisation there is wasted (a corrector's early exit).

    Diagnostics (why a step fell back to FIRE): on failure ``"failure"`` names the
    reason (``"iterations"``, ``"factorizations"``, ``"line search"``, ``"contact
    changes"``, ``"singular"``, ...); ``"indefinite"`` counts factorisations with a
    negative pivot (a network that is a saddle); with a list ``"trace"`` in it, one
    record per Newton step (residual, step length, descent, contacts opened/closed).
    """
    workspace = {} if workspace is None else workspace
    workspace.setdefault("factorizations", 0)
    workspace.setdefault("pcg_iterations", 0)
    preconditioner = workspace.get("preconditioner")
    pcg_works = True
    hi = np.array(hi, dtype=np.float64, copy=True)
    lo = np.zeros_like(hi) if lo is None else np.array(lo, dtype=np.float64, copy=True)
    skin = skin * float(diameters.min()) + margin * float(diameters.max())
    candidates = build_pairs(hi, diameters, float(box_length), skin)
    reference = hi.copy()

    true = network_state(hi, lo, diameters, box_length, candidates)
    if margin > 0:  # r < s (1 + margin): 1 - r/s > -margin
        network = network_state(hi, lo, diameters, box_length, candidates, true.overlap > -margin)
    else:
        network = true
    changes = 0
    iterations = 0
    factor, last_ratio = workspace.get("factor"), 0.0
    while True:
        if true.residual <= tolerance:
            return hi, lo, true, iterations, True
        if iterations >= max_iterations or not network.stable.any():
            workspace["failure"] = "iterations" if network.stable.any() else "no stable network"
            return hi, lo, true, iterations, False
        # Reuse the last factorisation while the dofs are the same and the previous
        # step converged fast (chord Newton): a solve costs far less than a factorisation.
        # Else, with a preconditioner (the factorisation of a nearby packing), solve by
        # preconditioned CG; factorise only where that does not converge.
        dofs = network_dofs(network)[0]
        reused = factor is not None and last_ratio <= 0.05 and np.array_equal(factor.dofs, dofs)
        dx = None
        if not reused and preconditioner is not None and pcg_works:
            a, dofs = network_hessian(hi, diameters, box_length, network)
            rhs = network.forces.reshape(-1)[dofs].astype(np.float64)
            y, its, pcg_works, negative = preconditioned_solve(a, dofs, rhs, preconditioner)
            workspace["pcg_iterations"] += its
            if negative and workspace.get("stop_if_indefinite"):
                workspace["failure"] = "indefinite"
                return hi, lo, true, iterations, False
            if pcg_works:
                dx = np.zeros(hi.size)
                dx[dofs] = y
                dx = dx.reshape(hi.shape)
                reused = True  # an inexact step: the line search may refactorise
        if dx is None and not reused:
            if workspace["factorizations"] >= workspace.get("max_factorizations", np.inf):
                workspace["failure"] = "factorizations"
                return hi, lo, true, iterations, False
            try:
                factor = Factor(hi, diameters, box_length, network)
                workspace["factorizations"] += 1
                if factor.negative:  # diagnostics: an indefinite network (a saddle)
                    workspace["indefinite"] = workspace.get("indefinite", 0) + 1
                    if workspace.get("stop_if_indefinite"):
                        workspace["failure"] = "indefinite"
                        return hi, lo, true, iterations, False
            except (RuntimeError, ValueError):  # singular factor
                workspace["failure"] = "singular"
                return hi, lo, true, iterations, False
            workspace["factor"] = factor
            if workspace.get("recycle"):  # later solves: CG preconditioned by this one
                preconditioner, pcg_works = factor, True
        if dx is None:
            dx = factor.solve(network.forces)
        if not np.all(np.isfinite(dx)):
            workspace["failure"] = "not finite"
            return hi, lo, true, iterations, False
        iterations += 1
        # Line search. On the same active set, the force norm must fall (Newton on a
        # fixed network). Where the step opens or closes contacts, the true energy must
        # fall (Armijo): it is C^1 across contact changes and dx a descent direction, so
        # the active set cannot cycle, as it does with a merit on a fixed network (a
        # contact the predictor opened is closed again by the next step, and so on).
        # Below the energy's float64 resolution the true force norm decides instead.
        descent = max(float(np.sum(network.forces * dx)), 0.0)  # > 0 where H is positive
        t = 1.0
        for _ in range(12):
            new_hi, new_lo = dd_add(hi, lo, t * dx)
            trial = network_state(new_hi, new_lo, diameters, box_length, candidates)
            if network is not true:  # a first step on a margin network: its own merit
                merit = network_state(
                    new_hi, new_lo, diameters, box_length, candidates, network.mask
                )
                accepted = merit.norm < network.norm
                ratio = merit.norm / network.norm if network.norm > 0 else 0.0
            elif np.array_equal(trial.mask, network.mask):
                accepted = trial.norm < network.norm
                ratio = trial.norm / network.norm if network.norm > 0 else 0.0
            else:
                drop = true.energy - trial.energy
                if abs(drop) > 1e-13 * true.energy:
                    accepted = drop > 0 and drop >= 1e-4 * t * descent
                else:
                    accepted = trial.norm < true.norm
                ratio = 1.0  # the active set changed: refactorise next time
            if accepted:
                break
            t *= 0.5
        if "trace" in workspace:  # diagnostics: one record per Newton step
            workspace["trace"].append(
                dict(
                    residual=true.residual,
                    t=t if accepted else 0.0,
                    descent=float(np.sum(network.forces * dx)),
                    same_set=bool(np.array_equal(trial.mask, network.mask)),
                    opened=int(np.count_nonzero(network.mask & ~trial.mask)),
                    closed=int(np.count_nonzero(trial.mask & ~network.mask)),
                    reused=bool(reused),
                    negative=None if factor is None else factor.negative,
                    changed=candidates[network.mask != trial.mask][:4].tolist(),
                )
            )
        if not accepted:
            if reused:  # the stale Jacobian was not good enough: refactorise and retry
                last_ratio = 1.0
                pcg_works = False
                continue
            workspace["failure"] = "line search"
            return hi, lo, true, iterations, False
        first, second = two_largest_displacements_sq(new_hi, reference)
        if first_update_needed(first, second, skin):
            candidates = build_pairs(new_hi, diameters, float(box_length), skin)
            reference = new_hi.copy()
        last_ratio = ratio if t == 1.0 else 1.0  # a damped step: refactorise next time
        hi, lo = new_hi, new_lo
        new_true = trial
        if first_update_needed(first, second, skin):
            new_true = network_state(hi, lo, diameters, box_length, candidates)
        if new_true.stable_key != network.stable_key:
            changes += 1
            if changes > max_contact_changes:
                workspace["failure"] = "contact changes"
                return hi, lo, new_true, iterations, False
        true = network = new_true


def first_update_needed(first: float, second: float, skin: float) -> bool:
    """Whether a Verlet list of this skin may miss a pair after displacements whose
    two largest squares are ``first`` and ``second``."""
    return bool(np.sqrt(first) + np.sqrt(second) > skin)


def wrap_into_box(hi, lo, box_length):
    """Shift whole boxes so that hi lies in [0, L); the rounding error goes into lo."""
    shift = np.floor(hi / box_length) * box_length
    h, e = _two_diff(hi, shift)
    h, l = dd_add(h, lo, e)
    h = np.where(h >= box_length, h - box_length, h)  # exact (Sterbenz)
    return h, l
