"""alpha(P) of an ensemble of independent series, with the bootstrap over whole series.

Clusters of one packing overlap and are strongly correlated (the effective sample size
of a packing is about N/(m+1)), so the error bars of alpha(P) come from resampling whole
independent series (seeds), never clusters (docs/science.md section 9, case T8). The
samples of every series are pooled per ladder step (:class:`Ensemble`); each bootstrap
replicate draws the series with replacement and recomputes every difference from
per-series sums (:func:`bootstrap_pair`). With one series no error bar is given.

alpha is zero at the reference step: the lowest pressure that every series reached, so
that the error bars are defined everywhere.

This module must not fit alpha(P), read files, or compute local pressures.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from jamming.angoricity.pairs import (
    METHODS,
    MIN_COUNT,
    SEPARATION_LIMIT,
    OverlapError,
    _logistic_fit,
    _moments,
    _wsum,
    pair_difference,
)
from jamming.config import default

__all__ = ["CurveResult", "Ensemble", "angoricity_curve", "bootstrap_pair"]


@dataclass
class Ensemble:
    """Samples of several independent series, aligned by ladder index k (ascending P)."""

    ks: np.ndarray
    P: np.ndarray  # mean measured P of each step over the series that have it
    samples: list  # [series][step] -> ndarray or None

    dropped: int = 0  # steps left out because too few series reached them

    @property
    def n_series(self) -> int:
        return len(self.samples)

    @property
    def reference(self) -> int:
        """Index of the reference step: the lowest pressure that every series reached."""
        full = [
            a for a in range(self.P.size) if all(series[a] is not None for series in self.samples)
        ]
        return full[0] if full else 0

    @classmethod
    def from_series(cls, series_list: Sequence, min_series: int | None = None) -> Ensemble:
        """From LocalPressureSeries-like objects (``.table`` with k, P; ``.samples(k)``).

        Steps reached by fewer than ``min_series`` series (default: 2 when there are
        several) are left out: a bootstrap over one series has no spread.
        """
        if not series_list:
            raise ValueError("no local-pressure series given")
        if min_series is None:
            min_series = min(2, len(series_list))
        P_of: dict[int, list[float]] = {}
        for s in series_list:
            for k, p in zip(s.table["k"], s.table["P"]):
                P_of.setdefault(int(k), []).append(float(p))
        kept = [k for k in P_of if len(P_of[k]) >= min_series]
        ks = np.array(sorted(kept, key=lambda k: np.mean(P_of[k])), dtype=np.int64)
        P = np.array([np.mean(P_of[int(k)]) for k in ks])
        samples = []
        for s in series_list:
            have = {int(k) for k in s.table["k"]}
            samples.append([s.samples(int(k)) if int(k) in have else None for k in ks])
        return cls(ks, P, samples, len(P_of) - len(kept))


def _compress(samples: np.ndarray):
    """Distinct values and their counts: clusters drawn with replacement repeat exactly."""
    values, counts = np.unique(np.asarray(samples, dtype=np.float64), return_counts=True)
    return values, counts.astype(np.float64)


def _pair_arrays(ens: Ensemble, a: int):
    """Pooled samples of steps a, a+1 over the series having both, as (values, counts,
    series index) per step, and the list of those series."""
    both = [
        s
        for s in range(ens.n_series)
        if ens.samples[s][a] is not None and ens.samples[s][a + 1] is not None
    ]
    if not both:
        raise OverlapError(
            f"no series holds both ladder steps P={ens.P[a]:.6g} and P={ens.P[a + 1]:.6g}:"
            " the chain of differences is broken there"
        )
    out = []
    for step in (a, a + 1):
        parts = [_compress(ens.samples[s][step]) for s in both]
        x = np.concatenate([v for v, _ in parts])
        w = np.concatenate([c for _, c in parts])
        idx = np.concatenate([np.full(v.size, s) for s, (v, _) in zip(both, parts)])
        out.append((x, w, idx))
    return out[0], out[1], both


# ------------------------------------------------------------------ series bootstrap of one pair


def _per_series(values, idx, n_s):
    """Sums over the samples of each series: (n_s,) or (n_s, k) for 2-d values."""
    if values.ndim == 1:
        return np.bincount(idx, weights=values, minlength=n_s)
    return np.stack([np.bincount(idx, weights=v, minlength=n_s) for v in values.T], axis=1)


def _boot_variance(side_i, side_j, C, n_s):
    """Exact replicate values of the variance estimator from per-series power sums."""
    stats = []
    for x, w, idx in (side_i, side_j):
        centre = _wsum(w, x) / w.sum()
        d = x - centre
        sums = C @ _per_series(np.column_stack([w, w * d, w * d * d]), idx, n_s)
        n = sums[:, 0]
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = sums[:, 1] / n
            var = (sums[:, 2] - n * mean**2) / (n - 1)
        stats.append((centre + mean, var, n))
    (mi, vi, ni), (mj, vj, nj) = stats
    with np.errstate(invalid="ignore", divide="ignore"):
        out = -(mj - mi) / np.sqrt(vi * vj)
    out[(ni < 2) | (nj < 2) | ~(vi > 0) | ~(vj > 0)] = np.nan
    return out


def _boot_logistic(side_i, side_j, C, n_s):
    """One Newton step from the pooled fit per replicate, from per-series score and
    information: second-order close to refitting (checked in the tests), O(n_series)."""
    (xi, wi, si), (xj, wj, sj) = side_i, side_j
    ni, mi, vi, _, _ = _moments(xi, wi)
    nj, mj, vj, _, _ = _moments(xj, wj)
    beta, _, converged, _, mu, sd = _logistic_fit(xi, wi, xj, wj, mi, vi, mj, vj)
    if not converged or not np.all(np.isfinite(beta)):
        return np.full(C.shape[0], np.nan)
    z = (np.concatenate([xi, xj]) - mu) / sd
    y = np.concatenate([np.zeros(xi.size), np.ones(xj.size)])
    w = np.concatenate([wi, wj])
    idx = np.concatenate([si, sj])
    eta = beta[0] + beta[1] * z
    prob = 0.5 * (1.0 + np.tanh(0.5 * eta))
    r, v = w * (y - prob), w * prob * (1.0 - prob)
    per = _per_series(np.column_stack([r, r * z, v, v * z, v * z * z]), idx, n_s)
    g0, g1, h00, h01, h11 = (C @ per).T
    det = h00 * h11 - h01 * h01
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = beta[1] + (h00 * g1 - h01 * g0) / det
    out = -slope / sd
    out[~(det > 0) | (np.abs(slope) > SEPARATION_LIMIT)] = np.nan
    return out


def _boot_histogram(side_i, side_j, C, n_s, bins, min_count):
    """Replicate values of the histogram estimator on the pooled sample's bins."""
    (xi, _, _), (xj, _, _) = side_i, side_j
    lo, hi = max(xi.min(), xj.min()), min(xi.max(), xj.max())
    edges = np.linspace(lo, hi, bins + 1)
    counts, totals = [], []
    for x, w, idx in (side_i, side_j):
        b = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, bins - 1)
        inside = (x >= lo) & (x <= hi)
        per = np.zeros((n_s, bins))
        np.add.at(per, (idx[inside], b[inside]), w[inside])
        counts.append(C @ per)
        totals.append(C @ np.bincount(idx, weights=w, minlength=n_s))
    ci, cj = counts
    use = (ci >= min_count) & (cj >= min_count)
    centres = 0.5 * (edges[:-1] + edges[1:])
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.log(cj / totals[1][:, None]) - np.log(ci / totals[0][:, None])
        weight = np.where(use, 1.0 / (1.0 / ci + 1.0 / cj), 0.0)
    ratio = np.where(use, ratio, 0.0)
    sw = weight.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        xm = (weight * centres).sum(axis=1) / sw
        ym = (weight * ratio).sum(axis=1) / sw
        dx = centres[None, :] - xm[:, None]
        slope = (weight * dx * (ratio - ym[:, None])).sum(axis=1) / (weight * dx * dx).sum(axis=1)
    out = -slope
    out[use.sum(axis=1) < 3] = np.nan
    return out


