"""Energy minimisation of a soft-sphere packing at fixed diameters and box.

The driver: FIRE 2.0 (:mod:`jamming.packings.fire`) to a loose relative residual, then
Newton polish in extended precision (:mod:`jamming.packings.newton`) to

    residual = max |net force on a non-rattler| / mean contact force <= tolerance.

A start that is already close (residual below ``newton_first_below``, or a ladder step
whose diameters just changed) goes to Newton first. If Newton's contact set keeps
changing (marginal contacts flicker, rearrangements), FIRE is rerun with a 10x tighter
tolerance and Newton retried; when all retries fail a :class:`MinimizationError`
reports the residual reached. The result is returned as float64 ``positions`` plus the
float64 remainder ``positions_lo`` (positions + positions_lo is the extended-precision
packing), and :func:`residual` and :func:`contact_forces` read a packing back at that
precision.

This module must not change the density or decide the target pressure.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from jamming.config import default
from jamming.packings.fire import FireParameters, fire
from jamming.packings.neighbors import build_pairs
from jamming.packings.newton import LONG, network_state, newton_polish, wrap_into_box
from jamming.packings.potential import harmonic_forces
from jamming.packings.precise import pair_geometry

__all__ = [
    "MinimizationError",
    "MinimizeOptions",
    "MinimizeResult",
    "contact_forces",
    "extended_positions",
    "minimize",
    "residual",
]


def _schema_default(key: str):
    return field(default_factory=lambda: default(f"packing.{key}"))


class MinimizationError(RuntimeError):
    """A minimisation did not reach its residual within its budget.

    ``positions``: where FIRE left the particles (in the box), or None: a configuration
    to start from again (a ladder re-jams from it where the branch ended).
    """

    def __init__(
        self,
        message: str,
        residual: float,
        fire_iterations: int,
        newton_iterations: int,
        positions: np.ndarray | None = None,
    ):
        super().__init__(message)
        self.residual = residual
        self.fire_iterations = fire_iterations
        self.newton_iterations = newton_iterations
        self.positions = positions


@dataclass(frozen=True)
class MinimizeOptions:
    """How far and how long to minimise. ``tolerance`` and ``max_fire_iterations`` are the
    scene's ``packing.residual_tolerance`` and ``packing.max_fire_iterations`` (defaults
    from the config schema); the rest are the minimiser's own tuning constants."""

    tolerance: float = _schema_default("residual_tolerance")
    fire_tolerance: float = 1e-4
    max_fire_iterations: int = _schema_default("max_fire_iterations")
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
    factorizations: int = 0  # Hessian factorisations Newton made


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
    lo = np.ascontiguousarray(lo)
    diameters = np.ascontiguousarray(diameters, dtype=np.float64)
    pairs = build_pairs(hi, diameters, float(box_length), 0.05 * float(diameters.min()))
    return network_state(hi, lo, diameters, box_length, pairs).residual


def contact_forces(positions, diameters, box_length, positions_lo=None):
    """Contacts (pairs i < j) and their forces f_ij (paper convention), to float64 relative
    precision from the double-double positions (:mod:`jamming.packings.precise`)."""
    hi = np.ascontiguousarray(positions, dtype=np.float64)
    lo = np.zeros_like(hi) if positions_lo is None else np.asarray(positions_lo, dtype=np.float64)
    diameters = np.ascontiguousarray(diameters, dtype=np.float64)
    pairs = build_pairs(hi, diameters, float(box_length), 0.05 * float(diameters.min()))
    overlap, _, _ = pair_geometry(hi, np.ascontiguousarray(lo), diameters, float(box_length), pairs)
    touching = overlap > 0
    s = 0.5 * (diameters[pairs[touching, 0]] + diameters[pairs[touching, 1]])
    return pairs[touching], 2 * overlap[touching] / s


def minimize(
    positions,
    diameters,
    box_length,
    options: MinimizeOptions | None = None,
    positions_lo=None,
    previous_diameters=None,
    preconditioner=None,
    recycle: bool | None = None,
) -> MinimizeResult:
    """Minimise the energy at fixed diameters and box; raises MinimizationError on failure.

    ``previous_diameters``: the diameters at which ``positions`` was a minimum; Newton's
    first network then keeps the contacts that the change of diameters is opening.
    ``preconditioner``: a :class:`jamming.packings.newton.Factor` of a nearby packing;
    Newton then solves by preconditioned CG instead of factorising (where that works).
    ``recycle``: whether each factorisation preconditions the solves after it (default:
    where a preconditioner is given; a start far from any factorised packing, a FIRE
    relaxation through a rearrangement, asks for it with no preconditioner).
    An unjammed result (energy reaches zero) is returned with ``jammed=False``.
    """
    options = MinimizeOptions() if options is None else options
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
    # with a preconditioner (a ladder's continuation), every factorisation serves the
    # solves after it as one too; without (the secant protocol), Newton as it was
    workspace = {
        "factorizations": 0,
        "preconditioner": preconditioner,
        "recycle": preconditioner is not None if recycle is None else recycle,
    }

    def finish(hi, lo, state, jammed):
        hi, lo = wrap_into_box(hi, lo, box_length)
        return MinimizeResult(
            hi,
            lo,
            state.energy if jammed else 0.0,
            state.virial if jammed else 0.0,
            state.residual if jammed else 0.0,
            int(state.stable.sum()) if jammed else 0,
            jammed,
            fire_iterations,
            newton_iterations,
            pair_evals,
            workspace["factorizations"],
        )

    def polish(hi, lo, iterations, margin):
        workspace.pop("factor", None)  # a factor of another start is no Jacobian here
        return newton_polish(
            hi,
            lo,
            diameters,
            box_length,
            options.tolerance,
            iterations,
            options.max_contact_changes,
            options.skin / 6,
            margin,
            workspace,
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
        hi, its, status, fire_res, evals = fire(
            hi, diameters, box_length, fire_tol, budget, options.fire, options.skin
        )
        lo = np.zeros_like(hi)
        fire_iterations += its
        pair_evals += evals
        if status == 2:
            pairs = build_pairs(hi, diameters, box_length, 0.0)
            return finish(hi, lo, network_state(hi, lo, diameters, box_length, pairs), False)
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
        best_residual,
        fire_iterations,
        newton_iterations,
        np.mod(hi, box_length),
    )
