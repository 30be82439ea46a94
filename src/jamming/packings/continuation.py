"""One ladder step by continuation: predict the packing at the next pressure from the
linear response of its contact network, correct with Newton, and fall back to the
secant-and-FIRE path (:mod:`jamming.packings.secant`) only where that fails.

Let all diameters be lambda D (lambda = (phi / phi_0)^(1/d)). At a minimum the net
forces vanish, F(x(lambda), lambda) = 0, so along the branch

    H dx/dlambda = dF/dlambda,   dP/dlambda = d P + Vp / (d V) dW/dlambda,

with H the Hessian Newton factorises anyway and W = sum f r the virial
(:func:`linear_response`). The step's phi comes from P(phi) to second order (the
slope above and, where it fits, the curvature from the step before), the positions
from x + dx/dlambda (lambda - 1), and Newton corrects both to the residual tolerance,
in chord iterations on the factorisation of the previous packing while they contract
fast. The secant in phi stays the pressure control: a corrected packing off by more
than ``P_tolerance`` is moved again along the tangent. The accepted packing gets its
own linear response, whose factorisation tells it is a minimum (no negative pivot)
and which serves the next step, so each step factorises about once.

Where the prediction fails (Newton does not converge, the contact set keeps changing,
the result is no minimum: a rearrangement) the step is redone from the previous
packing by :func:`jamming.packings.secant.target_pressure` and counted as a
``fire_fallback``.

Everything a step uses is recomputed from the stored previous packing (the linear
response of the accepted packing is a pure function of what is stored), so a resumed
ladder gives the same bits as an uninterrupted one.

This module must not decide the ladder's targets or its low end, nor write files.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from jamming.packings.minimize import MinimizationError, MinimizeResult, minimize
from jamming.packings.neighbors import build_pairs
from jamming.packings.newton import (
    Factor,
    NetworkState,
    dd_add,
    network_state,
    newton_polish,
    wrap_into_box,
)
from jamming.packings.potential import mean_particle_volume, packing_fraction
from jamming.packings.precise import accumulate_forces, pair_geometry
from jamming.packings.secant import Trial, options_of, target_pressure

__all__ = ["CORRECTOR_ITERATIONS", "Response", "continue_step", "linear_response"]

CORRECTOR_ITERATIONS = 10  # Newton iterations of one corrector before the fallback
CORRECTOR_FACTORIZATIONS = 1  # factorisations of one corrector (CG on the last one between)
RATTLER_PASSES = 4  # passes of the predictor's move of rattlers out of contact


@dataclass
class Response:
    """The linear response of a packing's contact network to a change of diameters."""

    hi: np.ndarray  # the packing, double-double
    lo: np.ndarray
    state: NetworkState
    factor: Factor
    dx_dlambda: np.ndarray  # (N, d)
    P: float
    phi: float
    dP_dphi: float

    @property
    def is_minimum(self) -> bool:
        """No negative pivot (unknown, so assumed, where the solver is iterative)."""
        return self.factor.negative in (None, 0) and bool(self.state.stable.any())