def _boot_refit(side_i, side_j, C, method, options):
    """Replicate values by refitting the weighted pooled samples (slow; the reference)."""
    (xi, wi, si), (xj, wj, sj) = side_i, side_j
    out = np.full(C.shape[0], np.nan)
    for b, c in enumerate(C):
        try:
            out[b] = pair_difference(
                xi,
                xj,
                method,
                weights_i=wi * c[si],
                weights_j=wj * c[sj],
                **dict(options, shape_test=False),
            ).value
        except ValueError:  # OverlapError included: this replicate has no value here
            pass
    return out


def bootstrap_pair(side_i, side_j, C, method, n_s, options=None, refit=False):
    """Values of one difference for each row of series multiplicities ``C`` (B, n_s)."""
    options = dict(options or {})
    if refit:
        return _boot_refit(side_i, side_j, C, method, options)
    if method == "variance":
        return _boot_variance(side_i, side_j, C, n_s)
    if method == "logistic":
        return _boot_logistic(side_i, side_j, C, n_s)
    bins = options.get("bins")
    if bins is None:
        bins = default("angoricity.histogram_bins")
    return _boot_histogram(side_i, side_j, C, n_s, bins, options.get("min_count", MIN_COUNT))


@dataclass
class CurveResult:
    """alpha(P) of one estimator on an ensemble, with the series bootstrap."""

    method: str
    P: np.ndarray
    ks: np.ndarray
    alpha: np.ndarray  # zero at the reference step (lowest P reached by every series)
    pairs: list  # PairDifference of the pooled samples
    n_series_pair: np.ndarray  # series used for each difference
    boot_alpha: np.ndarray | None  # (n_boot, n_steps), NaN rows where a replicate failed
    n_series: int
    bridged: tuple = ()  # pairs (index a: steps a, a+1) bridged by the variance estimator
    boot_counts: np.ndarray | None = None  # (n_boot, n_series) multiplicities of the draws
    # (n_series, n_steps): alpha with each series left out (the jackknife), computed like
    # a replicate; NaN where only the series left out reached a step; None with one series
    jack_alpha: np.ndarray | None = None

    @property
    def boot_steps(self) -> np.ndarray | None:
        """Replicate values of every difference (n_boot, n_steps - 1); None with one series."""
        return None if self.boot_alpha is None else np.diff(self.boot_alpha, axis=1)

    @property
    def step_stderr(self) -> np.ndarray:
        """iid stderr of every difference (too small for correlated clusters)."""
        return np.array([p.stderr for p in self.pairs])

    @property
    def alpha_stderr(self) -> np.ndarray:
        """Bootstrap SD of alpha anchored at the reference step (NaN with one series).

        It holds the common shift that the fit's offset absorbs: not the error of a point
        of the collapse (that is :mod:`jamming.angoricity.refit`'s ``alpha_err``).
        """
        if self.boot_alpha is None:
            return np.full(self.P.size, np.nan)
        ok = np.all(np.isfinite(self.boot_alpha), axis=1)
        return np.std(self.boot_alpha[ok], axis=0, ddof=1)


