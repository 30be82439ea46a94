"""Synthetic local-pressure ladders with a known angoricity, for the angoricity stage.

Gamma-distributed local pressures Pi ~ Gamma(k, rate alpha) are exactly of the form
Omega(Pi) exp(-alpha Pi) with Omega = Pi^(k-1): the rate is the angoricity. A ladder
alpha_i = A (1/P_i + 1/sqrt(P_c P_i)) of them has a known A and P_c (docs/science.md
section 9, cases T1-T9). The defaults are those of the estimator study: k = 70 (so
A = 0.7 d m with d = 2, m = 50), A = 70, P_c = 1e-3, P in [1e-4, 1e-2].

Besides the gamma ladders: a non-gamma density of states with a known tilt (case T3),
overlapping clusters on a lattice whose marginal is exactly Gamma(k, alpha) (case T8),
:class:`SyntheticSeries`, a stand-in for a local-pressure series file's contents, and
:func:`scene_ladder_series`, whole series shaped like the default scene's (N sites,
clusters of m + 1, n_clusters per step, 20 steps per decade, a few seeds) with noise
correlated along the ladder as in one compressed packing, over any alpha(P): the model's
(:func:`ladder_alpha`) or one with a crossover the model does not have
(:func:`crossover_alpha`).
Nothing here estimates anything: these are the answers the estimators are checked
against (tests, benchmarks, the work-precision chart).
"""

from __future__ import annotations

import itertools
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
    "crossover_alpha",
    "ladder_alpha",
    "ladder_pressures",
    "lattice_cluster_samples",
    "scene_ladder_series",
]

LADDER_SHAPE = 70  # gamma shape k: A = 0.7 d m with d = 2, m = 50
LADDER_A = 70.0
LADDER_P_C = 1e-3


def ladder_alpha(P, A: float = LADDER_A, P_c: float = LADDER_P_C) -> np.ndarray:
    """The known angoricity alpha(P) = A (1/P + 1/sqrt(P_c P)) (no offset)."""
    P = np.asarray(P, dtype=float)
    return A * (1 / P + 1 / np.sqrt(P_c * P))


def ladder_pressures(per_decade: int, lo_decade: float = -4, hi_decade: float = -2) -> np.ndarray:
    """Pressures 10^lo_decade .. 10^hi_decade at ``per_decade`` steps per decade."""
    n = int(round((hi_decade - lo_decade) * per_decade)) + 1
    return np.logspace(lo_decade, hi_decade, n)


def crossover_alpha(
    P, A: float, P_x: float, jump: float = 2.0, width_decades: float = 0.25
) -> np.ndarray:
    """An angoricity the model A (1/P + 1/sqrt(P_c P)) does not describe.

    Its fluctuation shape k(P) = -P^2 d alpha / dP steps from A to A (1 + jump) around
    P_x (a logistic in log10 P of the given width): a density of states whose width
    changes at one pressure, as when the contact network reorganises. alpha = integral
    from P to infinity of k(p) / p^2 dp, on a fine grid.
    """
    P = np.asarray(P, dtype=float)
    lo, hi = np.log10(P.min()) - 1, max(np.log10(P.max()), np.log10(P_x)) + 6
    grid = np.logspace(lo, hi, 20001)
    k = A * (1 + jump / (1 + (P_x / grid) ** (1 / (width_decades * np.log(10)))))
    f = k / grid  # integrand in ln p: k / p^2 dp = (k / p) d ln p
    tail = np.concatenate(
        [np.cumsum((0.5 * (f[1:] + f[:-1]) * np.diff(np.log(grid)))[::-1])[::-1], [0.0]]
    )
    tail += k[-1] / grid[-1]
    return np.interp(np.log(P), np.log(grid), tail)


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


def _cluster_offsets(m: int) -> np.ndarray:
    """The m + 1 lattice sites nearest to the origin (ties by a fixed order)."""
    r = int(np.ceil(np.sqrt(m + 1))) + 1
    offs = [(a, b) for a in range(-r, r + 1) for b in range(-r, r + 1)]
    offs.sort(key=lambda o: (o[0] ** 2 + o[1] ** 2, o))
    return np.array(offs[: m + 1])