def linear_response(hi, lo, diameters, box_length, skin: float, factor=None) -> Response:
    """dx/dlambda and dP/dphi of the packing (hi, lo) on its own contact network.

    ``skin`` (absolute) as Newton's candidate list; ``factor``: one to reuse (it must be
    of this very packing's network, else a new one is made).
    """
    hi = np.ascontiguousarray(hi, dtype=np.float64)
    lo = np.ascontiguousarray(lo, dtype=np.float64)
    n, d = hi.shape
    box_length = float(box_length)
    candidates = build_pairs(hi, diameters, box_length, skin)
    state = network_state(hi, lo, diameters, box_length, candidates)
    if factor is None or factor.key != state.pairs.tobytes():
        factor = Factor(hi, diameters, box_length, state)
    # Only the stable network responds: a rattler is free to move out of a contact as
    # the diameters grow, so its contacts' forces stay ~0 (they neither push on the
    # stable particles nor add to dP/dlambda).
    stable = state.stable
    use = state.mask & stable[candidates[:, 0]] & stable[candidates[:, 1]]
    s = 0.5 * (diameters[candidates[use, 0]] + diameters[candidates[use, 1]])
    r = state.distance[use]
    # f = 2 (1 - r/s) / s with s = lambda s_0: s df/ds = -2/s + 4 r/s^2
    g = -2.0 / s + 4.0 * r / s**2
    dx = factor.solve(accumulate_forces(n, candidates, use, g, state.normal))
    _rattler_response(dx, state, diameters)
    pairs = candidates[use]
    dr = np.einsum("ij,ij->i", state.normal[use], dx[pairs[:, 1]] - dx[pairs[:, 0]])
    # W = sum f r over the stable network (the rattlers' part stays ~0):
    # dW/dlambda = sum r s df/ds + (f + r df/dr) dr/dlambda
    dW = float(np.sum(r * g + (2.0 / s - 4.0 * r / s**2) * dr))
    vp = mean_particle_volume(diameters, d)
    volume = box_length**d
    P = vp * state.virial / (d * volume)
    phi = packing_fraction(diameters, box_length, d)
    dP_dlambda = d * P + vp * dW / (d * volume)
    return Response(hi, lo, state, factor, dx, P, phi, dP_dlambda / (d * phi))


def _rattler_response(dx, state, diameters) -> None:
    """dx/dlambda of the rattlers, in place: each keeps the gaps to the stable particles
    it touches (r - s constant to first order: n.(dx_j - dx_i) = s_ij per unit lambda,
    the minimum-norm solution of those <= d equations); one that touches none stays put.

    Why: a rattler's own solution rides on the small spring that keeps its block
    regular, so it would slide far, or stay where stable particles move into it. (The
    tangent of a contact of zero force is only first order: where the prediction still
    leaves a rattler overlapping, :func:`_clear_rattlers` moves it out.)
    """
    rattler = ~state.stable
    if not rattler.any():
        return
    dx[rattler] = 0.0
    pairs = state.pairs
    # the network's pairs are a subset of the candidates: their normals and distances
    i, j = pairs[:, 0], pairs[:, 1]
    rows = np.flatnonzero(state.mask)
    normal = state.normal[rows]
    s = 0.5 * (diameters[i] + diameters[j])
    # both orientations: the rattler first, then the stable particle it touches, and the
    # unit vector from the rattler to it
    first = rattler[i] & state.stable[j]
    second = rattler[j] & state.stable[i]
    who = np.concatenate([i[first], j[second]])
    other = np.concatenate([j[first], i[second]])
    towards = np.concatenate([normal[first], -normal[second]])
    gap = np.concatenate([s[first], s[second]])
    for particle in np.unique(who):
        here = who == particle
        rhs = np.einsum("ij,ij->i", towards[here], dx[other[here]]) - gap[here]
        dx[particle] = np.linalg.lstsq(towards[here], rhs, rcond=None)[0]


