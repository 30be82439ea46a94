"""solid_angle at extreme scales (issue 17, item 9): scaling a row does not change a cone.

Before the fix, row norms overflowed above ~1e154 and underflowed near 1e-300 (the cone
was then taken as the whole sphere), and a row below 1e-12 of the largest was dropped as
zero. Each case is a closed form, exact to rounding.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from jamming.forcevolume import force_volume, log_sphere_area, prepare_cone, solid_angle
from jamming.testsystems import polygon_cone

OCTANT = 4 * math.pi / 8


def test_a_row_much_smaller_than_the_others_is_still_a_constraint():
    quadrant = np.eye(2)
    quadrant[1] *= 1e-13
    assert solid_angle(quadrant).value == pytest.approx(math.pi / 2, rel=1e-12)
    octant = np.eye(3)
    octant[2] *= 1e-200
    octant[0] *= 1e200
    res = solid_angle(octant)
    assert res.value == pytest.approx(OCTANT, rel=1e-12)
    assert res.diagnostics["n_zero_rows"] == 0 and res.diagnostics["pointed"]


@pytest.mark.parametrize("scale", [1e160, 1e300, 1.7e308, 1e-160, 1e-300, 5e-324])
def test_uniformly_scaled_rows_at_the_ends_of_the_float_range(scale):
    res = solid_angle(np.eye(3) * scale)
    assert res.value == pytest.approx(OCTANT, rel=1e-12)
    assert res.diagnostics["n_zero_rows"] == 0


def test_rows_scaled_at_random_over_600_decades_change_nothing():
    normals, log_p = polygon_cone(7, 0.4)
    truth = math.exp(log_sphere_area(3) + log_p)
    scales = 10.0 ** np.random.default_rng(3).uniform(-300, 300, size=len(normals))
    scaled = normals * scales[:, None]
    assert solid_angle(scaled).value == pytest.approx(truth, rel=1e-10)
    cone = prepare_cone(scaled)
    assert np.allclose(np.linalg.norm(cone.rows, axis=1), 1.0, atol=1e-15)
    unit = normals / np.linalg.norm(normals, axis=1)[:, None]
    assert np.allclose(np.sort(cone.rows, axis=0), np.sort(unit, axis=0), atol=1e-15)


@pytest.mark.parametrize("method", ["montecarlo", "rare_event"])
def test_sampling_methods_see_the_scaled_rows_as_unit_rows(method):
    rows = np.eye(5) * np.array([1e250, 1e-250, 1.0, 1e-13, 1e100])[:, None]
    opts = {"n_particles": 300, "n_runs": 2} if method == "rare_event" else {}
    res = solid_angle(rows, method=method, rng=1, reduce=False, **opts)
    truth = log_sphere_area(5) - 5 * math.log(2.0)
    assert abs(res.log_value - truth) < 4 * res.log_stderr + 1e-9


def test_non_finite_rows_are_refused_by_row():
    rows = np.eye(3)
    for bad in (np.inf, -np.inf, np.nan):
        rows[1, 2] = bad
        with pytest.raises(ValueError, match=r"NaN or infinite entries .*row 1"):
            solid_angle(rows)
    # one line, counting the bad rows
    with pytest.raises(
        ValueError, match=r"^C contains NaN or infinite entries \(2 rows, the first is row 0\)"
    ):
        solid_angle(np.vstack([[np.inf, 0.0, 0.0], np.eye(3), [np.nan, 1.0, 1.0]]))
    with pytest.raises(ValueError, match="zero_tol"):
        solid_angle(np.eye(3), zero_tol=-1.0)
    with pytest.raises(ValueError, match="zero_tol"):
        solid_angle(np.eye(3), zero_tol=math.nan)


def test_exactly_zero_rows_are_refused_or_dropped_on_request():
    rows = np.vstack([np.eye(3), np.zeros((2, 3))])
    with pytest.raises(ValueError, match=r"^row 3 of C is zero \(2 zero rows\)") as info:
        solid_angle(rows)
    assert "\n" not in str(info.value)
    # a denormal row is not zero: it is the constraint x_0 >= 0
    tiny = np.vstack([np.eye(3), [5e-324, 0.0, 0.0]])
    assert solid_angle(tiny).value == pytest.approx(OCTANT, rel=1e-12)
    # 0 . x >= 0 holds everywhere: dropping the row is exact, not an approximation
    res = solid_angle(rows, zero_tol=0.0)
    assert res.value == pytest.approx(OCTANT) and res.diagnostics["n_zero_rows"] == 2


@pytest.mark.parametrize("d", [2, 3, 4, 5, 6, 7])
@pytest.mark.parametrize("scale", [1e154, 1e300, 1e-300, 1e-13])
def test_scaled_orthant_is_one_over_two_to_the_d_of_the_sphere(d, scale):
    # one row scaled (the others of norm 1), then every row scaled: the orthant either way
    truth = log_sphere_area(d) - d * math.log(2.0)
    one = np.eye(d)
    one[d // 2] *= scale
    res = solid_angle(one, method="exact")
    assert res.log_value == pytest.approx(truth, abs=1e-10)
    assert res.diagnostics["n_zero_rows"] == 0 and res.diagnostics["k"] == d
    every = solid_angle(np.eye(d) * scale, method="exact")
    assert every.log_value == pytest.approx(truth, abs=1e-10)


@pytest.mark.parametrize("scale", [1e-13, 1e-300, 1e300])
def test_a_scaled_row_of_a_wedge_keeps_its_angle(scale):
    # the wedge between the normals (1, 0) and (cos a, sin a) has angle pi - a, in 2-D
    for a in (0.3, 1.0, math.pi / 2, 2.5):
        rows = np.array([[1.0, 0.0], [math.cos(a), math.sin(a)]])
        rows[1] *= scale
        assert solid_angle(rows).value == pytest.approx(math.pi - a, rel=1e-12)


def test_force_volume_drops_rounding_noise_rows_that_solid_angle_keeps():
    # An orthonormal basis has a scale: a contact at rounding level carries no force in
    # any state of self stress, and normalising its noise would add a random wall.
    rng = np.random.default_rng(5)
    F = np.linalg.qr(np.abs(rng.standard_normal((30, 3))) + 0.5)[0]
    if F[:, 0].sum() < 0:
        F = -F
    # a wall through an interior direction u always cuts the cone: noise orthogonal to u
    u = F.sum(axis=0) / np.linalg.norm(F.sum(axis=0))
    assert np.all(F @ u > 0)
    v = np.cross(u, [1.0, 0.0, 0.0])
    noise = 3e-17 * v[None, :] / np.linalg.norm(v)
    clean = force_volume(F, method="exact")
    with_noise = force_volume(np.vstack([F, noise]), method="exact")
    assert with_noise.diagnostics["n_zero_rows"] == 1
    assert with_noise.log_value == pytest.approx(clean.log_value, abs=1e-12)
    kept = solid_angle(np.vstack([F, noise]), method="exact")
    assert kept.diagnostics["n_zero_rows"] == 0
    assert kept.log_value < clean.log_value - 1e-3  # a real (if tiny) row cuts the cone


@pytest.mark.parametrize("seed,k", [(5, 13), (17, 11), (35, 13)])
def test_reduction_of_pinched_cones_does_not_fail_in_the_box_lps(seed, k):
    # With artificial bounds of 1e12 on the box LPs, HiGHS returned "unknown" on these
    # cones (and on about one real packing step in four at Delta Z ~ 10): failed steps.
    from jamming.forcevolume import reduce_cone
    from jamming.forcevolume.cone import _bounding_box
    from jamming.testsystems import force_cone

    cone = prepare_cone(force_cone(365, k, np.random.default_rng(seed), "exp"))
    red = reduce_cone(cone)
    assert red is not None and k <= red.rows.shape[0] < cone.rows.shape[0]
    lo, hi = _bounding_box(red.G)
    # the box of the kept rows is the box of all rows (the reduction keeps Pi)
    lo_all, hi_all = _bounding_box((cone.rows @ red.U) / (cone.rows @ red.u)[:, None])
    assert np.allclose(lo, lo_all, atol=1e-7) and np.allclose(hi, hi_all, atol=1e-7)