def scene_ladder_series(
    rng: np.random.Generator,
    P,
    alpha,
    *,
    n_series: int = 4,
    N: int = 256,
    m: int = 20,
    n_clusters: int = 1000,
    shape: float | None = None,
    ladder_corr_decades: float = 0.5,
    d: int = 2,
) -> list:
    """Local-pressure series shaped like a scene's, with a known angoricity ``alpha`` at ``P``.

    Every series is one "packing": N sites on a square lattice (N a square) carrying
    iid Gamma(shape / (m + 1), rate alpha_k) values at step k, so that a cluster (a
    site and its m nearest sites) is exactly Gamma(shape, alpha_k): the density of
    states Pi^(shape-1) tilted by alpha_k, the model of the angoricity stage. Clusters
    overlap (n_clusters centres drawn afresh per step, with replacement beyond N), and
    a site's value moves along the ladder through a Gaussian copula whose correlation
    between steps decays as exp(-Delta log10 P / ladder_corr_decades): one packing
    compressed from step to step, so the noise of a series is correlated along its
    ladder. ``shape`` defaults to 0.7 d m (the paper's A = 0.7 d m). Returns
    :class:`SyntheticSeries` with attrs d, N, m and seed (0..n_series-1).
    """
    from scipy.special import gammaincinv, ndtr

    L = int(round(math.sqrt(N)))
    if L * L != N:
        raise ValueError(f"N={N}: expected a square number of lattice sites")
    if not 1 <= m < N:
        raise ValueError(f"m={m}: expected 1 <= m < N={N}")
    P = np.asarray(P, dtype=float)
    alpha = np.asarray(alpha, dtype=float)
    if P.shape != alpha.shape or np.any(np.diff(P) <= 0) or np.any(alpha <= 0):
        raise ValueError("P must ascend and alpha be positive, one value per pressure")
    shape = 0.7 * d * m if shape is None else float(shape)
    offsets = _cluster_offsets(m)
    site_shape = shape / (m + 1)
    steps = np.abs(np.diff(np.log10(P)))
    rho = np.exp(-steps / ladder_corr_decades)
    out = []
    for s in range(n_series):
        z = rng.standard_normal(N)
        samples = []
        for k in range(P.size):
            if k:
                z = rho[k - 1] * z + math.sqrt(1 - rho[k - 1] ** 2) * rng.standard_normal(N)
            field = gammaincinv(site_shape, ndtr(z)).reshape(L, L) / alpha[k]
            G = sum(np.roll(field, tuple(-o), axis=(0, 1)) for o in offsets).ravel()
            centres = (
                rng.permutation(N)[:n_clusters]
                if n_clusters <= N
                else rng.integers(0, N, n_clusters)
            )
            samples.append(G[centres])
        out.append(SyntheticSeries(P, samples, d=d, m=m, N=N, seed=s))
    return out


class SyntheticSeries:
    """A stand-in for a local-pressure series (``jamming.localpressure.LocalPressureSeries``):
    ``.table`` (k, P), ``.samples(k)``, ``.attrs`` (d, N, m, seed), as the angoricity stage
    reads it. Without ``seed`` every instance gets a seed of its own (the stage refuses two
    series of one seed); give the same ``seed`` twice to make a duplicate."""

    _next_seed = itertools.count(1000)

    def __init__(self, P, samples, d: int = 2, m: int = 50, N: int = 1024, ks=None, seed=None):
        ks = np.arange(len(P)) if ks is None else np.asarray(ks)
        self.table = pd.DataFrame({"k": ks, "P": P})
        self._samples = {int(k): s for k, s in zip(ks, samples)}
        seed = next(SyntheticSeries._next_seed) if seed is None else int(seed)
        self.attrs = {"d": d, "m": m, "N": N, "seed": seed}

    def samples(self, k: int) -> np.ndarray:
        return self._samples[int(k)]