def _clear_rattlers(hi, lo, diameters, box_length, rattler, skin, clearance):
    """Move each rattler that a predicted packing leaves overlapping other particles
    back out of contact (r = s (1 + clearance) on those pairs, the minimum-norm move;
    two rattlers in contact share it): in the minimum a rattler carries no force, so
    wherever the stable particles moved into it, it was pushed. (Just out of contact
    rather than touching, r = s: a pair at r = s flickers in and out of Newton's active
    set, and each flicker damps a step.)

    Why: on the isostatic branch at N = 1024, d = 3 the predicted positions of the
    stable particles are good to ~3e-11 (second order), but a rattler the stable
    particles move into was left 1e-7 inside one: a predicted residual of 1 instead
    of ~1e-6. And an overlapping pair of rattlers is, for Newton, a force held only by
    the small regularising spring of their blocks: its first step flung them into
    their neighbours. Either cost two to five Newton iterations every other step.
    """
    if not rattler.any():
        return hi, lo
    candidates = build_pairs(hi, diameters, float(box_length), skin)
    # the pairs a rattler is in: with a stable particle (the rattler moves the whole
    # gap) and with another rattler (each moves half of it)
    involved = candidates[rattler[candidates[:, 0]] | rattler[candidates[:, 1]]]
    if not len(involved):
        return hi, lo
    ends, sign, share = [], [], []
    for a, direction in ((0, -1.0), (1, 1.0)):  # the normal points from end 0 to end 1
        mine = rattler[involved[:, a]]
        both = rattler[involved[:, 0]] & rattler[involved[:, 1]]
        ends.append(np.flatnonzero(mine))
        sign.append(np.full(mine.sum(), -direction))  # from the rattler to the other
        share.append(np.where(both[mine], 0.5, 1.0))
    rows, sign, share = np.concatenate(ends), np.concatenate(sign), np.concatenate(share)
    who = np.concatenate([involved[ends[0], 0], involved[ends[1], 1]])
    s = 0.5 * (diameters[involved[rows, 0]] + diameters[involved[rows, 1]])
    held = np.zeros(len(rows), dtype=bool)  # pairs the rattler is kept clear of
    # Moving a rattler out of one particle can push it into another of its cage: a few
    # passes, each keeping the pairs cleared before at their clearance.
    for _ in range(RATTLER_PASSES):
        overlap, _, normal = pair_geometry(hi, lo, diameters, float(box_length), involved)
        hit = overlap[rows] > 0
        if not hit.any():
            break
        held |= hit
        towards = sign[:, None] * normal[rows]  # rattler -> other
        # r shrinks by towards . move: towards . move = -depth gives r = s (1 + clearance)
        depth = share * (overlap[rows] + clearance) * s
        move = np.zeros_like(hi)
        for particle in np.unique(who[hit]):
            here = held & (who == particle)
            move[particle] = np.linalg.lstsq(towards[here], -depth[here], rcond=None)[0]
        hi, lo = dd_add(hi, lo, move)
    return hi, lo


def _phi_step(dP: float, slope: float, curvature: float) -> float:
    """delta phi with P + slope delta + curvature delta^2 = P + dP (the root near dP/slope)."""
    linear = dP / slope
    if curvature == 0.0 or abs(curvature * linear**2) > 0.2 * abs(dP):
        return linear
    disc = slope * slope + 4.0 * curvature * dP
    if disc <= 0:
        return linear
    return 2.0 * dP / (slope + np.sqrt(disc))


def continue_step(settings, previous: dict, before: dict | None, P_target: float, response=None):
    """Step to P_target from the stored packing ``previous`` (``before``: the step
    before it, for the curvature of P(phi)); ``response``: the linear response of
    ``previous`` if already known (else it is recomputed, bitwise the same, and not
    counted: the step that made ``previous`` counted it, so that a resumed ladder
    records the same counts). Returns what :func:`target_pressure` returns, plus
    ``fire_fallback``, ``factorizations`` and ``response`` (that of the new packing)."""
    options = options_of(settings)
    L = float(previous["box_length"])
    D0 = np.asarray(previous["diameters"], dtype=np.float64)
    skin = options.skin / 6 * float(D0.min())
    if response is None:  # not counted: the step that made ``previous`` counted it
        response = linear_response(previous["positions"], previous["positions_lo"], D0, L, skin)
    slope = response.dP_dphi
    curvature = 0.0
    if before is not None and np.isfinite(slope) and slope > 0:
        dphi = before["phi"] - response.phi
        if dphi != 0:
            curvature = (before["P"] - response.P - slope * dphi) / dphi**2
    counts = {"newton_iterations": 0, "factorizations": 0}
    bend = _position_curvature(settings, response, previous, before, L)
    if np.isfinite(slope) and slope > 0 and response.is_minimum:
        found = _correct(settings, response, D0, L, skin, P_target, slope, curvature, counts, bend)
        if found is not None:
            return found
    # the prediction failed (a rearrangement): the secant and FIRE from the stored packing
    guess = slope if np.isfinite(slope) and slope > 0 else previous["dP_dphi"]
    preconditioner = response.factor if response.factor.negative in (None, 0) else None
    found = target_pressure(settings, previous, P_target, guess, preconditioner)
    trial = found["trial"]
    found["response"] = linear_response(
        trial.result.positions, trial.result.positions_lo, trial.diameters, L, skin
    )
    found["newton_iterations"] += counts["newton_iterations"]
    found["factorizations"] += counts["factorizations"] + 1
    found["fire_fallback"] = 1
    return found


