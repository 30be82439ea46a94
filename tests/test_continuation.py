"""The continuation protocol: the isostatic network followed below Delta Z = 0 (same
contacts, P linear in phi), its linear response against finite differences, contact
changes detected and recorded, the same minimum as the secant protocol's minimiser,
and a low end that double-double positions cannot resolve refused."""

import numpy as np
import pytest

from jamming.packings import continuation, ladder
from jamming.packings.contacts import count_contacts, shrink_to_delta_z
from jamming.packings.continuation import linear_response
from jamming.packings.ladder import LadderSettings, run_ladder
from jamming.packings.minimize import MinimizeResult, minimize
from jamming.packings.newton import wrap_into_box
from jamming.packings.secant import Trial
from jamming.packings.series import events_table, load_series
from jamming.packings.settings import resolvable_pressure

SMALL = dict(P_start=1e-2, P_max=3e-2, P_min=1e-7, n_per_decade=5)


def quiet(_):
    pass


@pytest.fixture(scope="module")
def deep_run(tmp_path_factory):
    settings = LadderSettings.from_config(d=2, N=32, seed=0, **SMALL)
    out = tmp_path_factory.mktemp("deep") / "seed0.h5"
    run_ladder(settings, out, log=quiet)
    return settings, load_series(out)


def _stable_pairs(series, k):
    x, diameters, box = series.packing(k)
    kept, _, count = count_contacts(x, diameters, box)
    return {tuple(p) for p in kept.pairs}, count


def test_isostatic_continuation_keeps_the_network_and_p_linear_in_phi(deep_run):
    settings, series = deep_run
    k_iso = series.attrs["k_isostatic"]
    t = series.table
    below = t[t["k"] <= k_iso].sort_values("k")
    assert len(below) >= 10  # at least two decades below the first Delta Z = 0
    pairs, _ = _stable_pairs(series, k_iso)
    for k in below["k"]:
        same, count = _stable_pairs(series, int(k))
        assert same == pairs and count.delta_z == 0, k
    steps = below[below["k"] < k_iso]  # the step reaching Delta Z = 0 lost a contact
    assert (steps["contacts_opened"] + steps["contacts_closed"] == 0).all()
    assert series.events.empty
    # P = B (phi - phi_c) on a fixed network near jamming: over the two lowest decades a
    # straight line (the curvature is ~P relative), with the analytic slope of the
    # linear response constant along it
    low = below[below["P"] <= 100 * below["P"].min()]
    slope, intercept = np.polyfit(low["phi"], low["P"], 1)
    fit = slope * low["phi"] + intercept
    assert np.max(np.abs(fit - low["P"])) <= 1e-4 * low["P"].max()
    assert low["dP_dphi"].to_numpy() == pytest.approx(slope, rel=1e-3)
    chords = np.diff(low["P"].to_numpy()) / np.diff(low["phi"].to_numpy())
    assert chords == pytest.approx(slope, rel=1e-3)
    # every step converged on the isostatic branch by Newton alone, in few iterations
    assert (steps["fire_fallback"] == 0).all() and (steps["fire_iterations"] == 0).all()
    assert steps["newton_iterations"].median() <= 3
    assert (steps["residual"] <= settings.residual_tolerance).all()


def test_linear_response_matches_finite_differences(deep_run):
    """dx/dlambda and dP/dphi of the fixed network against two minimisations at
    lambda = 1 +- h (central difference)."""
    _, series = deep_run
    k = series.attrs["k_isostatic"] - 2
    step = series.step(k)
    x, lo, diameters, box = (
        step["positions"],
        step["positions_lo"],
        step["diameters"],
        step["box_length"],
    )
    skin = 0.05 * diameters.min()
    response = linear_response(x, lo, diameters, box, skin)
    assert response.P == pytest.approx(step["P"], rel=1e-12)
    assert response.is_minimum and response.factor.negative == 0
    h = 1e-6
    ends = []
    for sign in (+1, -1):
        scale = 1 + sign * h
        r = minimize(x, diameters * scale, box, positions_lo=lo)
        ends.append((r, scale))
    (rp, sp_), (rm, sm) = ends
    pinned = int(np.flatnonzero(response.state.stable)[0])

    def rel(r):  # positions relative to the pinned particle (Newton's frame)
        y, _ = wrap_into_box(r.positions - r.positions[pinned] + x[pinned], r.positions_lo, box)
        return y

    stable = response.state.stable
    fd = (rel(rp) - rel(rm)) / (2 * h)
    fd = (fd + box / (2 * h) / 2) % (box / (2 * h)) - box / (2 * h) / 2  # unwrap box jumps
    assert np.allclose(
        fd[stable],
        response.dx_dlambda[stable],
        rtol=1e-3,
        atol=1e-3 * np.abs(response.dx_dlambda).max(),
    )
    from jamming.packings.potential import mean_particle_volume, packing_fraction

    d = x.shape[1]
    P = [mean_particle_volume(diameters * s, d) * r.virial / (d * box**d) for r, s in ends]
    phi = [packing_fraction(diameters * s, box, d) for _, s in ends]
    assert response.dP_dphi == pytest.approx((P[0] - P[1]) / (phi[0] - phi[1]), rel=1e-5)


