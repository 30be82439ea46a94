"""The fit range re-found in every bootstrap replicate and every leave-one-series-out curve.

The top of the fit range is chosen from the data (:func:`jamming.angoricity.fit.find_fit_range`),
so the choice is part of the estimate: a bootstrap that keeps the data's range in every
replicate leaves out how the range moves with the series drawn, and on a ladder whose
series leave the model at different pressures that is most of the error of P_c (on the
default scene, leaving one seed of four out moved P_c by 5.6 fixed-range error bars).

:class:`RangeSelector` repeats the selection on any number of curves at once. The tops
tried depend on the ladder and the settings only (:func:`jamming.angoricity.fit.range_tops`),
and on each candidate range the fit is a linear map and the window test a fixed set of
weighted sums, so they are built once: the fit operator of the range, the offset map
(weights 1 / f^2 with f the data's fit on that range), and the residual noise of that
range from the data's bootstrap (the noise model and the step errors stay the data's:
re-estimating them per replicate would need a bootstrap inside the bootstrap). Every
curve then takes the first candidate whose largest window of standardised residuals is
within the family-wise threshold, exactly as the data did; a curve for which none is
within takes the whole range, as the data would, and is counted (``no_range``).

What a replicate is tested on (:meth:`RangeSelector.select` with ``replicates=True``):
in bootstrap world the data are the truth, so a replicate's residuals hold the data's own
noise plus the resampling's, and where the model holds its windows scatter about sqrt(2)
wider than the data's. Tested raw, replicates of a model curve stop low by chance: on
12 scene-like ladders that follow the model (9 decades, 4 series, 200 replicates) 10-70 %
of the raw replicates chose a lower top and P_c_err grew by a median factor 2.4 (up to
29) over the fixed-range error, which already covers there. The test is therefore made
on the replicate minus the data's residuals over the range the data chose (0.5-5.5 % of
the replicates moved, P_c_err a median 1.05 times the fixed-range one): the truth of that bootstrap world is the data's fit where the data pass the
test and the data above. What is resampled (which series are drawn, one of them leaving
the model early) is tested as it is. Leave-one-series-out curves are real data and are
tested raw, with the noise of n-1 series (the data's times sqrt(n/(n-1))).

This module must not resample, read files or know about series.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from jamming.angoricity.fit import (
    ResidualNoise,
    StepCovariance,
    _design,
    _inside,
    linear_fit_operator,
    model,
    range_tops,
    residual_noise,
    window_steps,
    window_threshold,
)

__all__ = ["RangeSelector", "Selection"]


@dataclass(frozen=True)
class _Candidate:
    """One candidate range [lo, P_max]: its fit, offset map and window test."""

    P_max: float
    use: np.ndarray  # differences inside (bool, n_steps - 1)
    M: np.ndarray  # (2, n_steps): alpha -> (A, c1)
    o: np.ndarray  # (n_steps,): alpha -> offset
    D: np.ndarray  # (n_used, 2): the model's differences of 1/P and 1/sqrt(P)
    inv_sd: np.ndarray  # 1 / (sigma x noise scale) of the used differences
    width: int  # residuals per window
    window_sd: float  # SD of a window sum of standardised residuals
    limit: float  # family-wise threshold of the largest |window z|


@dataclass(frozen=True)
class Selection:
    """The range each curve selects and its fit: arrays over the curves."""

    index: np.ndarray  # candidate chosen (0: the whole range up to the cap)
    no_range: np.ndarray  # True: no candidate passed; the whole range is used
    P_max: np.ndarray
    A: np.ndarray
    c1: np.ndarray
    offset: np.ndarray

    @property
    def P_c(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where((self.A > 0) & (self.c1 > 0), (self.A / self.c1) ** 2, np.nan)


class RangeSelector:
    """:func:`~jamming.angoricity.fit.find_fit_range`'s selection, for many curves at once.

    Built from the data's curve ``alpha`` and its bootstrap ``boot`` (for the noise
    model) with find_fit_range's own settings; :meth:`select` applies it to curves of the
    same ladder (rows). Applied to ``alpha`` itself it returns the data's range and fit.
    """

    def __init__(
        self,
        P,
        alpha,
        cov: StepCovariance,
        P_min: float | None,
        P_cap: float | None,
        window_decades: float,
        z_max: float,
        min_decades: float,
        boot: np.ndarray,
        n_series: int,
        smoothing_decades: float,
    ):
        P = np.asarray(P, dtype=float)
        alpha = np.asarray(alpha, dtype=float)
        self.P = P
        lo, cap, _ = _inside(P, P_min, P_cap)
        width, half = window_steps(P, window_decades, smoothing_decades)
        upto_cap = _inside(P, lo, cap)[2]
        evaluate = upto_cap[:-1] & upto_cap[1:]
        _, D_all = _design(P)
        self.candidates: list[_Candidate] = []
        for hi in range_tops(P, lo, cap, window_decades, min_decades):
            inside = _inside(P, lo, hi)[2]
            try:
                M, _ = linear_fit_operator(P, cov, inside)
            except ValueError:  # too few differences: find_fit_range stops before this
                break
            A, c1 = M @ alpha
            _, o = linear_fit_operator(P, cov, inside, model(P, A, c1))
            use = inside[:-1] & inside[1:]
            noise_all = residual_noise(P, cov, inside, evaluate, boot, n_series, width, half)
            scale = noise_all.scale[use[evaluate]]
            noise = ResidualNoise(scale, noise_all.acf, noise_all.source)
            n_used = int(use.sum())
            w = min(width, n_used)
            self.candidates.append(
                _Candidate(
                    float(hi),
                    use,
                    M,
                    o,
                    D_all[use],
                    1.0 / (cov.sigma[use] * scale),
                    w,
                    math.sqrt(max(float(noise.corr(w).sum()), 1e-12)),
                    window_threshold(z_max, n_used, width),
                )
            )
        if not self.candidates:
            raise ValueError("no candidate fit range holds enough differences")
        # The data's own choice, and its residuals on the range it chose: the part of the
        # data the bootstrap world's truth does not hold (see :meth:`select`).
        first = self.passes(alpha[None, :])[0]
        self.data_index = int(np.argmax(first)) if first.any() else 0
        self.data_no_range = not first.any()
        c = self.candidates[self.data_index]
        r = np.zeros(P.size - 1)
        if not self.data_no_range:
            r[c.use] = np.diff(alpha)[c.use] - c.D @ (c.M @ alpha)
        self.data_residual = np.concatenate([[0.0], np.cumsum(r)])

    @property
    def tops(self) -> np.ndarray:
        return np.array([c.P_max for c in self.candidates])

    def passes(self, curves: np.ndarray, noise_scale: float = 1.0) -> np.ndarray:
        """(n_curves, n_candidates): whether each candidate range passes the window test.

        ``noise_scale``: the curves' noise against the data's (sqrt(n/(n-1)) for a curve
        of n-1 of the n series), dividing the window z-scores.
        """
        R = np.atleast_2d(np.asarray(curves, dtype=float))
        dR = np.diff(R, axis=1)
        out = np.empty((R.shape[0], len(self.candidates)), dtype=bool)
        zero = np.zeros((R.shape[0], 1))
        for j, c in enumerate(self.candidates):
            coef = R @ c.M.T
            z = (dR[:, c.use] - coef @ c.D.T) * c.inv_sd
            cs = np.concatenate([zero, np.cumsum(z, axis=1)], axis=1)
            worst = np.abs(cs[:, c.width :] - cs[:, : -c.width]).max(axis=1)
            worst /= c.window_sd * noise_scale
            out[:, j] = worst <= c.limit
        return out

    def select(
        self, curves: np.ndarray, replicates: bool = False, noise_scale: float = 1.0
    ) -> Selection:
        """Each curve's range (the first candidate passing; none: the whole range) and fit.

        ``replicates=True`` (bootstrap replicates of the data): the window test is made on
        the replicate minus the data's residuals over the data's range, i.e. in a
        bootstrap world whose truth is the data's fit where the data pass the test and the
        data themselves above. A replicate's residuals hold the data's noise and the
        resampling's; tested raw, their windows scatter sqrt(2) wider than the data's
        where the model holds, and replicates of a model curve stop low by chance (module
        docstring). What a replicate
        draws differently from the data (a series leaving the model early, drawn twice)
        is still tested. The fit is the replicate's own, on the range it selects (on the
        data's range the data's residuals fit to zero, so a replicate that keeps the
        range keeps its fixed-range values exactly). ``noise_scale``: :meth:`passes`.
        """
        R = np.atleast_2d(np.asarray(curves, dtype=float))
        ok = self.passes(R - self.data_residual if replicates else R, noise_scale)
        none = ~ok.any(axis=1)
        index = np.where(none, 0, np.argmax(ok, axis=1))
        A, c1, off = (np.empty(R.shape[0]) for _ in range(3))
        for j in np.unique(index):
            rows = index == j
            c = self.candidates[j]
            coef = R[rows] @ c.M.T
            A[rows], c1[rows], off[rows] = coef[:, 0], coef[:, 1], R[rows] @ c.o
        return Selection(index, none, self.tops[index], A, c1, off)
