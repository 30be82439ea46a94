"""Pressure control of one ladder step by a safeguarded secant in phi (the ``"secant"``
protocol, and the fallback of the ``"continuation"`` one where a prediction fails).

Every trial is a full minimisation (:func:`jamming.packings.minimize.minimize`: Newton
first where the start is close, FIRE where not) of the start packing at new diameters;
:func:`target_pressure` explains the safeguards. A decompression whose branch of P(phi)
ends above the target raises :class:`BranchEndError`, which carries the unjammed
configuration for the ladder to re-jam.

This module must not decide the ladder's targets or its low end, nor write files.
"""

from __future__ import annotations

import numpy as np

from jamming.packings.minimize import MinimizationError, MinimizeOptions, minimize
from jamming.packings.potential import mean_particle_volume, packing_fraction

__all__ = [
    "BRANCH_END_BASES",
    "BranchEndError",
    "ConvergenceError",
    "Trial",
    "describe",
    "minimize_or_fail",
    "options_of",
    "scale_to",
    "target_pressure",
]


class ConvergenceError(RuntimeError):
    """A ladder step could not be converged; the finished steps stay in the checkpoint."""


class BranchEndError(ConvergenceError):
    """Decompression: the followed branch of P(phi) ends (unjams) above the target P.

    ``unjammed``: the last unjammed trial as a dict (``positions``, ``diameters``,
    ``phi``), from which the ladder re-jams; where every failed trial below the base was
    one that did not minimise, the state FIRE left the last of them in; None where there
    is neither.
    """

    def __init__(self, message: str, unjammed: dict | None = None):
        super().__init__(message)
        self.unjammed = unjammed


BRANCH_END_BASES = 3  # successive jammed packings whose decompression unjams: the branch ends
# A trial whose minimisation fails with a residual below this stalled in Newton's polish
# (FIRE alone stops at 1e-4..1e-7; an unjammed trial ends with zero energy, no error):
# a jammed packing, not a bound on the branch.
STALLED_POLISH = 1e-6
# ...but only this many times per step: after that many halvings (1/16 of the first
# step) the stall is not a coincidence of where the step ends, and the trial counts as
# not minimising, as any other (d=3, N=256, seed=1, k=-53 of the default scene: 24
# stalled halvings used up every adjustment and failed the job)
MAX_STALLED_HALVINGS = 4


def scale_to(diameters: np.ndarray, phi_from: float, phi_to: float, d: int) -> np.ndarray:
    return diameters * (phi_to / phi_from) ** (1.0 / d)


def describe(settings, P_target: float) -> str:
    return f"d={settings.d}, N={settings.N}, seed={settings.seed}, target P={P_target:.6g}"


class Trial:
    """One minimised packing at one phi."""

    def __init__(self, result, diameters, box_length, d):
        self.result = result
        self.diameters = diameters
        self.phi = packing_fraction(diameters, box_length, d)
        vp = mean_particle_volume(diameters, d)
        self.P = vp * result.virial / (d * box_length**d) if result.jammed else 0.0
        self.vp = vp


def minimize_or_fail(
    settings,
    positions,
    positions_lo,
    diameters,
    box_length,
    P_target,
    options,
    previous_diameters=None,
):
    try:
        return minimize(
            positions,
            diameters,
            box_length,
            options,
            positions_lo=positions_lo,
            previous_diameters=previous_diameters,
        )
    except MinimizationError as exc:
        raise ConvergenceError(
            f"{describe(settings, P_target)}: {exc} (residual reached {exc.residual:.3g},"
            f" tolerance {settings.residual_tolerance:g})"
        ) from None


def options_of(settings) -> MinimizeOptions:
    return MinimizeOptions(
        tolerance=settings.residual_tolerance, max_fire_iterations=settings.max_fire_iterations
    )