def test_continuation_and_the_old_minimiser_reach_the_same_packing(deep_run):
    """On a step without a rearrangement: the continuation's packing, and FIRE + Newton
    from the previous packing at the same diameters, agree to 1e-10."""
    settings, series = deep_run
    k = series.attrs["k_isostatic"] - 1
    previous = series.step(k)
    before = series.step(k + 1)
    step = ladder.next_step(settings, previous, before, k - 1)
    assert step["fire_fallback"] == 0 and step["fire_iterations"] == 0
    old = minimize(
        previous["positions"],
        step["diameters"],
        step["box_length"],
        positions_lo=previous["positions_lo"],
    )
    box = step["box_length"]
    _, stable, _ = count_contacts(step["positions"], step["diameters"], box)
    a = (step["positions"] + step["positions_lo"])[stable]  # rattlers are free to differ
    b = (old.positions + old.positions_lo)[stable]
    shift = a[0] - b[0]  # the same packing up to a translation
    diff = (a - b - shift + box / 2) % box - box / 2
    assert np.abs(diff).max() <= 1e-10
    secant = LadderSettings.from_config(d=2, N=32, seed=0, protocol="secant", **SMALL)
    other = ladder.next_step(secant, previous, before, k - 1)
    assert abs(other["P"] / step["P"] - 1) <= 2 * settings.P_tolerance
    assert other["n_contacts"] == step["n_contacts"] and other["delta_z"] == step["delta_z"]


def test_a_contact_that_opens_is_detected_and_recorded():
    """Two packings of one network, the second with one contact opened (the diameters
    shrunk until Delta Z drops by one): the ladder's step record counts it, and below
    the first isostatic step it is an event of the series."""
    settings = LadderSettings.from_config(d=2, N=32, seed=0, **SMALL)
    first = ladder.initial_step(settings)
    x, diameters, box = first["positions"], first["diameters"], first["box_length"]
    _, _, count = count_contacts(x, diameters, box)
    shrunk = shrink_to_delta_z(x, diameters, box, count.delta_z - 1)
    same_positions = MinimizeResult(x, first["positions_lo"], 0.0, 0.0, 0.0, 0, True, 0, 0, 0)
    found = {
        "trial": Trial(same_positions, shrunk, box, 2),
        "fire_iterations": 0,
        "newton_iterations": 0,
        "adjustments": 1,
        "dP_dphi": 1.0,
        "pair_evaluations": 0,
    }
    step = ladder._make_step(
        settings, -1, settings.pressure(-1), box, found, ladder._clock(), first
    )
    assert step["contacts_opened"] >= 1 and step["contacts_closed"] == 0
    events = events_table([first, step], k_isostatic=0)
    assert len(events) == 1 and events[0]["kind"] == b"network_change"
    assert events[0]["contacts_opened"] == step["contacts_opened"]
    assert len(events_table([first, step], k_isostatic=None)) == 0  # above: no event


def test_a_low_end_below_double_double_resolution_is_refused():
    floor = resolvable_pressure(3, 64, 1e-10)
    assert 1e-19 < floor < 1e-15
    with pytest.raises(ValueError, match=r"P_min=1e-20 is below what double-double"):
        LadderSettings.from_config(d=3, N=64, seed=0, P_min=1e-20, P_floor=1e-21)
    with pytest.raises(ValueError, match="P_floor=1e-20"):
        LadderSettings.from_config(d=3, N=64, seed=0, P_floor=1e-20)
    # a tighter residual tolerance raises the floor
    assert resolvable_pressure(3, 64, 1e-12) == pytest.approx(100 * floor)
    LadderSettings.from_config(d=3, N=64, seed=0, P_min=1e-14, P_floor=1e-15)


