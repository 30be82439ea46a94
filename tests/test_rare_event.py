"""Tests of jamming.forcevolume.rare_event against closed-form Gaussian cone probabilities.

Closed forms: orthant (2^-k), equicorrelated rows with rho = 1/2 (1/(k+1)) and rho = 0.1
(1-D quadrature), Weyl chamber A_m (1/(m+1)!), redundant rows, rotated direct sums
(P1 P2).  Failure modes: empty cones, non-termination (level cap), bad input.  The numba
move kernel is checked step by step against a pure-NumPy reference.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from jamming.forcevolume import rare_event as re_mod
from jamming.forcevolume.rare_event import RareEventResult, log_cone_probability
from jamming.forcevolume.rare_event_run import whitened_sweep
from jamming.testsystems import (
    direct_sum,
    equicorrelated,
    equicorrelated_log_p,
    orthant,
    polygon_cone,
    weyl_a,
)

# ------------------------------------------------------------------ closed-form cones
# (jamming.testsystems.cones: each returns (rows, log P))


def random_rotation(k, rng):
    q, r = np.linalg.qr(rng.standard_normal((k, k)))
    return q * np.sign(np.diag(r))


def with_redundant_rows(A, n_extra, rng):
    """Add nonnegative combinations of the rows: they cut nothing off."""
    w = rng.exponential(size=(n_extra, A.shape[0])) * (rng.random((n_extra, A.shape[0])) < 0.3)
    w = w[w.sum(axis=1) > 0]
    extra = w @ A
    extra /= np.linalg.norm(extra, axis=1)[:, None]
    return np.vstack([A, extra])


def check_estimate(res, truth, floor=0.05, max_se=None):
    __tracebackhide__ = True
    assert isinstance(res, RareEventResult)
    assert res.converged, res.diagnostics.get("warning")
    assert np.isfinite(res.log_p) and np.isfinite(res.log_stderr) and res.log_stderr > 0
    err = abs(res.log_p - truth)
    assert err <= 4.0 * res.log_stderr + floor, (
        f"log_p {res.log_p:.4f} vs truth {truth:.4f}: error {err:.3f} > 4 x SE {res.log_stderr:.3f} + {floor}"
    )
    if max_se is not None:
        assert res.log_stderr <= max_se, f"stated SE {res.log_stderr:.3f} > {max_se}"


# ------------------------------------------------------------------------ closed forms


@pytest.mark.parametrize(
    "name, cone, truth",
    [
        ("orthant10", orthant(10), -10 * math.log(2)),
        ("equicorr_half_10", equicorrelated(10, 0.5), -math.log(11)),
        ("weyl_A10", weyl_a(10), -math.lgamma(12)),
        ("equicorr_0.1_20", equicorrelated(20, 0.1), equicorrelated_log_p(20, 0.1)),
    ],
)
def test_small_closed_forms(name, cone, truth):
    A, log_p = cone
    assert log_p == pytest.approx(truth, abs=1e-12)
    res = log_cone_probability(A, 11, n_particles=400, n_runs=4)
    check_estimate(res, truth, max_se=0.2)


def test_log_p_is_log_mean_of_runs_and_fields():
    res = log_cone_probability(orthant(6)[0], 3, n_particles=200, n_runs=5)
    runs = res.run_log_p
    assert runs.shape == (5,) and res.n_levels.shape == (5,)
    log_mean = math.log(np.mean(np.exp(runs)))
    assert res.diagnostics["log_mean_p"] == pytest.approx(log_mean, abs=1e-12)
    rel = np.exp(runs - log_mean)
    spread = np.std(rel, ddof=1) / math.sqrt(5)
    assert res.diagnostics["stderr_spread"] == pytest.approx(spread, rel=1e-12)
    assert res.log_stderr == max(spread, res.diagnostics["stderr_weights"])
    # the log of a mean of unbiased runs is low by var / 2R: log_p adds s^2 / 2
    assert res.log_p == pytest.approx(log_mean + spread**2 / 2, abs=1e-12)
    assert res.diagnostics["log_correction"] == pytest.approx(spread**2 / 2, abs=1e-15)
    assert res.seconds > 0 and res.diagnostics["method"] == "ep-smc"
    assert len(res.diagnostics["runs"]) == 5


def test_the_pilot_fixes_the_schedule_of_every_run():
    res = log_cone_probability(weyl_a(8)[0], 4, n_particles=300, n_runs=3)
    pilot = res.diagnostics["pilot"]
    assert pilot["n_particles"] == 100 and pilot["converged"]  # 0.3 N, at least 100
    runs = res.diagnostics["runs"]
    for run in runs:
        assert run["betas"] == runs[0]["betas"] and run["c"] == runs[0]["c"]
        assert run["sweeps_per_step"] == runs[0]["sweeps_per_step"]
    assert len(runs[0]["betas"]) == pilot["levels"] + 1
    assert sum(runs[0]["sweeps_per_step"]) == pilot["sweeps"]
    assert np.all(res.n_levels == pilot["levels"])
    # without the pilot each run adapts on its own (the old, O(1/N)-biased estimator)
    free = log_cone_probability(weyl_a(8)[0], 4, n_particles=300, n_runs=3, pilot=False)
    assert "pilot" not in free.diagnostics
    assert len({tuple(r["betas"]) for r in free.diagnostics["runs"]}) == 3


@pytest.mark.parametrize(
    "name, cone, truth",
    [
        ("orthant30", orthant(30), -30 * math.log(2)),
        ("weyl_A10", weyl_a(10), -math.lgamma(12)),
        ("equicorr_0.1_20", equicorrelated(20, 0.1), equicorrelated_log_p(20, 0.1)),
    ],
)
def test_shrinkage_moves_and_a_wide_start(name, cone, truth):
    """The options the Delta Z ~ 100 benchmark measures: the constraints by shrinkage
    (moves & 8) and q0(K) from 20 N direct draws; same closed forms, same tolerance."""
    A = cone[0]
    res = log_cone_probability(
        A, 5, n_particles=400, n_runs=4, analytic_arc=False, start_factor=20, min_fraction=0.05
    )
    check_estimate(res, truth, max_se=0.15)
    run = res.diagnostics["runs"][0]
    assert run["n_start"] == 20 * 400 and run["final_outside"] == 0
    # at least N draws inside the cone: the particles start distinct
    assert run["q0_fraction"] * run["n_start"] >= 400
    assert res.diagnostics["pilot"]["n_particles"] == 120


def test_result_is_an_estimate_of_p():
    from jamming.estimate import Estimate

    res = log_cone_probability(orthant(6)[0], 3, n_particles=200, n_runs=3)
    assert isinstance(res, Estimate)
    assert res.value == pytest.approx(math.exp(res.log_p), rel=1e-12)
    assert res.stderr == pytest.approx(res.value * res.log_stderr, rel=1e-12)
    empty = log_cone_probability(np.array([[1.0], [-1.0]]), 0, n_particles=16, n_runs=2)
    assert empty.value == 0.0 and empty.stderr == 0.0


def test_same_seed_same_answer_and_generator_accepted():
    A = weyl_a(6)[0]
    r1 = log_cone_probability(A, 42, n_particles=200, n_runs=2)
    r2 = log_cone_probability(A, np.random.default_rng(42), n_particles=200, n_runs=2)
    r3 = log_cone_probability(A, 43, n_particles=200, n_runs=2)
    np.testing.assert_array_equal(r1.run_log_p, r2.run_log_p)
    assert not np.array_equal(r1.run_log_p, r3.run_log_p)


def test_rotation_and_row_order_do_not_matter():
    rng = np.random.default_rng(0)
    A = equicorrelated(8, 0.5)[0]
    B = (A @ random_rotation(8, rng))[rng.permutation(8)]
    truth = -math.log(9)
    check_estimate(log_cone_probability(B, 5, n_particles=400, n_runs=4), truth, max_se=0.2)


@pytest.mark.parametrize("row_margin", [-math.inf, 0.5, 3.0, None])
def test_row_subset_with_the_full_cone_at_the_end(row_margin):
    """m > 4 k: the runs move on the rows closest to the EP mean and weight by the full cone
    at the end; any subset gives the same answer (it sets only the cost). -inf: only the
    k closest rows, so that the last step (and the pilot's added rows) do the work."""
    rng = np.random.default_rng(2)
    base = equicorrelated(8, 0.5)[0]
    A = with_redundant_rows(base @ random_rotation(8, rng), 60, rng)
    assert A.shape[0] > 4 * 8
    res = log_cone_probability(A, 6, n_particles=400, n_runs=4, row_margin=row_margin)
    check_estimate(res, -math.log(9), max_se=0.2)
    d = res.diagnostics
    if row_margin is None:
        assert "rows_subset_initial" not in d and d["rows_used"] == A.shape[0]
        return
    assert d["rows_subset_initial"] >= 8 and d["rows_used"] >= d["rows_subset_initial"]
    for run in d["runs"]:
        assert 0.0 < run["full_fraction"] <= 1.0
    if row_margin == -math.inf:
        assert d["rows_subset_initial"] == 8 and d["pilot"]["full_fraction"] < 1.0
        # the pilot added the rows its particles violated: the runs lose few particles
        assert np.mean([r["full_fraction"] for r in d["runs"]]) > d["pilot"]["full_fraction"]


def test_a_given_interior_direction_replaces_the_lp(monkeypatch):
    A = equicorrelated(6, 0.5)[0]
    u = np.ones(6)  # A u > 0: every row has a positive sum
    calls = []
    true_lp = re_mod._interior_margin
    monkeypatch.setattr(re_mod, "_interior_margin", lambda A: calls.append(1) or true_lp(A))
    res = log_cone_probability(A, 3, n_particles=200, n_runs=2, interior=u)
    assert not calls and res.diagnostics["interior_margin"] == pytest.approx(np.min(A @ u))
    # a direction that is not interior is not trusted: the LP runs
    log_cone_probability(A, 3, n_particles=200, n_runs=2, interior=-u)
    assert calls == [1]


def test_k1_exact():
    half = log_cone_probability(np.array([[1.0], [1.0]]), 0, n_particles=16, n_runs=2)
    assert half.converged and half.log_p == pytest.approx(-math.log(2), abs=1e-12)
    assert half.log_stderr == 0.0
    empty = log_cone_probability(np.array([[1.0], [-1.0]]), 0, n_particles=16, n_runs=2)
    assert empty.log_p == -math.inf and empty.diagnostics["empty_interior"]


def test_duplicated_rows_and_fewer_rows_than_dimensions():
    dup = log_cone_probability(np.repeat(orthant(8)[0], 5, axis=0), 0, n_particles=400, n_runs=4)
    check_estimate(dup, -8 * math.log(2), max_se=0.2)
    # m < k: a wedge, not pointed; P = 2^-3 all the same
    wedge = log_cone_probability(orthant(10)[0][:3], 0, n_particles=400, n_runs=4)
    check_estimate(wedge, -3 * math.log(2), max_se=0.2)


def test_orthant_with_redundant_rows():
    rng = np.random.default_rng(1)
    A = with_redundant_rows(orthant(10)[0], 500, rng) @ random_rotation(10, rng)
    res = log_cone_probability(A, 2, n_particles=400, n_runs=4)
    check_estimate(res, -10 * math.log(2), max_se=0.2)


def test_rotated_direct_sum_non_simplicial():
    # 8-gon cone (non-simplicial, 8 facets in R^3) (+) equicorrelated(6, 1/2), rotated
    rng = np.random.default_rng(2)
    poly, log_p1 = polygon_cone(8, 0.3)
    poly = poly / np.linalg.norm(poly, axis=1)[:, None]
    A = direct_sum(poly, equicorrelated(6, 0.5)[0]) @ random_rotation(9, rng)
    truth = log_p1 - math.log(7)
    res = log_cone_probability(A, 4, n_particles=400, n_runs=4)
    check_estimate(res, truth, max_se=0.2)


@pytest.mark.slow
def test_orthant50_unbiased_self_covariance_regression():
    """Adaptive moves that use the moved particles' own covariance give +4 nats here."""
    truth = -50 * math.log(2)
    res = log_cone_probability(orthant(50)[0], 7, n_particles=300, n_runs=6, max_moves=30)
    assert res.converged
    assert abs(res.log_p - truth) < 3.0 * res.log_stderr + 0.03, (
        res.log_p - truth,
        res.log_stderr,
    )
    assert res.log_stderr < 0.2


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, cone, truth",
    [
        ("equicorr_half_100", equicorrelated(100, 0.5), -math.log(101)),
        ("equicorr_0.1_50", equicorrelated(50, 0.1), equicorrelated_log_p(50, 0.1)),
        ("weyl_A20", weyl_a(20), -math.lgamma(22)),
    ],
)
def test_large_closed_forms(name, cone, truth):
    A, log_p = cone
    assert log_p == pytest.approx(truth, abs=1e-12)
    res = log_cone_probability(A, 13, n_particles=500, n_runs=4)
    check_estimate(res, truth, max_se=0.3)


