"""Synthetic local-pressure ladders with a known angoricity, for the angoricity stage.

Gamma-distributed local pressures Pi ~ Gamma(k, rate alpha) are exactly of the form
Omega(Pi) exp(-alpha Pi) with Omega = Pi^(k-1): the rate is the angoricity. A ladder
alpha_i = A (1/P_i + 1/sqrt(P_c P_i)) of them has a known A and P_c (docs/science.md
section 9, cases T1-T9). The defaults are those of the estimator study: k = 70 (so
A = 0.7 d m with d = 2, m = 50), A = 70, P_c = 1e-3, P in [1e-4, 1e-2].

Besides the gamma ladders: a non-gamma density of states with a known tilt (case T3),
overlapping clusters on a lattice whose marginal is exactly Gamma(k, alpha) (case T8), and
:class:`SyntheticSeries`, a stand-in for a local-pressure series file's contents.
Nothing here estimates anything: these are the answers the estimators are checked
against (tests, benchmarks, the work-precision chart).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

__all__ = [
    "LADDER_A",
    "LADDER_P_C",
    "LADDER_SHAPE",
    "SyntheticSeries",
    "gamma_ladder",
    "gamma_pair_sd",
    "gaussian_tail_samples",
    "ladder_alpha",
    "ladder_pressures",
    "lattice_cluster_samples",
]

LADDER_SHAPE = 70  # gamma shape k: A = 0.7 d m with d = 2, m = 50
LADDER_A = 70.0
LADDER_P_C = 1e-3


def ladder_alpha(P, A: float = LADDER_A, P_c: float = LADDER_P_C) -> np.ndarray:
    """The known angoricity alpha(P) = A (1/P + 1/sqrt(P_c P)) (no offset)."""
    P = np.asarray(P, dtype=float)
    return A * (1 / P + 1 / np.sqrt(P_c * P))


def ladder_pressures(per_decade: int, lo_decade: int = -4, hi_decade: int = -2) -> np.ndarray:
    """Pressures 10^lo_decade .. 10^hi_decade at ``per_decade`` steps per decade."""
    return np.logspace(lo_decade, hi_decade, (hi_decade - lo_decade) * per_decade + 1)


def gamma_ladder(
    rng: np.random.Generator,
    P,
    n: int,
    shape: int = LADDER_SHAPE,
    A: float = LADDER_A,
    P_c: float = LADDER_P_C,
) -> list[np.ndarray]:
    """n independent local pressures Gamma(shape, rate alpha(P)) for every pressure of P."""
    return [rng.gamma(shape, 1.0 / a, n) for a in ladder_alpha(P, A, P_c)]


def gamma_pair_sd(n: int, shape: int = LADDER_SHAPE, alpha: float = 70.0) -> float:
    """Cramer-Rao SD of Delta alpha for two gammas of n samples each: sqrt(2/n) / sigma_Pi."""
    return math.sqrt(2.0 / n) / (math.sqrt(shape) / alpha)


def gaussian_tail_samples(
    rng: np.random.Generator, alpha: float, n: int, c: float, shape: int = LADDER_SHAPE
) -> np.ndarray:
    """Inverse-CDF samples of g(Pi) = Pi^(shape-1) exp(-c Pi^2) tilted by exp(-alpha Pi).

    A density of states that is not a gamma's: the tilt alpha is still known exactly.
    """
    mean = shape / alpha
    grid = np.linspace(mean * 0.2, mean * 2.5, 20001)
    logp = (shape - 1) * np.log(grid) - c * grid**2 - alpha * grid
    p = np.exp(logp - logp.max())
    cdf = np.cumsum(p)
    cdf /= cdf[-1]
    return np.interp(rng.uniform(size=n), cdf, grid)


def lattice_cluster_samples(
    rng: np.random.Generator,
    alpha: float,
    n_packings: int,
    n_clusters: int,
    L: int = 32,
    shape: int = LADDER_SHAPE,
) -> list[np.ndarray]:
    """Overlapping, correlated clusters with an exactly known marginal, one array per packing.

    Per-site iid Gamma(shape/49, alpha) on an L x L torus; a cluster is the 49 sites
    within lattice distance 4 of a random centre, so each cluster is exactly
    Gamma(shape, alpha) while clusters of one "packing" share sites.
    """
    offsets = [(a, b) for a in range(-4, 5) for b in range(-4, 5) if a * a + b * b <= 16]
    assert len(offsets) == 49
    out = []
    for _ in range(n_packings):
        field = rng.gamma(shape / 49, 1 / alpha, (L, L))
        G = sum(np.roll(field, o, axis=(0, 1)) for o in offsets)
        idx = rng.integers(0, L * L, n_clusters)
        out.append(G.ravel()[idx])
    return out


class SyntheticSeries:
    """A stand-in for a local-pressure series (``jamming.localpressure.LocalPressureSeries``):
    ``.table`` (k, P), ``.samples(k)``, ``.attrs`` (d, N, m), as the angoricity stage reads it."""

    def __init__(self, P, samples, d: int = 2, m: int = 50, N: int = 1024, ks=None):
        ks = np.arange(len(P)) if ks is None else np.asarray(ks)
        self.table = pd.DataFrame({"k": ks, "P": P})
        self._samples = {int(k): s for k, s in zip(ks, samples)}
        self.attrs = {"d": d, "m": m, "N": N}

    def samples(self, k: int) -> np.ndarray:
        return self._samples[int(k)]
