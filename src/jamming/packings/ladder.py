"""The pressure ladder of one (d, N, seed) series: the protocol, with checkpoint/resume.

Protocol (docs/science.md section 2): random positions at a packing fraction a little
above phi_J, minimise, then set P = P_start by uniformly scaling all diameters
(positions fixed, box fixed). From there targets P_k = P_start 10^(k / n_per_decade):
first down (k = -1, -2, ...) until Delta Z reaches 0, the contact network stops
changing (plateau), the followed branch unjams before the next target
(``low_end = "unjammed"``, see :func:`target_pressure`; no rung is skipped, so k stays
contiguous), or P_floor (with a warning), then up from k = 0 to P_max, each step from
the previous packing. Pressure control is a safeguarded secant in phi (P is linear in
phi above jamming). Each trial starts from the latest jammed trial, so that after a
rearrangement the secant follows the new branch of P(phi) (no bracket mixing branches
is kept); the only safeguard is an unjammed trial (P = 0), which bounds phi from below
(a secant step below it becomes a bisection) only for trials from the same start: a
large decompression can unjam where smaller steps stay jammed.

Every finished step is saved at once to the step store (:class:`jamming.io.StepStore`,
``<out>.partial/``); a rerun with the same settings resumes from there, a rerun with
other settings is refused (:class:`jamming.io.SettingsMismatch`). The next step
depends only on what the store holds (positions to extended precision, diameters, phi,
P, dP/dphi), so a killed and resumed run gives bitwise the same numbers as an
uninterrupted one. The series file (:mod:`jamming.packings.series`) appears
atomically when the ladder is done, and the store is removed.

This module must not compute rigidity or force-volume quantities (only the Delta Z
counting from :mod:`jamming.packings.contacts`), nor read or lay out files itself.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jamming.config import section_defaults
from jamming.constants import base_box_length, base_diameters
from jamming.io import StepStore, provenance
from jamming.packings.contacts import count_contacts
from jamming.packings.minimize import MinimizationError, MinimizeOptions, minimize
from jamming.packings.potential import mean_particle_volume, packing_fraction
from jamming.packings.series import KIND, write_series

__all__ = [
    "BranchEndError",
    "ConvergenceError",
    "LadderSettings",
    "initial_step",
    "next_step",
    "run_ladder",
    "target_pressure",
]

START_ABOVE_JAMMING = 1.03  # random start at phi = 1.03 phi_J


class ConvergenceError(RuntimeError):
    """A ladder step could not be converged; the finished steps stay in the checkpoint."""


class BranchEndError(ConvergenceError):
    """Decompression: the followed branch of P(phi) ends (unjams) above the target P."""


BRANCH_END_BASES = 3  # successive jammed packings whose decompression unjams: the branch ends


@dataclass(frozen=True)
class LadderSettings:
    """Everything a ladder series depends on; refuses bad values when made.

    The keys of the config section ``packing`` have no defaults here (the schema holds
    them): :meth:`from_config` fills them in from the schema.
    """

    d: int
    N: int
    seed: int
    P_start: float
    P_max: float
    P_floor: float
    n_per_decade: int
    P_tolerance: float
    residual_tolerance: float
    max_adjustments: int
    max_fire_iterations: int
    plateau_decades: float
    stop_delta_z: int = 0  # not a config key (yet): the low end of the paper's ladders
    convention: str = "paper"

    @classmethod
    def from_config(
        cls, d: int, N: int, seed: int, packing: Mapping[str, Any] | None = None, **overrides
    ) -> LadderSettings:
        """Settings from a config section ``packing`` (and keyword overrides), the rest from
        the schema's defaults."""
        values = section_defaults("packing")
        values.update(packing or {})
        values.update(overrides)
        known = {f.name for f in dataclasses.fields(cls)} - {"d", "N", "seed"}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"ladder settings: unknown key(s) {unknown} (known: {sorted(known)})")
        return cls(d=d, N=N, seed=seed, **values)

    def __post_init__(self):
        if not isinstance(self.d, (int, np.integer)) or not 2 <= self.d <= 8:
            raise ValueError(f"d={self.d!r} is not supported (expected an integer 2 <= d <= 8)")
        if not isinstance(self.N, (int, np.integer)) or self.N < self.d + 2:
            raise ValueError(
                f"N={self.N!r} is too small for d={self.d} (expected N >= d + 2 = {self.d + 2})"
            )
        if not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"seed={self.seed!r} must be a non-negative integer")
        for name in ("P_start", "P_max", "P_floor", "P_tolerance", "residual_tolerance"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name}={value!r} must be a positive number")
        if not self.P_floor < self.P_start <= self.P_max:
            raise ValueError(
                f"expected P_floor < P_start <= P_max, got {self.P_floor:g}, {self.P_start:g}, {self.P_max:g}"
            )
        if not isinstance(self.n_per_decade, (int, np.integer)) or self.n_per_decade < 1:
            raise ValueError(f"n_per_decade={self.n_per_decade!r} must be an integer >= 1")
        if self.max_adjustments < 1 or self.max_fire_iterations < 1:
            raise ValueError("max_adjustments and max_fire_iterations must be >= 1")
        if not (isinstance(self.plateau_decades, (int, float)) and self.plateau_decades > 0):
            raise ValueError(f"plateau_decades={self.plateau_decades!r} must be a positive number")
        if self.convention != "paper":
            raise ValueError(
                f"convention={self.convention!r}: the ladder targets the paper's P only"
            )
        box = base_box_length(self.d, self.N)
        if box <= 2 * base_diameters(self.d, self.N).max() * START_ABOVE_JAMMING:
            raise ValueError(
                f"N={self.N} gives a box of side {box:.2f} in d={self.d}, too small (need > 2 diameters)"
            )

    def pressure(self, k: int) -> float:
        return self.P_start * 10.0 ** (k / self.n_per_decade)

    def plateau_steps(self) -> int:
        return max(2, int(math.ceil(self.plateau_decades * self.n_per_decade)))

    def k_max(self) -> int:
        return int(math.floor(self.n_per_decade * math.log10(self.P_max / self.P_start) + 1e-9))

    def as_dict(self) -> dict:
        return {
            key: (int(v) if isinstance(v, np.integer) else v)
            for key, v in dataclasses.asdict(self).items()
        }