@pytest.mark.slow
def test_radial_moves_are_needed():
    """Guard for the scale moves: without them the estimate lags far below the truth."""
    truth = -50 * math.log(2)
    kw = dict(n_particles=300, n_runs=4, n_moves=3, max_moves=3)
    off = log_cone_probability(orthant(50)[0], 7, radial=False, **kw)
    on = log_cone_probability(orthant(50)[0], 7, **kw)
    assert off.log_p - truth < -0.7
    assert abs(on.log_p - truth) < abs(off.log_p - truth) / 2


# ------------------------------------------------------------------------ failure modes


def test_empty_cone_reported():
    rng = np.random.default_rng(3)
    A = orthant(5)[0]
    A = np.vstack([A, -A[2]]) @ random_rotation(5, rng)
    res = log_cone_probability(A, 0, n_particles=100, n_runs=2)
    assert res.log_p == -math.inf
    assert res.diagnostics["empty_interior"] is True
    assert "no interior" in res.diagnostics["warning"]
    assert np.all(res.run_log_p == -math.inf)


def test_level_cap_reports_not_converged():
    res = log_cone_probability(weyl_a(30)[0], 0, n_particles=100, n_runs=2, max_levels=2)
    assert res.converged is False
    assert "partial" in res.diagnostics["warning"]
    assert np.all(res.n_levels <= 2)
    assert all("level cap" in r["stop"] for r in res.diagnostics["runs"])


