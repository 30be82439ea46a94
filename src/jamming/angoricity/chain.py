"""Chaining neighbouring differences along a ladder of one set of samples per step.

Only differences of angoricity are identifiable; chaining the neighbouring ones gives
alpha(P) up to an additive constant (:func:`chain`, zero at the lowest pressure). The fit
of alpha(P) is :mod:`jamming.angoricity.fit`; several series and their bootstrap are
:mod:`jamming.angoricity.bootstrap`.

This module must not fit, resample, read files or know about series.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from jamming.angoricity.pairs import PairDifference, pair_difference

__all__ = ["Ladder", "chain"]


@dataclass(frozen=True)
class Ladder:
    """alpha at each step (ascending P), referenced to the first (lowest-P) step."""

    P: np.ndarray
    alpha: np.ndarray
    pairs: tuple[PairDifference, ...]
    method: str

    @property
    def step_values(self) -> np.ndarray:
        return np.array([p.value for p in self.pairs])

    @property
    def step_stderr(self) -> np.ndarray:
        return np.array([p.stderr for p in self.pairs])

    @property
    def shape_z_total(self) -> float:
        """Sum of the pairs' shape z-scores over sqrt(count): ~N(0, 1) without shape change."""
        z = np.array([p.diagnostics.shape_z for p in self.pairs])
        z = z[np.isfinite(z)]
        return float(z.sum() / math.sqrt(z.size)) if z.size else math.nan


def chain(
    states: Sequence,
    P: Sequence[float],
    method: str = "logistic",
    weights: Sequence | None = None,
    **options,
) -> Ladder:
    """Chain neighbouring differences along a ladder of states (any order of ``P``)."""
    if len(states) != len(P):
        raise ValueError(f"got {len(states)} sample sets but {len(P)} pressures")
    if len(states) < 2:
        raise ValueError(f"a ladder needs at least 2 steps, got {len(states)}")
    P = np.asarray(P, dtype=np.float64)
    order = np.argsort(P, kind="stable")
    pairs = []
    for a, b in zip(order[:-1], order[1:]):
        pairs.append(
            pair_difference(
                states[a],
                states[b],
                method,
                P_i=float(P[a]),
                P_j=float(P[b]),
                weights_i=None if weights is None else weights[a],
                weights_j=None if weights is None else weights[b],
                **options,
            )
        )
    values = np.array([p.value for p in pairs])
    alpha = np.concatenate([[0.0], np.cumsum(values)])
    return Ladder(P[order], alpha, tuple(pairs), method)