def _scale_to(diameters: np.ndarray, phi_from: float, phi_to: float, d: int) -> np.ndarray:
    return diameters * (phi_to / phi_from) ** (1.0 / d)


def _describe(settings: LadderSettings, P_target: float) -> str:
    return f"d={settings.d}, N={settings.N}, seed={settings.seed}, target P={P_target:.6g}"


class _Trial:
    """One minimised packing at one phi."""

    def __init__(self, result, diameters, box_length, d):
        self.result = result
        self.diameters = diameters
        self.phi = packing_fraction(diameters, box_length, d)
        vp = mean_particle_volume(diameters, d)
        self.P = vp * result.virial / (d * box_length**d) if result.jammed else 0.0
        self.vp = vp


def _minimize(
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
            f"{_describe(settings, P_target)}: {exc} (residual reached {exc.residual:.3g},"
            f" tolerance {settings.residual_tolerance:g})"
        ) from None


def _options(settings: LadderSettings) -> MinimizeOptions:
    return MinimizeOptions(
        tolerance=settings.residual_tolerance, max_fire_iterations=settings.max_fire_iterations
    )


def target_pressure(settings, start: dict, P_target: float, slope: float) -> dict:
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

    A trial whose minimisation does not converge is never kept; it bounds phi like an
    unjammed one (or, above the start, halves the step). When decompressions of
    ``BRANCH_END_BASES`` successive jammed packings with P > P_target all unjam (or fail
    to minimise), the branch ends above the target: :class:`BranchEndError` (d=2, N=128,
    seed=2, k=-52: the Delta Z = 1 branch ends between P = 2.59e-5 and 2.57e-5, target
    2.51e-5; below it the packing unjams completely).
    """
    d, L = settings.d, start["box_length"]
    options = _options(settings)
    base_pos, base_lo = start["positions"], start["positions_lo"]
    phi0, D0 = start["phi"], start["diameters"]
    base_D = D0
    base_phi, base_P = phi0, start["P"]
    unjammed_phi = None  # largest phi found unjammed from the current base
    base_id = unjammed_base = 0  # attempt that produced the base / the unjammed bound
    ended_bases = set()  # bases (with P > P*) from which a decompression unjammed
    phi = phi0 + (P_target - start["P"]) / slope
    fire_its = newton_its = pair_evals = 0
    last = "no trial"
    for attempt in range(1, settings.max_adjustments + 1):
        if unjammed_phi is not None and unjammed_base == base_id and phi <= unjammed_phi:
            phi = 0.5 * (unjammed_phi + base_phi)
        D = _scale_to(D0, phi0, phi, d)
        try:
            result = minimize(
                base_pos, D, L, options, positions_lo=base_lo, previous_diameters=base_D
            )
        except MinimizationError as exc:
            # no converged state at this phi from this base (seen next to the end of a
            # branch, where FIRE crawls): as good as unjammed for the bound, never saved
            fire_its += exc.fire_iterations
            newton_its += exc.newton_iterations
            trial = None
            phi = packing_fraction(D, L, d)
            last = f"last trial phi={phi:.10g} did not minimise: {exc}"
        else:
            trial = _Trial(result, D, L, d)
            fire_its += result.fire_iterations
            newton_its += result.newton_iterations
            pair_evals += result.pair_evaluations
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
                }
            base_pos, base_lo, base_D = trial.result.positions, trial.result.positions_lo, D
            base_phi, base_P, base_id = phi, trial.P, attempt
            phi = phi + (P_target - trial.P) / slope
        elif phi < base_phi:
            fresh = unjammed_phi is None or unjammed_base != base_id
            unjammed_phi = phi if fresh else max(unjammed_phi, phi)
            unjammed_base = base_id
            if base_P > P_target:
                ended_bases.add(base_id)
            if len(ended_bases) >= BRANCH_END_BASES:
                raise BranchEndError(
                    f"{_describe(settings, P_target)}: the branch ends above the target: decompressing"
                    f" {len(ended_bases)} successive packings (the last at phi={base_phi:.10g},"
                    f" P={base_P:.6g}) below phi={unjammed_phi:.10g} unjams or does not minimise"
                    f" ({last})"
                )
            phi = 0.5 * (unjammed_phi + base_phi)
        elif trial is None:
            phi = 0.5 * (phi + base_phi)  # failed above the base: halve the step
        else:
            phi = phi * 1.01
    raise ConvergenceError(
        f"{_describe(settings, P_target)}: pressure not reached in {settings.max_adjustments}"
        f" density adjustments ({last})"
    )


def _make_step(settings, k, P_target, box_length, found, seconds) -> dict:
    trial = found["trial"]
    r = trial.result
    _, _, count = count_contacts(r.positions, trial.diameters, box_length)
    return {
        "k": int(k),
        "box_length": float(box_length),
        "P_target": float(P_target),
        "P": float(trial.P),
        "p_ohern": float(trial.P / (2 * trial.vp)),
        "phi": float(trial.phi),
        "energy": float(r.energy),
        "residual": float(r.residual),
        "n_stable": int(count.n_stable),
        "n_contacts": int(count.n_contacts),
        "delta_z": int(count.delta_z),
        "fire_iterations": int(found["fire_iterations"]),
        "newton_iterations": int(found["newton_iterations"]),
        "seconds": float(seconds),
        "adjustments": int(found["adjustments"]),
        "dP_dphi": float(found["dP_dphi"]),
        "pair_evaluations": int(found["pair_evaluations"]),
        "positions": r.positions,
        "positions_lo": r.positions_lo,
        "diameters": trial.diameters,
    }


def initial_step(settings: LadderSettings) -> dict:
    """k = 0: random positions above phi_J, minimised, then P = P_start."""
    t0 = time.perf_counter()
    d, n = settings.d, settings.N
    rng = np.random.default_rng(settings.seed)
    L = base_box_length(d, n)
    positions = rng.uniform(0.0, L, size=(n, d))
    D = base_diameters(d, n) * START_ABOVE_JAMMING ** (1.0 / d)
    options = _options(settings)
    fire_its = newton_its = evals = 0
    for _ in range(40):
        trial = _Trial(
            _minimize(settings, positions, None, D, L, settings.P_start, options), D, L, d
        )
        fire_its += trial.result.fire_iterations
        newton_its += trial.result.newton_iterations
        evals += trial.result.pair_evaluations
        if trial.result.jammed:
            break
        D = D * 1.02 ** (1.0 / d)  # small systems jam at a higher phi than phi_J(N -> inf)
    else:
        raise ConvergenceError(
            f"{_describe(settings, settings.P_start)}: random start never jammed"
        )
    start = {
        "positions": trial.result.positions,
        "positions_lo": trial.result.positions_lo,
        "diameters": D,
        "box_length": L,
        "phi": trial.phi,
        "P": trial.P,
    }
    slope = 1.23 / d * 1.3
    found = target_pressure(settings, start, settings.P_start, slope)
    found["fire_iterations"] += fire_its
    found["newton_iterations"] += newton_its
    found["pair_evaluations"] += evals
    return _make_step(settings, 0, settings.P_start, L, found, time.perf_counter() - t0)


def next_step(settings: LadderSettings, previous: dict, before: dict | None, k: int) -> dict:
    """Step k from the previous packing; the slope from the last two steps (or the secant's)."""
    t0 = time.perf_counter()
    slope = previous["dP_dphi"]
    if before is not None:
        s = (previous["P"] - before["P"]) / (previous["phi"] - before["phi"])
        if np.isfinite(s) and s > 0:
            slope = s
    if not (np.isfinite(slope) and slope > 0):
        slope = 1.23 / settings.d
    P_target = settings.pressure(k)
    found = target_pressure(settings, previous, P_target, slope)
    return _make_step(
        settings, k, P_target, previous["box_length"], found, time.perf_counter() - t0
    )


# --- the ladder ------------------------------------------------------------------------


def run_ladder(
    settings: LadderSettings,
    out: str | Path,
    config_hash: str | None = None,
    log=print,
    stop_after: int | None = None,
    resume: bool = True,
) -> Path:
    """Run (or resume) the ladder and write the series to ``out``.

    ``resume=False`` discards saved steps and starts afresh; saved steps of other
    settings are refused (:class:`jamming.io.SettingsMismatch`) unless so. ``stop_after``
    (for tests) stops with SystemExit after that many new steps.
    """
    out = Path(out)
    record = provenance(config_hash, settings.seed, ladder_settings=settings.as_dict())
    with StepStore(out, KIND, settings.as_dict(), record, resume=resume) as store:
        steps = store.load()
        if steps:
            log(f"resuming from {len(steps)} checkpointed steps in {store.folder}")
        new = 0

        def done(step):
            nonlocal new
            store.save(step["k"], step)
            steps[step["k"]] = step
            new += 1
            log(
                f"k={step['k']:+d} P={step['P']:.6g} (target {step['P_target']:.6g}) phi={step['phi']:.8f}"
                f" dZ={step['delta_z']} residual={step['residual']:.2e} fire={step['fire_iterations']}"
                f" newton={step['newton_iterations']} adjust={step['adjustments']} {step['seconds']:.2f}s"
            )
            if stop_after is not None and new >= stop_after:
                raise SystemExit(f"stopped after {new} steps (stop_after)")

        low_end = _climb(settings, steps, done, log)
        keep = sorted(kk for kk in steps if kk <= settings.k_max() and kk >= min(steps))
        complete = low_end in ("delta_z", "plateau", "unjammed")
        write_series(
            settings, out, [steps[kk] for kk in keep], record, complete=complete, low_end=low_end
        )
        store.discard()
    return out


def _climb(settings: LadderSettings, steps: dict[int, dict], done, log) -> str:
    """Every step of the ladder not yet in ``steps`` (``done`` saves each one); returns
    why the way down stopped (``low_end``)."""
    if 0 not in steps:
        done(initial_step(settings))
    # Down: until Delta Z reaches stop_delta_z, or the contact network has not changed
    # over plateau_decades of pressure (on a fixed network the forces only scale with P,
    # so Delta Z stays where it is as P -> 0; seen at N = 256 in 2D with Delta Z = 1 from
    # P = 1e-5 to 1e-8), or the next target is below P_floor.
    k = 0
    while True:
        if steps[k]["delta_z"] <= settings.stop_delta_z:
            low_end = "delta_z"
            break
        run = [steps.get(k + i) for i in range(settings.plateau_steps() + 1)]
        if (
            all(r is not None for r in run)
            and len({(r["n_contacts"], r["n_stable"]) for r in run}) == 1
        ):
            low_end = "plateau"
            log(
                f"low end: contact network unchanged over {settings.plateau_decades:g} decades of P"
                f" down to P={steps[k]['P']:.3g} with Delta Z={steps[k]['delta_z']}"
            )
            break
        if settings.pressure(k - 1) < settings.P_floor:
            warnings.warn(
                f"{_describe(settings, settings.pressure(k - 1))}: below P_floor={settings.P_floor:g}"
                f" with Delta Z={steps[k]['delta_z']} still > {settings.stop_delta_z}; low end not reached",
                stacklevel=2,
            )
            low_end = "floor"
            break
        if k - 1 not in steps:
            try:
                step = next_step(settings, steps[k], steps.get(k + 1) if k < 0 else None, k - 1)
            except BranchEndError as exc:
                # the target exists on no branch reachable from here: the packing unjams
                # on the way to it; the low end is step k (recomputed alike on resume)
                low_end = "unjammed"
                log(
                    f"low end: {exc}; the way down ends at k={k} with Delta Z={steps[k]['delta_z']}"
                )
                break
            done(step)
        k -= 1
    # Up: k = 1 .. k_max.
    for k in range(1, settings.k_max() + 1):
        if k not in steps:
            done(next_step(settings, steps[k - 1], steps.get(k - 2) if k >= 2 else None, k))
    return low_end