@pytest.mark.slow
def test_thin_weyl_a50_and_adaptive_sweeps():
    """Weyl A_50 (P = 1/51! = e^-152): plain subset simulation never terminates here.

    Too few sweeps per step leave the particles behind the target. With the schedule fixed
    by the pilot each run stays unbiased in P, but its P becomes heavy-tailed (most runs
    low, a rare one high), so the log of the mean of a few runs comes out low and noisy.
    The adaptive number of sweeps (until the log-weight statistic decorrelates) removes
    that."""
    truth = -math.lgamma(52)
    lags = [
        log_cone_probability(weyl_a(50)[0], s, n_particles=300, n_runs=4, n_moves=2, max_moves=2)
        for s in (3, 4, 5, 6)
    ]
    ok = log_cone_probability(weyl_a(50)[0], 3, n_particles=300, n_runs=4)
    assert np.mean([lag.log_p - truth for lag in lags]) < -0.5
    assert np.mean([lag.log_stderr for lag in lags]) > 2 * ok.log_stderr
    assert ok.converged
    assert abs(ok.log_p - truth) <= 4.0 * ok.log_stderr + 0.1, (ok.log_p - truth, ok.log_stderr)
    sweeps = [s for r in ok.diagnostics["runs"] for s in r["sweeps_per_step"]]
    assert min(sweeps) >= 5 and max(sweeps) <= 100 and max(sweeps) > 5


