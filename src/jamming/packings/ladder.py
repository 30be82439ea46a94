"""The pressure ladder of one (d, N, seed) series: the protocol, with checkpoint/resume.

Protocol (docs/science.md section 2): random positions at a packing fraction a little
above phi_J, minimise, then set P = P_start by uniformly scaling all diameters
(positions fixed, box fixed). From there targets P_k = P_start 10^(k / n_per_decade):
first down (k = -1, -2, ...) to the low end, then up from k = 0 to the last target at
or below P_max, each step from the previous packing. The low end
(:meth:`LadderSettings.low_end_pressure`) is ``P_min``, and at least
``isostatic_decades`` below the first step with Delta Z = 0; below that step the
isostatic network is followed on down (a change of its contacts is recorded as an
event). With ``stop_delta_z`` the way down stops at the first step with Delta Z <= it.

Each step is one of two protocols (``settings.protocol``): ``"continuation"``
(:mod:`jamming.packings.continuation`: linear-response predictor, Newton corrector,
the secant as fallback) or ``"secant"`` (:mod:`jamming.packings.secant`: every trial
a full minimisation; the protocol before continuation, kept for comparison). A
decompression that unjams the packing (:class:`BranchEndError`) is physics, not a
failure: the unjammed configuration is compressed until it jams again and brought to
the target, a new branch of P(phi) (:func:`rejam`); the step records it (``rejams``,
``phi_unjammed``) and the series file lists it as an event.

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
import time
from pathlib import Path

import numpy as np

from jamming.constants import START_ABOVE_JAMMING, base_box_length, base_diameters
from jamming.io import StepStore, provenance
from jamming.packings.contacts import count_contacts
from jamming.packings.continuation import continue_step
from jamming.packings.minimize import MinimizationError, minimize
from jamming.packings.saddle import leave_saddles
from jamming.packings.secant import (
    BranchEndError,
    ConvergenceError,
    Trial,
    describe,
    minimize_or_fail,
    options_of,
    scale_to,
    target_pressure,
)
from jamming.packings.series import KIND, write_series
from jamming.packings.settings import LadderSettings

__all__ = [
    "BranchEndError",
    "ConvergenceError",
    "LadderSettings",
    "MAX_REJAMS",
    "UnjammedError",
    "initial_step",
    "next_step",
    "rejam",
    "run_ladder",
    "target_pressure",
]

MAX_REJAMS = 3  # re-jams of one step before the way down ends there
REJAM_FIRE_FRACTION = 20  # a compression trial of a re-jam gets this part of the FIRE budget


class UnjammedError(ConvergenceError):
    """The packing unjammed on the way to a target and could not be re-jammed to it."""


def _contact_codes(positions, diameters, box_length) -> np.ndarray:
    kept, _, _ = count_contacts(positions, diameters, box_length)
    return kept.pairs[:, 0] * len(diameters) + kept.pairs[:, 1]


def _make_step(settings, k, P_target, box_length, found, clock, previous=None) -> dict:
    trial = found["trial"]
    r = trial.result
    kept, _, count = count_contacts(r.positions, trial.diameters, box_length)
    opened = closed = 0
    if previous is not None:
        now = kept.pairs[:, 0] * settings.N + kept.pairs[:, 1]
        before = _contact_codes(previous["positions"], previous["diameters"], box_length)
        opened = int(np.setdiff1d(before, now).size)
        closed = int(np.setdiff1d(now, before).size)
    wall, cpu = clock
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
        "seconds": float(time.perf_counter() - wall),
        "cpu_seconds": float(time.process_time() - cpu),
        "adjustments": int(found["adjustments"]),
        "dP_dphi": float(found["dP_dphi"]),
        "pair_evaluations": int(found["pair_evaluations"]),
        "factorizations": int(found.get("factorizations", 0)),
        "fire_fallback": int(found.get("fire_fallback", 0)),
        "rejams": int(found.get("rejams", 0)),
        "phi_unjammed": float(found.get("phi_unjammed", np.nan)),
        "contacts_opened": opened,
        "contacts_closed": closed,
        "saddle_escapes": int(found.get("saddle_escapes", 0)),
        "negative_modes": int(found.get("negative_modes", -1)),
        "positions": r.positions,
        "positions_lo": r.positions_lo,
        "diameters": trial.diameters,
    }


def _clock():
    return time.perf_counter(), time.process_time()


def initial_step(settings: LadderSettings) -> dict:
    """k = 0: random positions above phi_J, minimised, then P = P_start."""
    clock = _clock()
    d, n = settings.d, settings.N
    rng = np.random.default_rng(settings.seed)
    L = base_box_length(d, n)
    positions = rng.uniform(0.0, L, size=(n, d))
    D = base_diameters(d, n) * START_ABOVE_JAMMING ** (1.0 / d)
    options = options_of(settings)
    fire_its = newton_its = evals = 0
    for _ in range(40):
        trial = Trial(
            minimize_or_fail(settings, positions, None, D, L, settings.P_start, options), D, L, d
        )
        fire_its += trial.result.fire_iterations
        newton_its += trial.result.newton_iterations
        evals += trial.result.pair_evaluations
        if trial.result.jammed:
            break
        D = D * 1.02 ** (1.0 / d)  # small systems jam at a higher phi than phi_J(N -> inf)
    else:
        raise ConvergenceError(f"{describe(settings, settings.P_start)}: random start never jammed")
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
    return _make_step(settings, 0, settings.P_start, L, found, clock)


def rejam(settings: LadderSettings, previous: dict, P_target: float, unjammed: dict) -> dict:
    """Compress the unjammed configuration until it jams, then bring it to P_target.

    ``unjammed`` (:attr:`BranchEndError.unjammed`) holds the configuration at the phi
    where the decompression unjammed. The gap between that phi and the previous step's
    is doubled until a trial jams (a new branch of P(phi), whose jamming point is not
    known in advance; a trial that does not minimise within 1/20 of the FIRE budget
    counts as unjammed); the secant then goes to the target from that packing. Returns
    what :func:`target_pressure` returns, its counts including the compression.
    """
    d, L = settings.d, float(previous["box_length"])
    # A trial that lands next to the jamming point of the new branch crawls (FIRE on a
    # marginal packing): rather than wait for it, compress further.
    options = dataclasses.replace(
        options_of(settings),
        max_fire_iterations=max(1, settings.max_fire_iterations // REJAM_FIRE_FRACTION),
    )
    phi_u = float(unjammed["phi"])
    gap = max(float(previous["phi"]) - phi_u, 1e-9 * phi_u)
    fire_its = newton_its = evals = 0
    for i in range(settings.max_adjustments):
        phi = phi_u + gap * 2.0**i
        D = scale_to(unjammed["diameters"], phi_u, phi, d)
        try:
            result = minimize(unjammed["positions"], D, L, options)
        except MinimizationError as exc:
            fire_its += exc.fire_iterations
            newton_its += exc.newton_iterations
            continue
        fire_its += result.fire_iterations
        newton_its += result.newton_iterations
        evals += result.pair_evaluations
        if not result.jammed:
            continue
        trial = Trial(result, D, L, d)
        start = {
            "positions": result.positions,
            "positions_lo": result.positions_lo,
            "diameters": D,
            "box_length": L,
            "phi": trial.phi,
            "P": trial.P,
        }
        # near its jamming point (above phi_u) a branch is about linear: a slope bound
        slope = max(trial.P / (trial.phi - phi_u), float(previous["dP_dphi"]))
        found = target_pressure(settings, start, P_target, slope)
        found["fire_iterations"] += fire_its
        found["newton_iterations"] += newton_its
        found["pair_evaluations"] += evals
        return found
    raise UnjammedError(
        f"{describe(settings, P_target)}: unjammed at phi={phi_u:.10g} and still unjammed"
        f" after compressing to phi={phi:.10g} ({settings.max_adjustments} trials)"
    )


def next_step(
    settings: LadderSettings, previous: dict, before: dict | None, k: int, response=None
) -> dict:
    """Step k from the previous packing (``before``: the step before that, or None).

    ``response``: the linear response of ``previous`` if the continuation already has
    it. The returned step holds, besides the stored fields, ``"response"`` (that of the
    new packing, or None), which the caller removes before saving.
    """
    clock = _clock()
    P_target = settings.pressure(k)
    rejams, phi_unjammed = 0, np.nan
    start = previous
    while True:
        try:
            if settings.protocol == "continuation" and rejams == 0:
                found = continue_step(settings, previous, before, P_target, response)
            elif rejams == 0:
                found = target_pressure(
                    settings, previous, P_target, _slope(settings, previous, before)
                )
            else:
                found = rejam(settings, previous, P_target, start)
            if settings.protocol == "continuation":
                found = leave_saddles(settings, found, P_target, previous["box_length"])
            break
        except BranchEndError as exc:
            if exc.unjammed is None or rejams >= MAX_REJAMS:
                raise UnjammedError(f"{exc}; re-jammed {rejams} times, no more tried") from None
            rejams += 1
            start = exc.unjammed
            if rejams == 1:
                phi_unjammed = float(exc.unjammed["phi"])
    found["rejams"] = rejams
    found["phi_unjammed"] = phi_unjammed
    if settings.protocol == "continuation" and rejams > 0:
        found["fire_fallback"] = found.get("fire_fallback", 0) + 1  # its prediction failed
    step = _make_step(settings, k, P_target, previous["box_length"], found, clock, previous)
    step["response"] = found.get("response")
    return step


def _slope(settings, previous: dict, before: dict | None) -> float:
    """The secant's slope from the last two steps (or the previous step's)."""
    slope = previous["dP_dphi"]
    if before is not None:
        s = (previous["P"] - before["P"]) / (previous["phi"] - before["phi"])
        if np.isfinite(s) and s > 0:
            slope = s
    if not (np.isfinite(slope) and slope > 0):
        slope = 1.23 / settings.d
    return slope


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
                f"k={step['k']:+d} P={step['P']:.6g} (target {step['P_target']:.6g})"
                f" phi={step['phi']:.10f} dZ={step['delta_z']} residual={step['residual']:.2e}"
                f" fire={step['fire_iterations']} newton={step['newton_iterations']}"
                f" lu={step['factorizations']} adjust={step['adjustments']}"
                f" fallback={step['fire_fallback']} rejams={step['rejams']}"
                f" saddles={step['saddle_escapes']}"
                f" {step['cpu_seconds']:.2f}s"
            )
            if stop_after is not None and new >= stop_after:
                raise SystemExit(f"stopped after {new} steps (stop_after)")

        low = _climb(settings, steps, done, log)
        keep = sorted(kk for kk in steps if low["k"] <= kk <= settings.k_max())
        write_series(settings, out, [steps[kk] for kk in keep], record, low)
        store.discard()
    return out


def _climb(settings: LadderSettings, steps: dict[int, dict], done, log) -> dict:
    """Every step of the ladder not yet in ``steps`` (``done`` saves each one); returns
    the low end: ``k``, ``low_end`` (why the way down stopped), ``reason``,
    ``P_low`` and ``k_isostatic`` (the first step with Delta Z = 0, or None)."""
    if 0 not in steps:
        step = initial_step(settings)
        done(step)
    k, k_iso, response = 0, None, None
    while True:
        step = steps[k]
        if k_iso is None and step["delta_z"] <= 0:
            k_iso = k
        # the rule counts decades from that step's rung (its target), so that they are
        # whole numbers of rungs
        P_low = settings.low_end_pressure(None if k_iso is None else steps[k_iso]["P_target"])
        low = {"k": k, "P_low": P_low, "k_isostatic": k_iso, "reason": ""}
        if settings.stop_delta_z is not None and step["delta_z"] <= settings.stop_delta_z:
            low.update(low_end="delta_z", reason=f"Delta Z <= stop_delta_z={settings.stop_delta_z}")
            break
        if settings.pressure(k - 1) < P_low * (1 - 1e-12):
            low.update(low_end="P_min", reason=f"the next target is below P_low={P_low:.3g}")
            break
        if k - 1 not in steps:
            try:
                new = next_step(
                    settings, step, steps.get(k + 1) if k < 0 else None, k - 1, response
                )
            except UnjammedError as exc:
                low.update(low_end="unjammed", reason=str(exc))
                log(f"low end not reached: {exc}; the way down ends at k={k}")
                break
            response = new.pop("response")
            done(new)
        else:
            response = None
        k -= 1
    response = None
    for k in range(1, settings.k_max() + 1):
        if k not in steps:
            new = next_step(
                settings, steps[k - 1], steps.get(k - 2) if k >= 2 else None, k, response
            )
            response = new.pop("response")
            done(new)
        else:
            response = None
    return low
