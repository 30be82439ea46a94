"""Draws of the scaled angoricity curve (alpha - offset) / A for downstream bootstraps.

The angoricity fit document carries ``curve_draws``: the scaled curve and the influence
of every series on it, the linear part of the stage's series bootstrap (each replicate
refitting A, c1 and the offset; :mod:`jamming.angoricity.refit`). A draw with fresh
series multiplicities c ~ Multinomial(n, 1/n) is ``alpha_scaled + (c - 1) @ influence``:
it has the bootstrap's spread at every step and its correlation along the ladder, so a
consumer (the entropy match of :mod:`jamming.scaling`) neither treats the cumulative
errors of a chain as independent per step nor counts the error of A twice.

This module must not fit anything or read files.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["ScaledCurveDraws", "draw_scaled_curves", "has_curve_draws"]


def has_curve_draws(fit: Mapping | None) -> bool:
    """Whether a fit document (one estimator's) carries the draw model."""
    return bool(fit) and isinstance(fit.get("curve_draws"), Mapping)


class ScaledCurveDraws:
    """The draw model of one fit's ``curve_draws``: ``.point``, ``.draw(rng, size=None)``.

    ``P`` (optional): the pressures the caller holds the curve at; ValueError unless they
    are the document's. ValueError for a fit without ``curve_draws`` (one series).
    """

    def __init__(self, fit: Mapping, P=None):
        model = fit.get("curve_draws") if fit else None
        if not isinstance(model, Mapping):
            raise ValueError(
                "the angoricity fit has no 'curve_draws' (one series, or a fit without a"
                " bootstrap): the curve has no error model to draw from"
            )
        self.point = np.asarray(model["alpha_scaled"], dtype=float)
        self.influence = np.asarray(model["influence"], dtype=float)
        self.n_series = int(model["n_series"])
        if self.influence.shape != (self.n_series, self.point.size):
            raise ValueError(
                f"curve_draws: influence of shape {self.influence.shape}, expected"
                f" ({self.n_series}, {self.point.size})"
            )
        if P is not None:
            P = np.asarray(P, dtype=float)
            mine = np.asarray(model["P"], dtype=float)
            if P.shape != mine.shape or not np.allclose(P, mine, rtol=1e-9):
                raise ValueError(
                    "curve_draws: the pressures of the curve differ from those of its fit"
                    f" ({P.size} against {mine.size} steps)"
                )

    def draw(self, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
        """One draw (n_steps,) or ``size`` draws (size, n_steps) of (alpha - offset) / A."""
        n = self.n_series
        counts = rng.multinomial(n, np.full(n, 1.0 / n), size=size).astype(float) - 1.0
        return self.point + counts @ self.influence


def draw_scaled_curves(fit: Mapping, rng: np.random.Generator, size: int, P=None) -> np.ndarray:
    """``size`` draws of (alpha - offset) / A, shape (size, n_steps) (:class:`ScaledCurveDraws`)."""
    return ScaledCurveDraws(fit, P).draw(rng, size)