@pytest.mark.parametrize(
    "A, rng_kw, match",
    [
        (np.ones(3), {}, "2-D"),
        (np.zeros((0, 3)), {}, "m >= 1"),
        (np.array([[1.0, np.nan]]), {}, "non-finite"),
        (np.array([[1.0, 1.0]]), {}, "unit norm"),
        (np.eye(3), {"n_runs": 1}, "n_runs"),
        (np.eye(3), {"n_particles": 3}, "n_particles"),
        (np.eye(3), {"max_levels": 0}, "max_levels"),
        (np.eye(3), {"ess_target": 1.5}, "ess_target"),
        (np.eye(3), {"max_moves": 0}, "max_moves"),
        (np.eye(3), {"decorrelation": 1.0}, "decorrelation"),
        (np.eye(3), {"pilot_fraction": 0.0}, "pilot_fraction"),
        (np.eye(3), {"start_factor": 0}, "start_factor"),
        (np.eye(3), {"start_factor": 2.5}, "start_factor"),
        (np.eye(3), {"analytic_arc": "no"}, "analytic_arc"),
    ],
)
def test_bad_input_refused(A, rng_kw, match):
    with pytest.raises(ValueError, match=match):
        log_cone_probability(A, 0, **rng_kw)


# ------------------------------------------------- kernel against a NumPy reference


