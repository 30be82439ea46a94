"""Leave a saddle of the energy: a packing at force balance whose network is unstable.

Newton polish converges to whatever stationary point is near, and a decompression can
bring it to a saddle: the network has a mode of negative curvature (the compressive
prestress, -f/r on every relative displacement across a contact, wins over a floppy or
nearly floppy mode), every net force is ~0, yet the packing is no minimum. Below
P ~ 1e-6 that curvature is ~ -P, so FIRE, which approaches along the stable directions,
meets its force tolerance long before it has slid off the unstable one, and Newton then
polishes onto the saddle. Seen in the default scene (d = 4, N = 256, seed 0: 24
successive steps with Delta Z = -1 at P = 1e-8..1.4e-7, each a saddle with one negative
eigenvalue) and in the medium one (d = 3, N = 1024, seed 2, k = -97..-101).

:func:`negative_modes` finds the eigenvectors of the negative eigenvalues of the stable
network's Hessian (shift-invert Lanczos at 0 with a fixed start vector, so a rerun gives
the same bits); :func:`descend` goes down the energy along the lowest of them, both
ways, and returns the point of lowest energy on that line: a start from which FIRE
relaxes into a minimum (the rearrangement the saddle stood in for).
:func:`leave_saddles` is what a ladder step of the continuation protocol does with a
packing whose factorisation shows a negative pivot: descend, relax by FIRE at the same
diameters, bring the new packing back to the target pressure by the secant (FIRE
first in every trial), and check
again (at most :data:`MAX_ESCAPES` times). The step records how often
(``saddle_escapes``) and the negative eigenvalues its packing is left with
(``negative_modes``; -1 where the solver is iterative and the inertia unknown).

This module must not decide the ladder's targets or its low end, nor write files.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse.linalg as spla

from jamming.packings.continuation import linear_response
from jamming.packings.minimize import MinimizationError, minimize
from jamming.packings.neighbors import build_pairs
from jamming.packings.newton import dd_add, network_hessian
from jamming.packings.precise import pair_geometry
from jamming.packings.secant import BranchEndError, Trial, describe, options_of, target_pressure

__all__ = [
    "ESCAPE_FIRE_TOLERANCE",
    "first_step",
    "MAX_DOUBLINGS",
    "MAX_ESCAPES",
    "descend",
    "leave_saddles",
    "negative_modes",
]

# Escapes of one step before its packing is kept as it is (and recorded as a saddle).
MAX_ESCAPES = 3
# FIRE's force tolerance on the way off a saddle (relative, as the minimiser's 1e-4):
# the descent leaves a net force of ~1e-5 of the mean along the unstable mode, which
# grows as FIRE goes on; with 1e-4 FIRE stopped after 47 iterations and Newton went
# back onto the saddle (d = 4, N = 256, seed 0, k = -97). 1e-6 is above what float64
# positions resolve at P = 1e-8 (~1e-7).
ESCAPE_FIRE_TOLERANCE = 1e-6

# The line search doubles the step from a displacement of the order of the overlaps up
# to at most this many times (2^60 x 1e-8 overlaps is far beyond any cage).
MAX_DOUBLINGS = 60
# ... and never moves a particle by more than this fraction of the smallest diameter: a
# rearrangement moves particles by a fraction of a gap, not through their neighbours.
MAX_MOVE = 0.1
# The line search's first step lowers the energy by this fraction (to second order).
FIRST_DROP = 1e-12
# Restarts of the Lanczos iteration for the negative modes, and modes asked for at most.
EIGEN_ITERATIONS = 300
MAX_MODES = 4
# FIRE's budget on the way off a saddle (of the scene's max_fire_iterations at most).
ESCAPE_FIRE_ITERATIONS = 200_000


def negative_modes(hi, diameters, box_length, state, count: int) -> tuple[np.ndarray, np.ndarray]:
    """(eigenvalues, modes (n, N, d)) of up to ``count`` of the most negative eigenvalues
    of the Hessian of ``state``'s network on its stable particles, modes of unit norm;
    none where the eigensolver does not converge within :data:`EIGEN_ITERATIONS`.

    The rattlers' dofs are left out: their blocks carry only the small regularising
    spring, whose eigenvalues (~1e-12) would otherwise crowd those nearest 0. The shift
    is below every eigenvalue: the stress term of a particle is at least -(its
    contacts) x max f/r, so with sigma = -4 d max f/r the shifted matrix is positive and
    the negative eigenvalues are the ones nearest sigma. (Shift-invert at 0 did not
    converge in minutes where a near-zero mode sits next to them: d = 4, N = 1024.)
    """
    n, d = hi.shape
    a, dofs = network_hessian(hi, diameters, float(box_length), state)
    keep = state.stable[dofs // d]
    a = a[keep][:, keep].tocsc()
    size = a.shape[0]
    count = int(min(count, MAX_MODES, size - 1))
    none = np.zeros(0), np.zeros((0, n, d))
    if count < 1 or not state.tension_max > 0:
        return none
    sigma = -4.0 * d * float(state.tension_max)
    try:
        values, vectors = spla.eigsh(
            a, k=count, sigma=sigma, which="LM", v0=np.ones(size), maxiter=EIGEN_ITERATIONS
        )
    except spla.ArpackNoConvergence as exc:
        values, vectors = exc.eigenvalues, exc.eigenvectors
    except (RuntimeError, ValueError):  # a singular shifted matrix: no mode to offer
        return none
    order = np.argsort(values)
    values, vectors = values[order], vectors[:, order]
    negative = values < 0
    if not negative.any():
        return none
    modes = np.zeros((int(negative.sum()), n * d))
    modes[:, dofs[keep]] = vectors[:, negative].T
    return values[negative], modes.reshape(-1, n, d)


def _energy(hi, lo, diameters, box_length, candidates, stable) -> float:
    """The energy of the overlapping pairs among ``stable`` particles: a rattler the
    stable ones move into gets out of their way (FIRE moves it after the descent), so
    its pairs are no part of the landscape the mode descends."""
    overlap = pair_geometry(hi, lo, diameters, float(box_length), candidates)[0]
    among = stable[candidates[:, 0]] & stable[candidates[:, 1]]
    return float(np.sum(np.where(among & (overlap > 0), overlap, 0.0) ** 2))


def first_step(energy: float, curvature: float) -> float:
    """The first displacement of :func:`descend` along a unit mode of ``curvature`` < 0:
    where the energy falls by :data:`FIRST_DROP` of ``energy``, far above its float64
    resolution and far below any contact the mode might close. (The median overlap
    times the diameter, tried first, overshot such a contact at d = 3, N = 1024, seed 2,
    k = -50 of the medium scene: a pair 1e-6 from touching blocks the mode, and the energy
    rose both ways from the first step.)"""
    if not (energy > 0 and curvature < 0):
        return 0.0
    return float(np.sqrt(2.0 * FIRST_DROP * energy / -curvature))


def descend(hi, lo, diameters, box_length, mode, scale: float, skin: float, stable=None):
    """The lowest-energy point of x + t ``mode`` over t = +-scale 2^j (j = 0, 1, ...),
    each way until the energy rises: (hi, lo, t, energy drop relative to the start).

    ``scale`` is the first displacement (:func:`first_step`); ``stable`` (default:
    every particle) the particles whose pairs count in the energy (see :func:`_energy`:
    with the rattlers' pairs in it, the energy rose along a mode of curvature -6e-6 at
    d = 3, N = 1024, seed 2, k = -50 of the medium scene, where stable particles pressed
    into rattlers held still); ``skin`` (absolute) the neighbour list's, rebuilt when a
    step moves a particle further than half of it. Returns t = 0 where neither way goes down.
    """
    box_length = float(box_length)
    mode = np.asarray(mode, dtype=np.float64)
    reach = float(np.sqrt(np.max(np.sum(mode * mode, axis=1))))  # largest particle move per t
    if reach == 0 or not scale > 0:
        return hi, lo, 0.0, 0.0
    t_max = MAX_MOVE * float(np.min(diameters)) / reach
    stable = np.ones(len(hi), dtype=bool) if stable is None else np.asarray(stable, dtype=bool)
    candidates = build_pairs(hi, diameters, box_length, skin)
    start = _energy(hi, lo, diameters, box_length, candidates, stable)
    best_t, best_e = 0.0, start
    for sign in (1.0, -1.0):
        near, previous = candidates, start
        for j in range(MAX_DOUBLINGS):
            t = sign * scale * 2.0**j
            if abs(t) > t_max:
                break
            trial_hi, trial_lo = dd_add(hi, lo, t * mode)
            if abs(t) * reach > 0.5 * skin:  # the list of the start no longer holds
                near = build_pairs(trial_hi, diameters, box_length, skin)
            energy = _energy(trial_hi, trial_lo, diameters, box_length, near, stable)
            if energy >= previous:
                break
            previous = energy
            if energy < best_e:
                best_t, best_e = t, energy
    if best_t == 0.0:
        return hi, lo, 0.0, 0.0
    new_hi, new_lo = dd_add(hi, lo, best_t * mode)
    return new_hi, new_lo, best_t, (start - best_e) / start if start > 0 else 0.0


# counters of a step's work that add up over its escapes
_COUNTS = ("fire_iterations", "newton_iterations", "pair_evaluations", "factorizations")


def leave_saddles(settings, found: dict, P_target: float, box_length: float) -> dict:
    """``found`` (what a ladder step's pressure control returns) with its packing moved
    off a saddle, if it is one; adds ``saddle_escapes`` and ``negative_modes``.

    ``found["response"]`` (the linear response of its packing, computed here where it is
    missing) tells by its factor's inertia whether the packing is a minimum. A saddle is
    left along its lowest mode (:func:`descend`), relaxed by FIRE at the same diameters
    (FIRE first: Newton from there could converge back onto the saddle) and brought to
    ``P_target`` by :func:`jamming.packings.secant.target_pressure`, FIRE first in each
    trial too (a decompression by Newton from the relaxed packing went back onto a
    saddle three times in a row at d = 4, N = 256, seed 0, k = -97). A rearrangement
    that unjams the packing raises :class:`BranchEndError` with the unjammed state, as a
    decompression that unjams does, for the ladder to re-jam.
    """
    d, L = settings.d, float(box_length)
    options = options_of(settings)
    fire_first = dataclasses.replace(
        options,
        newton_first_below=0.0,
        fire_tolerance=ESCAPE_FIRE_TOLERANCE,
        max_fire_iterations=min(options.max_fire_iterations, ESCAPE_FIRE_ITERATIONS),
    )
    escapes = 0
    while True:
        trial = found["trial"]
        D = np.asarray(trial.diameters, dtype=np.float64)
        hi, lo = trial.result.positions, trial.result.positions_lo
        skin = options.skin / 6 * float(D.min())
        response = found.get("response")
        if response is None:
            response = linear_response(hi, lo, D, L, skin)
            found["factorizations"] = found.get("factorizations", 0) + 1
            found["response"] = response
        negative = response.factor.negative
        found["saddle_escapes"] = escapes
        found["negative_modes"] = -1 if negative is None else int(negative)
        if not negative or escapes >= MAX_ESCAPES:
            return found
        values, modes = negative_modes(hi, D, L, response.state, negative)
        if not len(modes):
            return found
        scale = first_step(response.state.energy, float(values[0]))
        start_hi, start_lo, t, _ = descend(
            hi, lo, D, L, modes[0], scale, options.skin * D.min(), response.state.stable
        )
        if t == 0.0:
            return found
        escapes += 1
        try:
            relaxed = minimize(start_hi, D, L, fire_first, positions_lo=start_lo)
        except MinimizationError:
            return found  # kept, and recorded as the saddle it is
        if not relaxed.jammed:
            raise BranchEndError(
                f"{describe(settings, P_target)}: the packing at P={trial.P:.6g} is a saddle"
                " and unjams where it rearranges",
                {"positions": relaxed.positions, "diameters": D, "phi": trial.phi},
            )
        moved = Trial(relaxed, D, L, d)
        spent = {key: getattr(relaxed, key) for key in _COUNTS}
        if abs(moved.P / P_target - 1) <= settings.P_tolerance:
            again = {"trial": moved, "adjustments": 0, "dP_dphi": found["dP_dphi"], **spent}
        else:
            base = {
                "positions": relaxed.positions,
                "positions_lo": relaxed.positions_lo,
                "diameters": D,
                "phi": moved.phi,
                "P": moved.P,
                "box_length": L,
            }
            again = target_pressure(
                settings, base, P_target, found["dP_dphi"], relax_options=fire_first
            )
            for key in _COUNTS:
                again[key] = again.get(key, 0) + spent[key]
        for key in (*_COUNTS, "adjustments"):
            again[key] = again.get(key, 0) + found.get(key, 0)
        again["fire_fallback"] = max(1, int(found.get("fire_fallback", 0)))
        again["response"] = None
        found = again
