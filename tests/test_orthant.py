"""Botev minimax tilting (jamming.forcevolume.orthant) against closed-form Gaussian orthant probabilities."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import special, stats

from jamming.forcevolume.orthant import log_normal_mass, orthant_probability, truncated_normal
from jamming.testsystems import weyl_a_gram, weyl_b_gram


def test_log_normal_mass_tails_and_centre():
    a = np.array([-1.0, 0.0, 5.0, 40.0, -np.inf, -30.0, 2.0])
    b = np.array([1.0, np.inf, np.inf, np.inf, -38.0, -29.0, 2.0 + 1e-9])
    got = log_normal_mass(a, b)
    ref = [
        math.log(special.ndtr(1) - special.ndtr(-1)),
        math.log(0.5),
        special.log_ndtr(-5.0),
        special.log_ndtr(-40.0),  # ~ -804: far below double precision of P itself
        special.log_ndtr(-38.0),
        special.log_ndtr(-29.0)
        + math.log1p(-math.exp(special.log_ndtr(-30.0) - special.log_ndtr(-29.0))),
        math.log(1e-9) - 2.0 - 0.5 * math.log(2 * math.pi),
    ]
    np.testing.assert_allclose(got, ref, rtol=1e-7)


@pytest.mark.parametrize(
    "lo,hi", [(5.0, np.inf), (-0.4, 0.3), (-3.0, 3.0), (-np.inf, -8.0), (30.0, 30.5)]
)
def test_truncated_normal_matches_scipy(lo, hi):
    rng = np.random.default_rng(1)
    x = truncated_normal(np.full(20000, lo), np.full(20000, hi), rng)
    assert np.all((x >= lo) & (x <= hi))
    ks = stats.kstest(x, stats.truncnorm(lo, hi).cdf)
    assert ks.pvalue > 1e-4, ks


@pytest.mark.parametrize("k", [1, 2, 10, 100])
def test_independent_orthant_is_exact(k):
    res = orthant_probability(np.eye(k), rng=0)
    assert res.converged
    assert res.log_p == pytest.approx(-k * math.log(2), abs=1e-10)
    assert res.log_upper_bound >= res.log_p - 1e-10


def test_bivariate_closed_form_and_box():
    for rho in (-0.6, -0.3, 0.2, 0.9):
        res = orthant_probability([[1, rho], [rho, 1]], n_samples=20000, rng=1)
        truth = 0.25 + math.asin(rho) / (2 * math.pi)
        assert abs(res.log_p - math.log(truth)) < 4 * res.log_stderr + 1e-12
    # A box with independent coordinates: the tilted sampler has zero variance.
    res = orthant_probability(np.eye(3), lower=-1.0, upper=1.0, rng=0)
    assert res.log_p == pytest.approx(3 * math.log(special.ndtr(1) - special.ndtr(-1)), rel=1e-12)


@pytest.mark.parametrize(
    "name,sigma,log_truth",
    [
        ("equicorr k=10", 0.5 * np.eye(10) + 0.5, -math.log(11)),
        ("equicorr k=60", 0.5 * np.eye(60) + 0.5, -math.log(61)),
        ("Weyl A_20", weyl_a_gram(20), -special.gammaln(22)),
        ("Weyl A_50 (e^-152)", weyl_a_gram(50), -special.gammaln(52)),
        ("Weyl B_30", weyl_b_gram(30), -30 * math.log(2) - special.gammaln(31)),
    ],
)
def test_known_orthant_probabilities(name, sigma, log_truth):
    res = orthant_probability(sigma, n_samples=4000, rng=3)
    assert res.converged, res.diagnostics
    z = (res.log_p - log_truth) / res.log_stderr
    assert abs(z) < 4, (name, res.log_p, log_truth, res.log_stderr)
    assert res.log_stderr < 0.02
    # psi* is a deterministic upper bound on P.
    assert res.log_upper_bound >= log_truth


def test_result_is_an_estimate_of_p():
    from jamming.estimate import Estimate

    res = orthant_probability(weyl_a_gram(8), rng=42)
    assert isinstance(res, Estimate) and res.converged
    assert res.value == pytest.approx(math.exp(res.log_p), rel=1e-12)
    assert res.stderr == pytest.approx(res.value * res.log_stderr, rel=1e-12)


def test_same_seed_same_answer():
    a = orthant_probability(weyl_a_gram(8), rng=42)
    b = orthant_probability(weyl_a_gram(8), rng=42)
    assert a.log_p == b.log_p


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="square"):
        orthant_probability(np.ones((2, 3)))
    with pytest.raises(ValueError, match="symmetric"):
        orthant_probability([[1, 0.5], [0.2, 1]])
    with pytest.raises(ValueError, match="positive definite|singular"):
        orthant_probability([[1, 1], [1, 1]])
    with pytest.raises(ValueError, match="positive definite|singular"):
        orthant_probability([[1, 2], [2, 1]])
    with pytest.raises(ValueError, match="exceed"):
        orthant_probability(np.eye(2), lower=[1, 1], upper=[0, 2])
