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
from jamming.packings.precise import accumulate_forces
from jamming.packings.secant import Trial, options_of, target_pressure

__all__ = ["CORRECTOR_ITERATIONS", "Response", "continue_step", "linear_response"]

CORRECTOR_ITERATIONS = 10  # Newton iterations of one corrector before the fallback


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
    # A rattler's solution rides on the small spring that keeps its block regular (it
    # would slide far, or stay where stable particles move into it): it moves with the
    # stable particles it touches instead, and stays put where it touches none.
    rattler = ~state.stable
    if rattler.any():
        dx[rattler] = 0.0
        ends = state.pairs
        sums = np.zeros_like(dx)
        count = np.zeros(n)
        for a, b in ((0, 1), (1, 0)):
            mine = rattler[ends[:, a]] & state.stable[ends[:, b]]
            np.add.at(sums, ends[mine, a], dx[ends[mine, b]])
            np.add.at(count, ends[mine, a], 1.0)
        moved = count > 0
        dx[moved] = sums[moved] / count[moved, None]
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


def _correct(settings, response, D0, L, skin, P_target, slope, curvature, counts, bend=None):
    """Predictor-corrector trials on the branch of ``response``; None where one fails.

    A trial whose Newton corrector fails (the predicted network is not stable: contacts
    the step opened leave a particle to rearrange) is relaxed by FIRE from the
    predicted packing instead, and Newton polishes from there; each such trial counts
    as a ``fire_fallback``.
    """
    d = settings.d
    options = options_of(settings)
    fire_first = dataclasses.replace(options, newton_first_below=0.0)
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
        hi, lo = dd_add(base_hi, base_lo, move)
        # one factorisation at most (where CG on the previous packing's does not
        # converge); it then preconditions the rest of the step
        workspace = {"preconditioner": preconditioner, "max_factorizations": 1, "recycle": True}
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
        if not ok:
            fallbacks += 1
            try:
                relaxed = minimize(
                    hi, D, L, fire_first, positions_lo=lo, preconditioner=preconditioner
                )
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
        # secant in phi from the corrected packing: the slope there from the chord
        # through the base (2 chord - slope for a quadratic), if it is one of this branch
        chord = (P - base_P) / (phi - base_phi) if phi != base_phi else slope
        local = 2.0 * chord - slope
        if np.isfinite(local) and 0.5 * slope < local < 2.0 * slope:
            slope = local
        base_hi, base_lo, base_D, base_phi, base_P = hi, lo, D, phi, P
        delta = (P_target - P) / slope
    return None