def _ref_radial(k, qq, gg, lo, hi, rs):
    def logp(r):
        if r <= lo or r >= hi or r <= 0.0:
            return -np.inf
        return (k - 1) * math.log(r) - 0.5 * qq * r * r + gg * r

    if not (lo < 1.0 < hi) or qq <= 0.0:
        return 1.0
    w = 1.0 / math.sqrt(qq)
    logy = logp(1.0) + math.log(rs.random_sample())
    left = 1.0 - w * rs.random_sample()
    right = left + w
    j = int(20 * rs.random_sample())
    kk = 19 - j
    while j > 0 and logp(left) > logy:
        left -= w
        j -= 1
    while kk > 0 and logp(right) > logy:
        right += w
        kk -= 1
    for _ in range(200):
        r = left + (right - left) * rs.random_sample()
        if logp(r) >= logy:
            return r
        if r < 1.0:
            left = r
        else:
            right = r
    return 1.0


def _ref_sweep(w, X, NU, beta, cq, seed, shrink_rows=False):
    """NumPy reference of rare_event_kernels.ess_sweep, written from the maths in z-coordinates
    (shrink_rows: moves & 8, the constraints by shrinkage on the whole ellipse)."""
    rs = np.random.RandomState(seed)  # numba's np.random is the same Mersenne Twister
    X = X.copy()
    A_l, b0, H, g, mt = w.B, w.b0, w.H, w.gvec, w.mt
    k = X.shape[1]
    for i in range(X.shape[0]):
        x, nu = X[i], NU[i]
        a, b = A_l @ x, A_l @ nu
        r = np.hypot(a, b)
        bind = ~((b0 >= 0) & (r <= b0)) & (r > 0)
        q = -b0[bind] / r[bind]
        ph = np.arctan2(b[bind], a[bind])
        al = np.arccos(np.clip(q, -1, 1))
        s0 = np.mod(ph + al, 2 * math.pi)
        e0 = s0 + 2 * math.pi - 2 * al
        keep = (q > -1) & (q < 1) & (e0 <= 2 * math.pi)
        if keep.any() and not shrink_rows:
            lo, hi = np.max(e0[keep] - 2 * math.pi), np.min(s0[keep])
        else:
            lo = -2 * math.pi * rs.random_sample()
            hi = lo + 2 * math.pi

        def ell(t, x=x, nu=nu):
            y = x * math.cos(t) + nu * math.sin(t)
            return -0.5 * beta * (y @ H @ y - y @ y) - beta * (g @ y)

        def inside(t, x=x, nu=nu, a=a):
            v = b0 + A_l @ (x * math.cos(t) + nu * math.sin(t))
            return not shrink_rows or bool(np.all(v >= np.minimum(0.0, b0 + a)))

        logy = ell(0.0) + math.log(rs.random_sample())
        t = 0.0
        for _ in range(200):
            t = lo + (hi - lo) * rs.random_sample()
            if ell(t) >= logy and inside(t):
                break
            lo, hi = (t, hi) if t < 0 else (lo, t)
        x = x * math.cos(t) + nu * math.sin(t)
        ax = A_l @ x
        neg, pos = ax < 0, (ax > 0) & (b0 < 0)
        rho_hi = np.min(b0[neg] / -ax[neg]) if neg.any() else np.inf
        rho_lo = np.max(-b0[pos] / ax[pos]) if pos.any() else 0.0
        rho_x = _ref_radial(k, beta * x @ H @ x + cq * x @ x, -beta * g @ x, rho_lo, rho_hi, rs)
        x = rho_x * x
        z = w.mu + w.L @ x  # z -> rho z about the apex
        sig_inv = np.linalg.inv(w.L @ w.L.T)
        qq = beta * z @ z + cq * z @ sig_inv @ z
        gg = cq * z @ sig_inv @ w.mu
        rho_z = _ref_radial(k, qq, gg, 0.0, np.inf, rs)
        X[i] = np.linalg.solve(w.L, rho_z * z - w.mu)
    assert np.allclose(w.L @ mt, w.mu)
    return X