def target_pressure(
    settings,
    start: dict,
    P_target: float,
    slope: float,
    preconditioner=None,
    relax_options: MinimizeOptions | None = None,
) -> dict:
    """Secant in phi from the packing ``start`` to |P/P_target - 1| <= P_tolerance.

    Every trial starts from the latest jammed trial and the secant step is taken from
    that trial's own (phi, P): when a decompression triggers a rearrangement, P(phi)
    jumps to another branch, and a bracket that mixed both branches would bisect for
    ever; following the latest branch converges (compressing a stable packing is
    smooth). Only an unjammed trial (P = 0) bounds phi from below, and only for trials
    from the same start packing: a large decompression of one packing can unjam at a phi
    where the branch reached by smaller steps is still jammed (d=2, N=256, seed=3,
    k=-11: from k=-10 phi=0.8503076 unjams, the branch followed from 0.85054 has
    P=0.002836 there and reaches the target 0.0028184 below it). A bound from an
    earlier start therefore does not clamp the secant; the trial from the current
    start is made, and if it unjams too it becomes the bound for that start.

    ``preconditioner`` (a Newton factorisation of a nearby packing) is handed to every
    minimisation. ``relax_options``: the options of every trial, which then relaxes
    from the start with no margin network (the way off a saddle,
    :mod:`jamming.packings.saddle`: Newton from the start could converge back onto it).
    A trial whose minimisation does not converge is never kept; it bounds phi like an
    unjammed one (or, above the start, halves the step). When decompressions of
    ``BRANCH_END_BASES`` successive jammed packings with P > P_target all unjam (or fail
    to minimise), the branch ends above the target: :class:`BranchEndError` (d=2, N=128,
    seed=2, k=-52: the Delta Z = 1 branch ends between P = 2.59e-5 and 2.57e-5, target
    2.51e-5; below it the packing unjams completely).
    """
    d, L = settings.d, start["box_length"]
    options = options_of(settings) if relax_options is None else relax_options
    base_pos, base_lo = start["positions"], start["positions_lo"]
    phi0, D0 = start["phi"], start["diameters"]
    base_D = D0
    base_phi, base_P = phi0, start["P"]
    unjammed_phi = None  # largest phi found unjammed from the current base
    base_id = unjammed_base = 0  # attempt that produced the base / the unjammed bound
    ended_bases = set()  # bases (with P > P*) from which a decompression unjammed
    phi = phi0 + (P_target - start["P"]) / slope
    fire_its = newton_its = pair_evals = factorizations = 0
    last = "no trial"
    unjammed = None  # the last unjammed trial: where a re-jam starts
    unminimised = None  # else the last trial below the base that did not minimise
    stalled = 0
    for attempt in range(1, settings.max_adjustments + 1):
        if unjammed_phi is not None and unjammed_base == base_id and phi <= unjammed_phi:
            phi = 0.5 * (unjammed_phi + base_phi)
        D = scale_to(D0, phi0, phi, d)
        try:
            result = minimize(
                base_pos,
                D,
                L,
                options,
                positions_lo=base_lo,
                previous_diameters=base_D if relax_options is None else None,
                preconditioner=preconditioner,
            )
        except MinimizationError as exc:
            # no converged state at this phi from this base (seen next to the end of a
            # branch, where FIRE crawls): as good as unjammed for the bound, never saved
            fire_its += exc.fire_iterations
            newton_its += exc.newton_iterations
            trial = None
            phi = packing_fraction(D, L, d)
            last = f"last trial phi={phi:.10g} did not minimise: {exc}"
            if exc.positions is not None and phi < base_phi:
                unminimised = {"positions": exc.positions, "diameters": D, "phi": phi}
            if exc.residual <= STALLED_POLISH and stalled < MAX_STALLED_HALVINGS:
                # jammed, and Newton got close but stalled (a contact at r = s flickers
                # in and out of its active set): no bound, a smaller step from the base,
                # whose end lies off that coincidence (d=3, N=1024, seed=0, k=-379 on the
                # continuation's path: three such trials ended the way down at Delta Z=7)
                phi = 0.5 * (phi + base_phi)
                stalled += 1
                continue
        else:
            trial = Trial(result, D, L, d)
            fire_its += result.fire_iterations
            newton_its += result.newton_iterations
            pair_evals += result.pair_evaluations
            factorizations += result.factorizations
            phi = trial.phi
            last = (
                f"last P={trial.P:.6g}, |P/P*-1|={abs(trial.P / P_target - 1):.3g},"
                f" tolerance {settings.P_tolerance:g}; residual reached {result.residual:.3g}"
            )
        if trial is not None and trial.result.jammed:
            s = (trial.P - base_P) / (phi - base_phi) if phi != base_phi else np.nan
            # a secant across a jump in P(phi) is not a slope of either branch
            if np.isfinite(s) and 0.1 * slope < s < 10 * slope:
                slope = s
            if abs(trial.P / P_target - 1) <= settings.P_tolerance:
                return {
                    "trial": trial,
                    "adjustments": attempt,
                    "fire_iterations": fire_its,
                    "newton_iterations": newton_its,
                    "pair_evaluations": pair_evals,
                    "dP_dphi": slope,
                    "factorizations": factorizations,
                    "fire_fallback": 0,
                }
            base_pos, base_lo, base_D = trial.result.positions, trial.result.positions_lo, D
            base_phi, base_P, base_id = phi, trial.P, attempt
            phi = phi + (P_target - trial.P) / slope
        elif phi < base_phi:
            if trial is not None:
                unjammed = {"positions": trial.result.positions, "diameters": D, "phi": phi}
            fresh = unjammed_phi is None or unjammed_base != base_id
            unjammed_phi = phi if fresh else max(unjammed_phi, phi)
            unjammed_base = base_id
            if base_P > P_target:
                ended_bases.add(base_id)
            if len(ended_bases) >= BRANCH_END_BASES:
                raise BranchEndError(
                    f"{describe(settings, P_target)}: the branch ends above the target: decompressing"
                    f" {len(ended_bases)} successive packings (the last at phi={base_phi:.10g},"
                    f" P={base_P:.6g}) below phi={unjammed_phi:.10g} unjams or does not minimise"
                    f" ({last})",
                    # Where no trial came back unjammed, FIRE's end state of one that did
                    # not minimise (it crawled next to the branch's end, d=2, N=1024,
                    # seed=1, k=-62) is where the re-jam starts: it is below the branch.
                    unjammed if unjammed is not None else unminimised,
                )
            phi = 0.5 * (unjammed_phi + base_phi)
        elif trial is None:
            phi = 0.5 * (phi + base_phi)  # failed above the base: halve the step
        else:
            phi = phi * 1.01
    raise ConvergenceError(
        f"{describe(settings, P_target)}: pressure not reached in {settings.max_adjustments}"
        f" density adjustments ({last}; {stalled} trials stalled in Newton's polish)"
    )
