"""The thinning knobs, and the settings they make from a finished scene.

A *setting* is the finished scene with one knob turned down (one knob at a time; the
first setting, ``full``, is the scene as it ran):

- ``stride`` s: every s-th ladder step (k divisible by s), a ladder of n_per_decade / s
  steps per decade: its targets are exactly the coarser ladder's
  (:func:`jamming.thinning.thin.thinned_targets`), so s must divide n_per_decade;
- ``seeds`` n: the first n seeds (at least 2: the errors are bootstraps over series);
- ``clusters`` f: a fraction f of the local-pressure clusters of every step;
- ``fv_runs`` r: r rare-event runs per force volume instead of the scene's (emulated from
  the recorded error bar, :mod:`jamming.thinning.thin`; 2 <= r < the scene's);
- ``fv_per_delta_z`` c: at most c force-volume steps per Delta Z per series.

The knob values come from the scene's ``thinning`` section (defaults in the schema only).
:func:`settings_for` refuses, before any work and with the knob and value named, a value
that the finished scene cannot be thinned to, or that leaves too little to fit.

This module must not read files or fit anything.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = [
    "KNOBS",
    "MIN_CLUSTERS",
    "MIN_SEEDS",
    "MIN_STEPS",
    "Knobs",
    "SceneShape",
    "Setting",
    "auto_seeds",
    "auto_strides",
    "check_config",
    "describe",
    "settings_for",
]

#: The knobs, in the order of the table and the charts' legends.
KNOBS = ("full", "stride", "seeds", "clusters", "fv_runs", "fv_per_delta_z")

#: Fewest series a setting may keep: the error bars are bootstraps over whole series.
MIN_SEEDS = 2
#: Fewest ladder steps per series a stride may leave (the angoricity fit needs at least
#: four differences, jamming.angoricity.fit.MIN_STEPS, with a residual to spare).
MIN_STEPS = 6
#: Fewest clusters per step a fraction may leave (the logistic pair estimator needs
#: overlapping samples on both sides).
MIN_CLUSTERS = 20


@dataclasses.dataclass(frozen=True)
class Setting:
    """One knob at one value (``full``: the scene as it ran, value None)."""

    knob: str
    value: float | int | None = None

    def __post_init__(self):
        if self.knob not in KNOBS:
            raise ValueError(f"thinning knob {self.knob!r}: expected one of {KNOBS}")

    @property
    def label(self) -> str:
        """A short name for tables and legends, e.g. 'stride=2'."""
        return "full" if self.knob == "full" else f"{self.knob}={self.value:g}"


@dataclasses.dataclass(frozen=True)
class Knobs:
    """The ``thinning`` section: the values of every knob to try (empty: knob not tried)."""

    strides: tuple[int, ...] | None  # None: every stride the scene allows (auto_strides)
    seeds: tuple[int, ...] | None  # None: a few subsets of the scene's seeds (auto_seeds)
    cluster_fractions: tuple[float, ...]
    fv_runs: tuple[int, ...]
    fv_per_delta_z: tuple[int, ...]

    @classmethod
    def from_config(cls, section: Mapping[str, Any] | None = None, **overrides) -> Knobs:
        """From a (validated) ``thinning`` section; missing keys take the schema's defaults."""
        from jamming.config import section_defaults

        values = {**section_defaults("thinning"), **(section or {}), **overrides}

        def ints(key):
            return None if values[key] is None else tuple(int(v) for v in values[key])

        return cls(
            strides=ints("strides"),
            seeds=ints("seeds"),
            cluster_fractions=tuple(float(v) for v in values["cluster_fractions"]),
            fv_runs=tuple(int(v) for v in values["fv_runs"]),
            fv_per_delta_z=tuple(int(v) for v in values["fv_per_delta_z"]),
        )


@dataclasses.dataclass(frozen=True)
class SceneShape:
    """What a finished scene holds, as far as the knobs need it (read from its files).

    ``min_steps``: fewest ladder steps of any series; ``n_clusters``: clusters per step
    (smallest over the series); ``n_runs``: rare-event runs per force volume;
    ``max_per_delta_z``: the force-volume cap it ran with (0: none).
    """

    n_per_decade: int
    n_seeds: int
    min_steps: int
    n_clusters: int
    n_runs: int
    max_per_delta_z: int


def _refuse(key: str, value, why: str) -> ValueError:
    return ValueError(f"thinning.{key}: {value!r} {why}")