def angoricity_curve(
    ens: Ensemble,
    method: str = "logistic",
    n_bootstrap: int | None = None,
    rng: np.random.Generator | None = None,
    bridge_gaps: bool | None = None,
    refit: bool = False,
    **options,
) -> CurveResult:
    """alpha(P) from pooled samples, with a bootstrap over whole series (seeds).

    Each replicate draws n_series series with replacement, pools their samples (as
    multiplicity weights) and recomputes every difference; replicates where some
    difference cannot be estimated are kept as NaN rows (counted in the fit output).
    With one series there is no bootstrap (``boot_alpha`` is None).

    A pair without overlap raises OverlapError (naming both pressures). Only with
    ``bridge_gaps=True`` is such a pair bridged by the variance estimator, which needs no
    overlap; bridged pairs are listed in ``bridged`` and in the outputs.

    Replicates are cheap: variance and histogram (on the pooled sample's bins) are
    recomputed exactly from per-series sums; logistic takes one Newton step from the
    pooled fit with per-series score and information. ``refit=True`` refits every
    replicate instead (slow; the reference the fast paths are tested against). The same
    way, ``jack_alpha`` holds the curve with each series left out in turn.

    ``n_bootstrap``, ``bridge_gaps`` and (histogram) ``bins`` default to the scene's
    ``angoricity.n_bootstrap``, ``angoricity.bridge_gaps``, ``angoricity.histogram_bins``;
    ``options`` go to :func:`pair_difference`.
    """
    if method not in METHODS:
        raise ValueError(f"method={method!r}: expected one of {METHODS}")
    if ens.P.size < 2:
        raise ValueError(f"a ladder needs at least 2 steps, got {ens.P.size}")
    if n_bootstrap is None:
        n_bootstrap = default("angoricity.n_bootstrap")
    if bridge_gaps is None:
        bridge_gaps = default("angoricity.bridge_gaps")
    if method == "histogram" and options.get("bins") is None:
        options["bins"] = default("angoricity.histogram_bins")
    rng = np.random.default_rng(0) if rng is None else rng
    n_s = ens.n_series
    boot = n_s > 1 and n_bootstrap > 0
    counts = rng.multinomial(n_s, np.full(n_s, 1.0 / n_s), size=n_bootstrap) if boot else None
    steps = ens.P.size - 1
    pairs, used = [], np.zeros(steps, dtype=np.int64)
    boot_steps = np.full((n_bootstrap, steps), np.nan) if boot else None
    jack = 1 - np.eye(n_s, dtype=np.int64) if boot else None  # leave one series out
    jack_steps = np.full((n_s, steps), np.nan) if boot else None
    bridged: list[int] = []
    for a in range(steps):
        side_i, side_j, both = _pair_arrays(ens, a)
        (xi, wi, _), (xj, wj, _) = side_i, side_j
        used[a] = len(both)
        pair_method, pair_opts = method, options
        try:
            pair = pair_difference(
                xi,
                xj,
                method,
                P_i=float(ens.P[a]),
                P_j=float(ens.P[a + 1]),
                weights_i=wi,
                weights_j=wj,
                **options,
            )
        except OverlapError as exc:
            if not bridge_gaps:
                raise OverlapError(
                    f"{exc} (estimator {method!r}; angoricity.bridge_gaps"
                    " would bridge it with the variance estimator)"
                ) from None
            pair_method, pair_opts = "variance", {"require_overlap": False}
            pair = pair_difference(
                xi,
                xj,
                "variance",
                P_i=float(ens.P[a]),
                P_j=float(ens.P[a + 1]),
                weights_i=wi,
                weights_j=wj,
                require_overlap=False,
            )
            bridged.append(a)
        pairs.append(pair)
        if not boot:
            continue
        C = counts.copy()
        for b in np.flatnonzero(C[:, both].sum(axis=1) == 0):
            # None of the series reaching these steps was drawn: draw among them (a
            # conditional bootstrap for the ends of the ladder, where only some reach).
            C[b] = 0
            C[b, both] = rng.multinomial(len(both), np.full(len(both), 1.0 / len(both)))
        J = jack[jack[:, both].sum(axis=1) > 0]
        values = bootstrap_pair(
            side_i, side_j, np.vstack([C, J]), pair_method, n_s, pair_opts, refit
        )
        boot_steps[:, a] = values[:n_bootstrap]
        jack_steps[jack[:, both].sum(axis=1) > 0, a] = values[n_bootstrap:]
    ref = ens.reference
    alpha = np.concatenate([[0.0], np.cumsum([p.value for p in pairs])])
    alpha -= alpha[ref]
    boot_alpha = jack_alpha = None
    if boot:
        boot_alpha, jack_alpha = (
            np.concatenate([np.zeros((rows.shape[0], 1)), np.cumsum(rows, axis=1)], axis=1)
            for rows in (boot_steps, jack_steps)
        )
        boot_alpha -= boot_alpha[:, ref : ref + 1]
        jack_alpha -= jack_alpha[:, ref : ref + 1]
    return CurveResult(
        method,
        ens.P.copy(),
        ens.ks.copy(),
        alpha,
        pairs,
        used,
        boot_alpha,
        n_s,
        tuple(bridged),
        counts,
        jack_alpha,
    )