def _position_curvature(settings, response, previous, before, L):
    """d^2x/dlambda^2 / 2 of the stable particles from the step before (None where that
    step was on another network): the positions then come to second order, too."""
    if before is None or previous.get("contacts_opened", 1) + previous.get("contacts_closed", 1):
        return None
    d = settings.d
    lam = (before["phi"] / response.phi) ** (1.0 / d) - 1.0
    if lam == 0:
        return None
    shift = (before["positions"] - response.hi) + (before["positions_lo"] - response.lo)
    shift -= L * np.floor(shift / L + 0.5)  # the minimum image: displacements are tiny
    bend = (shift - response.dx_dlambda * lam) / lam**2
    bend[~response.state.stable] = 0.0  # rattlers wander: no curvature to speak of
    if not np.all(np.isfinite(bend)):
        return None
    return bend


def _clearance(response) -> float:
    """How far (relative) a rattler pushed by the prediction is put out of contact: far
    below the stable contacts' overlaps, far above the positions' resolution."""
    touching = response.state.overlap[response.state.mask]
    return 0.1 * float(np.median(touching)) if len(touching) else 0.0


def _correct(settings, response, D0, L, skin, P_target, slope, curvature, counts, bend=None):
    """Predictor-corrector trials on the branch of ``response``; None where one fails.

    A trial whose Newton corrector fails (the predicted network is not stable: contacts
    the step opened leave a particle to rearrange) is relaxed by FIRE from the
    predicted packing instead, and Newton polishes from there; each such trial counts
    as a ``fire_fallback``. The corrector gives up at the first sign that the predicted
    network is indefinite (its Newton would factorise a saddle, and fail). A relaxed
    packing off the target pressure becomes the base of the next trials with its own
    linear response: after the rearrangement the tangent, the slope and the
    factorisation of the packing before it no longer fit (at d = 5, N = 1024, P ~ 1e-2
    a step opens and closes hundreds of contacts, and with the old ones every later
    trial met an indefinite network, and a second FIRE relaxation).
    """
    d = settings.d
    options = options_of(settings)
    fire_first = dataclasses.replace(options, newton_first_below=0.0)
    clearance = _clearance(response)
    base_hi, base_lo = response.hi, response.lo
    base_D, base_phi, base_P = D0, response.phi, response.P
    delta = _phi_step(P_target - base_P, slope, curvature)
    fire_its = fallbacks = 0
    preconditioner = response.factor
    for attempt in range(1, settings.max_adjustments + 1):
        phi = base_phi + delta
        if not phi > 0:
            return None
        scale = (phi / base_phi) ** (1.0 / d)
        D = base_D * scale
        move = response.dx_dlambda * (scale - 1.0)
        if bend is not None and attempt == 1:
            second = bend * (scale - 1.0) ** 2
            if np.abs(second).max() < np.abs(move).max():  # else no Taylor series
                move = move + second
        raw = dd_add(base_hi, base_lo, move)
        cleared = _clear_rattlers(*raw, D, L, ~response.state.stable, skin, clearance)
        # Newton from the prediction with its rattlers cleared; where that fails, from
        # the prediction as it was (a rattler in a tight cage can be cleared into a
        # worse start: d=3, N=1024, seed=1, 20 per decade, k=-111), then the fallback
        starts = [cleared] if cleared[0] is raw[0] else [cleared, raw]
        for hi, lo in starts:
            # one factorisation at most (where CG on the previous packing's does not
            # converge); it then preconditions the rest of the step
            workspace = {
                "preconditioner": preconditioner,
                "max_factorizations": CORRECTOR_FACTORIZATIONS,
                "recycle": True,
                "stop_if_indefinite": True,
            }
            hi, lo, state, its, ok = newton_polish(
                hi,
                lo,
                D,
                L,
                settings.residual_tolerance,
                CORRECTOR_ITERATIONS,
                options.max_contact_changes,
                options.skin / 6,
                0.0,
                workspace,
            )
            counts["newton_iterations"] += its
            counts["factorizations"] += workspace["factorizations"]
            preconditioner = workspace.get("factor", preconditioner)
            if ok:
                break
        if not ok:
            fallbacks += 1
            # FIRE moves the particles through the rearrangement: no factorisation made
            # before it fits the packing it ends in, so its Newton polish starts afresh
            # (and recycles its own first factorisation)
            try:
                relaxed = minimize(hi, D, L, fire_first, positions_lo=lo, recycle=True)
            except MinimizationError:
                return None
            fire_its += relaxed.fire_iterations
            counts["newton_iterations"] += relaxed.newton_iterations
            counts["factorizations"] += relaxed.factorizations
            if not relaxed.jammed:
                return None  # unjammed at this phi: the secant path bounds and re-jams
            hi, lo = relaxed.positions, relaxed.positions_lo
            state_energy, state_virial = relaxed.energy, relaxed.virial
            residual, n_stable = relaxed.residual, relaxed.n_stable
        else:
            if not state.stable.any():
                return None
            hi, lo = wrap_into_box(hi, lo, L)
            state_energy, state_virial = state.energy, state.virial
            residual, n_stable = state.residual, int(state.stable.sum())
        phi = packing_fraction(D, L, d)
        vp = mean_particle_volume(D, d)
        P = vp * state_virial / (d * L**d)
        if abs(P / P_target - 1) <= settings.P_tolerance:
            accepted = linear_response(hi, lo, D, L, skin)
            counts["factorizations"] += 1
            if not accepted.is_minimum:
                return None  # a saddle: the branch followed is not a stable one
            result = MinimizeResult(
                hi,
                lo,
                state_energy,
                state_virial,
                residual,
                n_stable,
                True,
                fire_its,
                counts["newton_iterations"],
                0,
                counts["factorizations"],
            )
            return {
                "trial": Trial(result, D, L, d),
                "adjustments": attempt,
                "fire_iterations": fire_its,
                "newton_iterations": counts["newton_iterations"],
                "pair_evaluations": 0,
                "dP_dphi": accepted.dP_dphi,
                "fire_fallback": fallbacks,
                "factorizations": counts["factorizations"],
                "response": accepted,
            }
        if not ok:
            # a new branch: the next trials predict from the relaxed packing's own
            # linear response, as a step from it would
            response = linear_response(hi, lo, D, L, skin)
            counts["factorizations"] += 1
            if not (response.is_minimum and np.isfinite(response.dP_dphi)):
                return None
            if response.dP_dphi > 0:
                slope = response.dP_dphi
            preconditioner = response.factor
            clearance = _clearance(response)
            hi, lo = response.hi, response.lo
        else:
            # secant in phi from the corrected packing: the slope there from the chord
            # through the base (2 chord - slope for a quadratic), if it is one of this
            # branch
            chord = (P - base_P) / (phi - base_phi) if phi != base_phi else slope
            local = 2.0 * chord - slope
            if np.isfinite(local) and 0.5 * slope < local < 2.0 * slope:
                slope = local
        base_hi, base_lo, base_D, base_phi, base_P = hi, lo, D, phi, P
        delta = (P_target - P) / slope
    return None