def auto_strides(shape: SceneShape) -> tuple[int, ...]:
    """Every divisor s > 1 of n_per_decade leaving >= 2 steps per decade and
    :data:`MIN_STEPS` steps of the shortest series (the ``strides: null`` default)."""
    n = shape.n_per_decade
    return tuple(
        s
        for s in range(2, n // 2 + 1)
        if n % s == 0 and math.ceil(shape.min_steps / s) >= MIN_STEPS
    )


def auto_seeds(shape: SceneShape) -> tuple[int, ...]:
    """2, n/4, n/2, 3n/4 of the scene's n seeds, those in [2, n) (``seeds: null``)."""
    n = shape.n_seeds
    return tuple(sorted({v for v in (2, n // 4, n // 2, 3 * n // 4) if 2 <= v < n}))


def settings_for(knobs: Knobs, shape: SceneShape) -> list[Setting]:
    """``full`` and every knob value the scene can be thinned to; ValueError otherwise.

    A value equal to the scene's own (stride 1, all seeds, fraction 1, the scene's runs
    or cap) is the full setting again and is left out. ``None`` for strides or seeds
    takes :func:`auto_strides` / :func:`auto_seeds`.
    """
    out = [Setting("full")]
    strides = auto_strides(shape) if knobs.strides is None else knobs.strides
    seeds = auto_seeds(shape) if knobs.seeds is None else knobs.seeds
    for s in strides:
        if s < 1:
            raise _refuse("strides", s, "is not a stride: expected an integer >= 1")
        if shape.n_per_decade % s:
            raise _refuse(
                "strides",
                s,
                f"does not divide the scene's n_per_decade={shape.n_per_decade}: every"
                f" step in {s} is not a ladder of whole steps per decade",
            )
        left = math.ceil(shape.min_steps / s)
        if left < MIN_STEPS:
            raise _refuse(
                "strides",
                s,
                f"leaves about {left} ladder steps of the shortest series ({shape.min_steps}"
                f" steps); the fits need at least {MIN_STEPS}: use a smaller stride",
            )
        if s > 1:
            out.append(Setting("stride", s))
    for n in seeds:
        if n < MIN_SEEDS:
            raise _refuse(
                "seeds", n, f"series are too few: the bootstrap errors need at least {MIN_SEEDS}"
            )
        if n > shape.n_seeds:
            raise _refuse("seeds", n, f"is more than the scene's {shape.n_seeds} seeds")
        if n < shape.n_seeds:
            out.append(Setting("seeds", n))
    for f in knobs.cluster_fractions:
        if not 0 < f <= 1:
            raise _refuse("cluster_fractions", f, "is not a fraction in (0, 1]")
        if round(f * shape.n_clusters) < MIN_CLUSTERS:
            raise _refuse(
                "cluster_fractions",
                f,
                f"leaves {round(f * shape.n_clusters)} of the scene's {shape.n_clusters}"
                f" clusters per step; the angoricity needs at least {MIN_CLUSTERS}",
            )
        if f < 1:
            out.append(Setting("clusters", f))
    for r in knobs.fv_runs:
        if r < 2:
            raise _refuse("fv_runs", r, "runs are too few: the rare-event error needs 2")
        if r > shape.n_runs:
            raise _refuse(
                "fv_runs", r, f"is more than the scene's {shape.n_runs} runs (cannot add runs)"
            )
        if r < shape.n_runs:
            out.append(Setting("fv_runs", r))
    for c in knobs.fv_per_delta_z:
        if c < 1:
            raise _refuse("fv_per_delta_z", c, "is not a cap: expected an integer >= 1")
        if shape.max_per_delta_z and c >= shape.max_per_delta_z:
            continue  # the scene's own cap or looser: the full setting again
        out.append(Setting("fv_per_delta_z", c))
    return out


def describe(settings: Sequence[Setting]) -> str:
    """'full, stride=2, ...' for logs."""
    return ", ".join(s.label for s in settings)


def check_config(config: Mapping[str, Any]) -> list[Setting]:
    """The settings a validated scene's ``thinning`` section makes, checked against the
    scene's own settings before any job; ValueError as :func:`settings_for`.

    The scene's series are not run yet: their steps are the cost model's expectation
    (:func:`jamming.cluster.ladder_steps`, the shortest over the systems).
    """
    from jamming.cluster import ladder_steps

    steps = min(
        ladder_steps(int(s["d"]), int(s["N"]), config["packing"]) for s in config["systems"]
    )
    fv = config["forcevolume"]
    shape = SceneShape(
        n_per_decade=int(config["packing"]["n_per_decade"]),
        n_seeds=len(config["seeds"]),
        min_steps=int(steps),
        n_clusters=int(config["localpressure"]["n_clusters"]),
        n_runs=int(fv["n_runs"]),
        max_per_delta_z=int(fv.get("max_per_delta_z") or 0),
    )
    return settings_for(Knobs.from_config(config.get("thinning")), shape)