@pytest.mark.parametrize("moves", [7, 15])
@pytest.mark.parametrize("beta, c", [(0.0, 0.5), (0.4, 0.5), (1.0, 1.0)])
def test_kernel_matches_numpy_reference(beta, c, moves):
    rng = np.random.default_rng(9)
    A = with_redundant_rows(weyl_a(5)[0], 10, rng)
    mu, sigma, _ = re_mod.ep_fit(A)
    w = re_mod.Whitened(A, mu, sigma)
    s = 1.0 / ((1.0 - beta) / c + beta)
    # feasible start points: the EP mean plus small whitened offsets
    X = 0.2 * rng.standard_normal((6, 5))
    X = X[np.all(X @ w.Bt + w.b0 > 0, axis=1)]
    NU = rng.standard_normal(X.shape) * math.sqrt(s)
    ref = _ref_sweep(w, X, NU, beta, (1.0 - beta) / c, 1234, shrink_rows=moves & 8)
    Xn = np.ascontiguousarray(X.copy())
    BX, HX = np.ascontiguousarray(Xn @ w.Bt), np.ascontiguousarray(Xn @ w.H)
    whitened_sweep(w, Xn, BX, HX, NU, beta, (1.0 - beta) / c, 1234, 200, moves)
    np.testing.assert_allclose(Xn, ref, atol=1e-9)
    np.testing.assert_allclose(BX, Xn @ w.Bt, atol=1e-9)
    np.testing.assert_allclose(HX, Xn @ w.H, atol=1e-9)
    assert not np.allclose(Xn, X)  # it moved


@pytest.mark.slow
@pytest.mark.parametrize("moves", [7, 15])
def test_kernel_leaves_half_normal_invariant(moves):
    """Exact draws of N(0, I) on the orthant stay exact under 20 sweeps (beta = 1)."""
    k, n = 4, 20000
    A = orthant(k)[0]
    mu, sigma, _ = re_mod.ep_fit(A)
    w = re_mod.Whitened(A, mu, sigma)
    rng = np.random.default_rng(4)
    Z = np.abs(rng.standard_normal((n, k)))
    X = np.ascontiguousarray(np.linalg.solve(w.L, (Z - mu).T).T)
    BX, HX = np.ascontiguousarray(X @ w.Bt), np.ascontiguousarray(X @ w.H)
    for sweep in range(20):
        NU = rng.standard_normal(X.shape)
        whitened_sweep(w, X, BX, HX, NU, 1.0, 0.0, sweep + 1, 200, moves)
    Z = X @ w.L.T + mu
    assert Z.min() >= -1e-12
    # moments of the half-normal: E z = sqrt(2/pi), E z^2 = 1, E z^4 = 3 (SEs from n k draws)
    nk = n * k
    assert abs(Z.mean() - math.sqrt(2 / math.pi)) < 4 * math.sqrt(1 - 2 / math.pi) / math.sqrt(nk)
    assert abs((Z**2).mean() - 1.0) < 4 * math.sqrt(2.0) / math.sqrt(nk)
    assert abs((Z**4).mean() - 3.0) < 4 * math.sqrt(96.0) / math.sqrt(nk)
    # the slowest coordinate, |z|^2 ~ chi^2_k
    assert abs((Z**2).sum(1).mean() - k) < 4 * math.sqrt(2 * k) / math.sqrt(n)


@pytest.mark.parametrize("bad", ["outside", "nan"])
def test_bad_gaussian_fit_still_gives_the_right_answer(monkeypatch, bad):
    """The EP fit only sets the cost: a start centred outside the cone (or a failed fit)
    is repaired and the estimate stays correct."""
    true_fit = re_mod.ep_fit

    def broken(A, **kw):
        mu, sigma, info = true_fit(A, **kw)
        if bad == "outside":
            return -mu, sigma, info
        return np.full_like(mu, np.nan), sigma, info

    monkeypatch.setattr(re_mod, "ep_fit", broken)
    res = log_cone_probability(equicorrelated(6, 0.5)[0], 8, n_particles=400, n_runs=4)
    check_estimate(res, -math.log(7), max_se=0.2)
    key = "ep_mean_shifted_by" if bad == "outside" else "ep_failed"
    assert key in res.diagnostics
