"""The ``angoricity`` section of a scene as one object, :class:`AngoricitySettings`.

Its defaults are the scene schema's (``angoricity.*``, workflow/schemas/config.schema.yaml);
this module has none of its own. It checks what the schema cannot (an estimator that is
not run cannot be the main one; the collapse and crossover windows ordered).

This module must not compute anything.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from jamming.angoricity.pairs import METHODS
from jamming.config import section_defaults

__all__ = ["AngoricitySettings"]


@dataclass(frozen=True)
class AngoricitySettings:
    """The ``angoricity`` section of a scene; :meth:`from_config` fills in the schema's defaults."""

    estimators: tuple[str, ...]
    main_estimator: str
    histogram_bins: int
    fit_P_min: float | None
    fit_P_max: float | None  # the cap: the range's top is found from the data below it
    n_bootstrap: int
    bridge_gaps: bool
    fit_min_decades: float
    residual_window_decades: float
    residual_z_max: float
    noise_smoothing_decades: float
    low_branch_x_max: float
    crossover_x_min: float
    crossover_x_max: float
    collapse_P_max: float
    collapse_min_decades: float
    collapse_median_max: float
    collapse_p90_max: float

    def __post_init__(self):
        object.__setattr__(self, "estimators", tuple(self.estimators))
        for name in self.estimators:
            if name not in METHODS:
                raise ValueError(f"estimator {name!r}: expected one of {METHODS}")
        if self.main_estimator not in self.estimators:
            raise ValueError(
                f"main estimator {self.main_estimator!r} is not among the"
                f" estimators {list(self.estimators)}"
            )
        if self.histogram_bins < 3:
            raise ValueError(f"histogram_bins={self.histogram_bins}: expected at least 3")
        if self.n_bootstrap < 0:
            raise ValueError(f"n_bootstrap={self.n_bootstrap}: expected >= 0")
        positive = (
            "fit_min_decades",
            "residual_window_decades",
            "residual_z_max",
            "noise_smoothing_decades",
            "low_branch_x_max",
            "crossover_x_min",
            "crossover_x_max",
            "collapse_P_max",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)}: expected a positive number")
        for name in ("fit_P_min", "fit_P_max"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ValueError(f"{name}={value}: expected a positive pressure or null")
        if self.fit_P_min is not None and self.fit_P_max is not None:
            if self.fit_P_min >= self.fit_P_max:
                raise ValueError(
                    f"fit_P_min={self.fit_P_min} >= fit_P_max={self.fit_P_max}: expected"
                    " the low end below the high end"
                )
        if self.crossover_x_min >= self.crossover_x_max:
            raise ValueError(
                f"crossover_x_min={self.crossover_x_min} >= crossover_x_max="
                f"{self.crossover_x_max}: expected an increasing window of P / P_c"
            )

    @property
    def collapse_thresholds(self) -> dict:
        return {
            "min_decades": self.collapse_min_decades,
            "median_max": self.collapse_median_max,
            "p90_max": self.collapse_p90_max,
        }

    @classmethod
    def from_config(
        cls, section: Mapping[str, Any] | None = None, **overrides: Any
    ) -> AngoricitySettings:
        """Settings from a config section (or none) and overrides, the rest from the schema."""
        values = {**section_defaults("angoricity"), **(section or {}), **overrides}
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(
                f"unknown angoricity settings {unknown}: expected some of {sorted(known)}"
            )
        return cls(**values)

    def replace(self, **overrides: Any) -> AngoricitySettings:
        """A copy with some settings changed (checked like the original)."""
        return AngoricitySettings.from_config(
            {f.name: getattr(self, f.name) for f in fields(self)}, **overrides
        )