def test_a_rattler_the_prediction_pushes_into_others_is_put_just_out_of_contact():
    """The predictor moves a rattler out of the particles it was pushed into (to
    r = s (1 + clearance), the minimum-norm move; two rattlers in contact share it);
    rattlers not pushed and stable particles stay where they are."""
    from jamming.packings.continuation import _clear_rattlers
    from jamming.packings.precise import pair_geometry

    box = 10.0
    diameters = np.ones(5)
    # overlaps ~1e-6 as on the isostatic branch (the move is first order in them)
    hi = np.array([[5.0, 5.0], [6.0 - 2e-6, 5.0], [5.0, 6.0 - 1e-6], [2.0, 2.0], [8.0, 8.0]])
    lo = np.zeros_like(hi)
    rattler = np.array([True, False, False, True, False])  # 0 overlaps 1 and 2; 3 nothing
    clearance = 1e-8
    new_hi, new_lo = _clear_rattlers(hi, lo, diameters, box, rattler, 0.1, clearance)
    moved = (new_hi - hi) + (new_lo - lo)
    assert np.all(moved[~rattler] == 0) and np.all(moved[3] == 0)
    pairs = np.array([[0, 1], [0, 2]])
    overlap, _, _ = pair_geometry(new_hi, new_lo, diameters, box, pairs)
    assert overlap == pytest.approx([-clearance, -clearance], abs=1e-11)
    # the minimum-norm move out of two contacts along x and y
    assert moved[0] == pytest.approx([-(2e-6 + clearance), -(1e-6 + clearance)], abs=1e-11)
    # a single contact across the periodic boundary: moved along its normal only
    hi2 = np.array([[0.5, 2.0], [9.5 + 1e-6, 2.0], [5.0, 5.0]])
    r2 = np.array([True, False, False])
    new2, lo2 = _clear_rattlers(hi2, np.zeros_like(hi2), np.ones(3), box, r2, 0.1, 0.0)
    step = (new2 - hi2) + lo2
    assert step[0] == pytest.approx([1e-6, 0.0], abs=1e-12)
    # two rattlers in contact: each moves half of the gap, apart along their normal
    hi3 = np.array([[3.0, 3.0], [4.0 - 2e-6, 3.0], [7.0, 7.0]])
    r3 = np.array([True, True, False])
    new3, lo3 = _clear_rattlers(hi3, np.zeros_like(hi3), np.ones(3), box, r3, 0.1, 1e-8)
    step3 = (new3 - hi3) + lo3
    assert step3[0] == pytest.approx([-(1e-6 + 0.5e-8), 0.0], abs=1e-12)
    assert step3[1] == pytest.approx([1e-6 + 0.5e-8, 0.0], abs=1e-12)
    # nothing to clear: the packing comes back as it was
    same_hi, same_lo = _clear_rattlers(hi2, lo2 * 0, np.ones(3) * 0.5, box, r2, 0.1, 0.0)
    assert np.array_equal(same_hi, hi2) and np.all(same_lo == 0)


def test_after_a_fire_relaxation_the_next_trial_predicts_from_the_relaxed_packing(
    test_data, monkeypatch
):
    """d = 5, N = 144, seed 0, k = -3 -> -4 at 20 per decade (P = 7.1e-3): the step
    rearranges (its first prediction meets an indefinite network), FIRE relaxes it to a
    packing off the target, and the trials after that start from that packing's own
    linear response, as a step from it would: no second relaxation, the target reached.
    """
    data = np.load(test_data / "ladder_d5_N144_seed0_k-3.npz")
    previous = {key: data[key] for key in ("positions", "positions_lo", "diameters")}
    previous.update({key: float(data[key]) for key in ("box_length", "phi", "P", "dP_dphi")})
    before = {"phi": float(data["before_phi"]), "P": float(data["before_P"])}
    settings = LadderSettings.from_config(
        d=5, N=144, seed=0, P_start=1e-2, P_max=3.2e-1, P_min=1e-8, n_per_decade=20
    )
    responses, relaxations = [], []
    real_response, real_minimize = continuation.linear_response, continuation.minimize

    def recording_response(*args, **kwargs):
        responses.append(real_response(*args, **kwargs))
        return responses[-1]

    def recording_minimize(*args, **kwargs):
        relaxations.append(real_minimize(*args, **kwargs))
        return relaxations[-1]

    monkeypatch.setattr(continuation, "linear_response", recording_response)
    monkeypatch.setattr(continuation, "minimize", recording_minimize)
    step = ladder.next_step(settings, previous, before, -4)
    P_target = settings.pressure(-4)
    assert abs(step["P"] / P_target - 1) <= settings.P_tolerance
    assert step["residual"] <= settings.residual_tolerance
    assert step["fire_fallback"] == len(relaxations) == 1 and step["adjustments"] >= 2
    # responses: the previous packing's (recomputed), the relaxed packing's, the result's
    assert len(responses) == 3
    relaxed = relaxations[0]
    np.testing.assert_array_equal(responses[1].hi, relaxed.positions)
    assert abs(responses[1].P / P_target - 1) > settings.P_tolerance
    assert responses[1].is_minimum and responses[-1].is_minimum
