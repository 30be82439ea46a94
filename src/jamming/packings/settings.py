"""What a ladder series depends on: :class:`LadderSettings`, refused when made if bad.

The keys of the config section ``packing`` have no defaults here (the schema
``workflow/schemas/config.schema.yaml`` holds them; :meth:`LadderSettings.from_config`
fills them in). Besides checking ranges, the settings refuse a low end that the
double-double positions cannot resolve (:func:`resolvable_pressure`), before any work.

This module must not run minimisations or read files.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from jamming.config import section_defaults
from jamming.constants import (
    PHI_JAMMING,
    START_ABOVE_JAMMING,
    base_box_length,
    base_diameters,
)
from jamming.packings.precise import DD_EPS

__all__ = ["PROTOCOLS", "LadderSettings", "resolvable_pressure"]

PROTOCOLS = ("continuation", "secant")
# The weakest contacts of a packing carry ~1e-3 of the mean force (the force
# distribution reaches down to zero): the margin by which the mean overlap must exceed
# what the residual tolerance needs, so that those are resolved too.
WEAK_CONTACT_MARGIN = 1e3


def resolvable_pressure(d: int, N: int, residual_tolerance: float) -> float:
    """The lowest P at which double-double positions resolve force balance to
    ``residual_tolerance`` (with :data:`WEAK_CONTACT_MARGIN`).

    The mean overlap is ~P / (2 phi) (P = 2 phi <1 - r/s> for harmonic spheres near
    jamming) and a contact force is known to an absolute error ~DD_EPS L / D of the
    overlap (the positions' resolution; the arithmetic on top is exact enough,
    :mod:`jamming.packings.precise`). The residual is that error over the mean overlap.
    """
    box = base_box_length(d, N)
    smallest = float(base_diameters(d, N).min())
    overlap = WEAK_CONTACT_MARGIN * DD_EPS * box / (smallest * residual_tolerance)
    return 2 * PHI_JAMMING[d] * overlap


@dataclass(frozen=True)
class LadderSettings:
    """Everything a ladder series depends on; refuses bad values when made.

    ``stop_delta_z`` is not a ``packing`` key: None (the way down goes to the low end
    pressure) or an integer (it stops at the first step with Delta Z <= that; the
    Figure 1 series, config ``figure1.stop_delta_z``).
    """

    d: int
    N: int
    seed: int
    P_start: float
    P_max: float
    P_min: float
    P_floor: float
    isostatic_decades: float
    n_per_decade: int
    P_tolerance: float
    residual_tolerance: float
    max_adjustments: int
    max_fire_iterations: int
    protocol: str
    stop_delta_z: int | None = None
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
        for name in ("P_start", "P_max", "P_min", "P_floor", "P_tolerance", "residual_tolerance"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name}={value!r} must be a positive number")
        if not self.P_floor <= self.P_min <= self.P_start <= self.P_max:
            raise ValueError(
                "expected P_floor <= P_min <= P_start <= P_max, got"
                f" {self.P_floor:g}, {self.P_min:g}, {self.P_start:g}, {self.P_max:g}"
            )
        if not isinstance(self.n_per_decade, (int, np.integer)) or self.n_per_decade < 1:
            raise ValueError(f"n_per_decade={self.n_per_decade!r} must be an integer >= 1")
        if self.max_adjustments < 1 or self.max_fire_iterations < 1:
            raise ValueError("max_adjustments and max_fire_iterations must be >= 1")
        if not (
            isinstance(self.isostatic_decades, (int, float))
            and math.isfinite(self.isostatic_decades)
            and self.isostatic_decades >= 0
        ):
            raise ValueError(f"isostatic_decades={self.isostatic_decades!r} must be a number >= 0")
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"protocol={self.protocol!r}: expected one of {PROTOCOLS}")
        if self.stop_delta_z is not None and (
            not isinstance(self.stop_delta_z, (int, np.integer)) or self.stop_delta_z < 0
        ):
            raise ValueError(f"stop_delta_z={self.stop_delta_z!r} must be None or an integer >= 0")
        if self.convention != "paper":
            raise ValueError(
                f"convention={self.convention!r}: the ladder targets the paper's P only"
            )
        box = base_box_length(self.d, self.N)
        if box <= 2 * base_diameters(self.d, self.N).max() * START_ABOVE_JAMMING:
            raise ValueError(
                f"N={self.N} gives a box of side {box:.2f} in d={self.d}, too small (need > 2 diameters)"
            )
        floor = resolvable_pressure(self.d, self.N, self.residual_tolerance)
        if self.P_floor < floor:
            name = "P_min" if self.P_min < floor else "P_floor"
            raise ValueError(
                f"{name}={getattr(self, name):g} is below what double-double"
                f" positions resolve in d={self.d}, N={self.N} at residual_tolerance="
                f"{self.residual_tolerance:g}: P >= {floor:.2g} (overlaps ~P/2 must exceed"
                f" the positions' resolution 2^-104 L/D by {WEAK_CONTACT_MARGIN:g}"
                " / residual_tolerance)"
            )

    def pressure(self, k: int) -> float:
        return self.P_start * 10.0 ** (k / self.n_per_decade)

    def k_max(self) -> int:
        """The last rung at or below P_max."""
        return int(math.floor(self.n_per_decade * math.log10(self.P_max / self.P_start) + 1e-9))

    def low_end_pressure(self, P_isostatic: float | None) -> float:
        """The pressure the way down goes to: P_min, and at least ``isostatic_decades``
        below the first step with Delta Z = 0 (``P_isostatic``; while that step is not
        reached yet and ``isostatic_decades > 0``, P_floor), never below P_floor."""
        low = self.P_min
        if self.isostatic_decades > 0:
            below = 0.0 if P_isostatic is None else P_isostatic * 10.0**-self.isostatic_decades
            low = min(low, below)
        return max(low, self.P_floor)

    def as_dict(self) -> dict:
        return {
            key: (int(v) if isinstance(v, np.integer) else v)
            for key, v in dataclasses.asdict(self).items()
        }
