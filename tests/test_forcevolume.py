"""Force volume / solid angle (jamming.forcevolume): closed forms, invariances, real packings,
the failure modes of each method, and the series file."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest
from scipy.spatial import ConvexHull, QhullError
from scipy.stats import ortho_group

from jamming import forcevolume as fv
from jamming.forcevolume import (
    ExactRefused,
    InsufficientHits,
    SeriesSettings,
    SolidAngleResult,
    force_volume,
    forcevolume_series,
    grundmann_moeller_rule,
    load_forcevolume,
    log_sphere_area,
    solid_angle,
    van_oosterom_strackee,
)
from jamming.io.store import partial_dir
from jamming.testsystems import direct_sum, equicorrelated, polygon_cone, weyl_a_sum_zero

# ------------------------------------------------------------------------- helpers


def polygon(n: int, half_angle: float):
    """The polygon cone of jamming.testsystems with its solid angle: (normals, Omega)."""
    normals, log_p = polygon_cone(n, half_angle)
    return normals, 4 * math.pi * math.exp(log_p)


# ------------------------------------------------------------------ closed forms


def test_sphere_area():
    assert math.exp(log_sphere_area(1)) == pytest.approx(2.0)
    assert math.exp(log_sphere_area(2)) == pytest.approx(2 * math.pi)
    assert math.exp(log_sphere_area(3)) == pytest.approx(4 * math.pi)
    assert math.exp(log_sphere_area(5)) == pytest.approx(8 * math.pi**2 / 3)


def test_delta_z_zero_gives_one():
    f = np.abs(np.random.default_rng(0).standard_normal((40, 1)))
    f /= np.linalg.norm(f)
    for sign in (1, -1):  # the basis vector's sign is arbitrary
        res = force_volume(sign * f)
        assert res.value == 1.0 and res.log_value == pytest.approx(0.0, abs=1e-15)
    mixed = f.copy()
    mixed[3] *= -1
    res = force_volume(mixed)
    assert res.value == 0.0 and res.log_value == -np.inf and res.diagnostics["empty_interior"]


def test_delta_z_one_gives_the_arc_angle():
    rng = np.random.default_rng(1)
    for _ in range(5):
        phi = rng.uniform(-0.6, 0.9, size=30)
        rows = np.c_[np.cos(phi), np.sin(phi)] * rng.uniform(0.1, 2.0, size=(30, 1))
        angle = math.pi - (phi.max() - phi.min())
        Q = ortho_group.rvs(2, random_state=rng)
        res = solid_angle(rows @ Q)
        assert res.method == "exact" and res.diagnostics["route"] == "arc"
        assert res.value == pytest.approx(angle, rel=1e-12)
        assert res.diagnostics["n_irredundant"] == 2


@pytest.mark.parametrize("k", [3, 4, 8, 40])
def test_positive_orthant_with_redundant_rows_and_rotation(k):
    rng = np.random.default_rng(k)
    n_extra = 300 if k < 20 else 80  # the reduction is one LP per row: keep k = 40 quick
    extra = rng.random((n_extra, k)) * (rng.random((n_extra, k)) < 0.4)
    rows = np.vstack([np.eye(k), extra[extra.sum(axis=1) > 0]])  # nonnegative combinations
    Q = ortho_group.rvs(k, random_state=rng)
    res = solid_angle(rows @ Q, rng=0)
    truth = log_sphere_area(k) - k * math.log(2)
    assert res.diagnostics["n_irredundant"] == k and res.diagnostics["simplicial"]
    assert res.log_value == pytest.approx(truth, abs=1e-9)
    assert res.converged


@pytest.mark.parametrize("k", [3, 6, 30])
def test_pairwise_correlation_one_half(k):
    # Rows with Gram matrix (I + 11^T)/2: P = 1/(k+1).
    rows, log_p = equicorrelated(k, 0.5)
    rows = rows @ ortho_group.rvs(k, random_state=k)
    res = solid_angle(rows, rng=1)
    truth = log_sphere_area(k) + log_p
    assert log_p == -math.log(k + 1)
    if k == 3:
        assert res.log_value == pytest.approx(truth, abs=1e-12)
    else:
        assert abs(res.log_value - truth) < 4 * res.log_stderr + 1e-12
        assert res.log_stderr < 0.02


def test_polygon_cone_redundant_permuted_scaled_rows():
    normals, omega = polygon(12, 0.3)
    rng = np.random.default_rng(2)
    res = solid_angle(normals)
    assert res.log_value == pytest.approx(math.log(omega), abs=1e-12)
    # Nonnegative combinations of rows, duplicates, positive scalings, a permutation.
    combos = rng.random((50, 12)) * (rng.random((50, 12)) < 0.3)
    combos = combos[combos.sum(axis=1) > 0]
    more = np.vstack([normals, combos @ normals, normals[:4], 7.5 * normals[5:8]])
    more = more[rng.permutation(more.shape[0])] @ ortho_group.rvs(3, random_state=3)
    res2 = solid_angle(more)
    assert res2.log_value == pytest.approx(math.log(omega), abs=1e-12)
    assert res2.diagnostics["n_irredundant"] == 12


@pytest.mark.parametrize("k_extra", [1, 3])
def test_non_simplicial_triangulation_against_product_cone(k_extra):
    normals, omega = polygon(12, 0.3)
    k = 3 + k_extra
    rows = direct_sum(normals, np.eye(k_extra)) @ ortho_group.rvs(k, random_state=k)
    res = solid_angle(rows, method="exact", rng=4)
    truth = math.log(omega / (4 * math.pi)) - k_extra * math.log(2) + log_sphere_area(k)
    assert res.diagnostics["route"] == "triangulation_gm"
    assert res.diagnostics["n_rays"] == 12 + k_extra  # rays of a product: those of the factors
    # Wide cone: large pieces, bisected until cubature degrees 7 and 5 agree.
    assert res.diagnostics["n_refinements"] > 0
    assert abs(res.log_value - truth) < 4 * res.log_stderr + 1e-9
    assert res.log_stderr < 1e-3
    if k_extra == 1:  # the stated error is conservative: the true one is far smaller
        assert abs(res.log_value - truth) < 0.1 * res.log_stderr
        tight = solid_angle(rows, method="exact", piece_rtol=1e-7)
        assert abs(tight.log_value - truth) < 1e-8


def narrow_cone(k: int, n_rays: int, width: float, seed: int) -> np.ndarray:
    """Facet normals of the cone spanned by n_rays random rays within ~width of e_0."""
    rng = np.random.default_rng(seed)
    y = rng.standard_normal((n_rays, k - 1)) * width
    hull = ConvexHull(y)
    normals, offsets = hull.equations[:, :-1], hull.equations[:, -1]
    return np.c_[-offsets, -normals]  # n . y + off <= 0 on the section x_0 = 1


def test_narrow_non_simplicial_cone_cubature_agrees_with_botev_pieces():
    # Narrow cone (like real packings): degree 7 and 5 agree on every piece at once;
    # forcing Botev on every piece is an independent check of the cubature.
    rows = narrow_cone(5, 25, 0.05, seed=5) @ ortho_group.rvs(5, random_state=5)
    gm = solid_angle(rows, method="exact")
    assert gm.diagnostics["route"] == "triangulation_gm" and gm.diagnostics["n_pieces_botev"] == 0
    assert gm.log_stderr < 1e-6 and gm.diagnostics["n_refinements"] == 0
    botev = solid_angle(rows, method="exact", rng=1, force_botev_pieces=True, orthant_samples=4000)
    assert (
        botev.diagnostics["n_pieces_botev"]
        == botev.diagnostics["n_simplices"] - botev.diagnostics["n_pieces_flat"]
    )
    assert abs(botev.log_value - gm.log_value) < 4 * botev.log_stderr
    assert gm.log_value < -8  # a genuinely small solid angle


def test_underflow_is_in_log_space():
    # Weyl chamber A_150 as a cone: P = 1/151! ~ e^-601, V underflows nowhere near log V.
    m = 150
    rows, log_p = weyl_a_sum_zero(m)  # in the sum-zero plane
    res = solid_angle(rows, rng=0, orthant_samples=4000)
    truth = log_sphere_area(m) + log_p
    assert log_p == -math.lgamma(m + 2)
    assert res.diagnostics["simplicial"]
    assert abs(res.log_value - truth) < 4 * res.log_stderr
    assert res.log_value < -500


def test_not_pointed_cone_is_reported_and_right():
    with pytest.warns(UserWarning, match="not pointed"):
        res = solid_angle([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # a wedge x, y >= 0 times the z line
    assert res.diagnostics["pointed"] is False and res.diagnostics["lineality_dim"] == 1
    assert res.value == pytest.approx(4 * math.pi / 4)
    with pytest.warns(UserWarning, match="not pointed"):
        half = solid_angle([[0.0, 0.0, 2.0]])
    assert half.value == pytest.approx(2 * math.pi)


def test_empty_and_trivial_cones():
    rows = np.vstack([np.eye(4), -np.eye(4)[0]])  # x_0 >= 0 and x_0 <= 0: no interior
    for method in ("auto", "exact", "montecarlo", "rare_event"):
        res = solid_angle(rows, method=method)
        assert res.value == 0.0 and res.log_value == -np.inf
        assert res.diagnostics["empty_interior"] is True
    # zero rows are refused by default; zero_tol=0 drops them: no constraint at all
    with pytest.raises(ValueError, match="row 0 of C is zero"):
        solid_angle(np.zeros((3, 5)))
    whole = solid_angle(np.zeros((3, 5)), zero_tol=0.0)
    assert whole.value == pytest.approx(math.exp(log_sphere_area(5)))
    assert whole.diagnostics["n_zero_rows"] == 3
    with_zero = solid_angle(np.vstack([np.eye(3), np.zeros((2, 3))]), zero_tol=0.0)
    assert (
        with_zero.value == pytest.approx(4 * math.pi / 8)
        and with_zero.diagnostics["n_zero_rows"] == 2
    )


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="method"):
        solid_angle(np.eye(2), method="qhull")
    with pytest.raises(ValueError, match="NaN"):
        solid_angle([[1.0, np.nan]])
    with pytest.raises(ValueError, match="shape"):
        solid_angle(np.ones(3))
    with pytest.raises(ValueError, match="unknown options"):
        solid_angle(np.eye(2), method="exact", n_particles=10)
    with pytest.raises(ValueError, match="full column rank"):
        force_volume(np.ones((5, 2)))


# ------------------------------------------------------------------ components


def test_grundmann_moeller_is_exact_for_polynomials():
    # Mean of x^a over the standard n-simplex = n! a! / (n + |a|)!  (Dirichlet moments).
    rng = np.random.default_rng(6)
    for dim in (2, 4, 7):
        bary, w = grundmann_moeller_rule(dim, 3)
        x = bary[:, :dim]
        for _ in range(10):
            a = rng.multinomial(rng.integers(0, 8), np.ones(dim) / dim)
            got = float(np.sum(w * np.prod(x**a, axis=1)))
            ref = (
                math.factorial(dim)
                * np.prod([math.factorial(int(v)) for v in a])
                / math.factorial(dim + int(a.sum()))
            )
            assert got == pytest.approx(ref, rel=1e-10)


def girard_area(r):
    """Spherical excess (sum of the angles - pi) of the triangle with unit vertices r[0..2]."""
    total = 0.0
    for i in range(3):
        p, q, w = r[i], r[(i + 1) % 3], r[(i + 2) % 3]
        tq, tw = q - (p @ q) * p, w - (p @ w) * p
        total += math.acos(tq @ tw / (np.linalg.norm(tq) * np.linalg.norm(tw)))
    return total - math.pi


def test_van_oosterom_strackee_octant_and_big_triangles():
    e = np.eye(3)
    assert van_oosterom_strackee(e[0], e[1], e[2])[0] == pytest.approx(math.pi / 2)
    # Three points just below the equator span more than pi: plain atan would be wrong.
    t = np.deg2rad([0, 120, 240])
    pts = np.c_[np.cos(t), np.sin(t), np.full(3, -0.2)]
    pts /= np.linalg.norm(pts, axis=1)[:, None]
    omega = van_oosterom_strackee(pts[0], pts[1], pts[2])[0]
    assert math.pi < omega < 2 * math.pi
    assert omega == pytest.approx(girard_area(pts), rel=1e-12)


def test_reduction_matches_qhull_facets():
    rng = np.random.default_rng(7)
    for k in (4, 5, 6):
        # A random pointed cone: rows near a common direction.
        rows = rng.standard_normal((400, k)) * 0.3 + np.r_[1.0, np.zeros(k - 1)]
        cone = fv.prepare_cone(rows)
        red = fv.reduce_cone(cone)
        G, _ = fv.slice_coordinates(cone.rows, red.u)
        facets = set(ConvexHull(-G).vertices.tolist())  # vertices of the polar = facets of Pi
        kept = {int(np.flatnonzero(np.all(cone.rows == r, axis=1))[0]) for r in red.rows}
        assert kept == facets


# ------------------------------------------------------------------ Monte Carlo


def test_montecarlo_agrees_with_exact_and_reports_no_hits():
    rng = np.random.default_rng(8)
    rows = np.abs(rng.standard_normal((30, 3))) + 0.3  # a wide cone around (1,1,1)
    ex = solid_angle(rows)
    mc = solid_angle(rows, method="montecarlo", rng=1, n_samples=400_000)
    assert abs(mc.log_value - ex.log_value) < 4 * mc.log_stderr
    assert mc.diagnostics["hits"] > 1000
    narrow, _ = polygon(8, 0.01)  # P ~ 2e-5
    with pytest.raises(InsufficientHits, match="only .* samples fell in the cone") as info:
        solid_angle(narrow, method="montecarlo", rng=0, n_samples=20_000)
    assert info.value.hits < 20 and info.value.log_upper_bound > math.log(2e-5)


# -------------------------------------------------------------- exact refusals


def test_exact_refuses_large_dimension_and_auto_falls_back():
    normals, omega = polygon(12, 0.3)
    rows = direct_sum(normals, np.eye(9)) @ ortho_group.rvs(
        12, random_state=9
    )  # k = 12, not simplicial
    with pytest.raises(ExactRefused, match="max_dim"):
        solid_angle(rows, method="exact")
    res = solid_angle(rows, method="auto", rng=0, auto_exact_max_dim=12, n_particles=500, n_runs=4)
    assert "max_dim" in res.diagnostics["exact_refused"]
    assert res.method == "rare_event"
    truth = math.log(omega / (4 * math.pi)) - 9 * math.log(2) + log_sphere_area(12)
    assert abs(res.log_value - truth) < 5 * res.log_stderr + 0.05


def test_exact_refuses_size_and_time_budgets():
    normals, _ = polygon(12, 0.3)
    rows = direct_sum(normals, direct_sum(normals, np.eye(1)))  # k = 7, 144+ pieces
    with pytest.raises(ExactRefused, match="max_simplices"):
        solid_angle(rows, method="exact", max_simplices=10)
    with pytest.raises(ExactRefused, match="max_rays"):
        solid_angle(rows, method="exact", max_rays=10)
    with pytest.raises(ExactRefused, match="max_ray_bound"):
        solid_angle(rows, method="exact", max_ray_bound=10)
    with pytest.raises(ExactRefused, match="time budget"):
        solid_angle(rows, method="exact", time_budget=1e-9)
    wide = direct_sum(normals, np.eye(1))  # large pieces: the cubature must bisect
    with pytest.raises(ExactRefused, match="cubature did not reach"):
        solid_angle(wide, method="exact", max_cubature_pieces=30)


def test_exact_refuses_a_qhull_that_outlives_its_time_budget(sss_basis):
    F, dz, _ = sss_basis("3d_bi_N128_Lp-4.0.nc", 4)  # Delta Z = 8: ~3500 rays, a hull for minutes
    with pytest.raises(ExactRefused, match="did not finish the triangulation"):
        force_volume(F, method="exact", time_budget=3.0)


def test_qhull_errors_are_caught(monkeypatch):
    def broken(*args, **kwargs):
        raise QhullError("QH6271 qhull topology error (wide merge)")

    normals, _ = polygon(12, 0.3)
    rows = direct_sum(normals, np.eye(1))
    monkeypatch.setattr(fv.exact, "ConvexHull", broken)  # the extreme rays
    monkeypatch.setattr(fv.cubature, "ConvexHull", broken)  # the triangulation
    with pytest.raises(ExactRefused, match="Qhull failed"):
        solid_angle(rows, method="exact")


# -------------------------------------------------------------- real packings


def test_force_volume_of_real_packings_is_basis_independent(sss_basis):
    F, dz, forces = sss_basis("3d_bi_N128_Lp-4.0.nc", 0)  # Delta Z = 4
    assert dz == 4
    # The physical forces lie in the cone (they are a positive state of self stress).
    lam = F.T @ forces
    assert np.all(F @ lam > 0)
    a = force_volume(F, rng=0)
    b = force_volume(F @ ortho_group.rvs(dz + 1, random_state=1), rng=0)
    assert a.method == b.method == "exact"
    assert a.diagnostics["route"] == "triangulation_gm"
    assert b.log_value == pytest.approx(a.log_value, abs=1e-7)
    assert a.log_stderr < 1e-6
    # A non-orthogonal basis of the same space: orthonormalised, with a warning.
    M = np.triu(np.ones((dz + 1, dz + 1))) + np.eye(dz + 1)
    with pytest.warns(UserWarning, match="not orthonormal"):
        c = force_volume(F @ M, rng=0)
    assert c.log_value == pytest.approx(a.log_value, abs=1e-7)


def test_real_packing_delta_z_one_and_two(sss_basis):
    F1, dz1, _ = sss_basis("2d_polyuniform_N64_Lp-4.0.nc", 7)
    F2, dz2, _ = sss_basis("2d_polyuniform_N64_Lp-4.0.nc", 8)
    assert (dz1, dz2) == (1, 2)
    arc = force_volume(F1)
    assert arc.diagnostics["route"] == "arc" and 0 < arc.value < math.pi
    tri = force_volume(F2)
    assert tri.diagnostics["route"] == "van_oosterom_strackee"
    mc = force_volume(F2, method="montecarlo", rng=2, n_samples=1_000_000)
    assert abs(mc.log_value - tri.log_value) < 4 * mc.log_stderr


@pytest.mark.slow
@pytest.mark.parametrize(
    "name,i",
    [("2d_polyuniform_N64_Lp-4.0.nc", 8), ("3d_bi_N128_Lp-4.0.nc", 0), ("3d_bi_N128_Lp-4.0.nc", 9)],
)
def test_exact_and_rare_event_agree_on_real_packings(sss_basis, name, i):
    F, dz, _ = sss_basis(name, i)
    ex = force_volume(F, method="exact")
    re = force_volume(F, method="rare_event", rng=11, n_particles=2000, n_runs=4)
    assert re.converged
    sigma = math.hypot(ex.log_stderr, re.log_stderr)
    assert abs(re.log_value - ex.log_value) < 4 * sigma, (ex.log_value, re.log_value, sigma)


# -------------------------------------------------------------------- series


def _steps():
    rng = np.random.default_rng(12)
    f0 = np.abs(rng.standard_normal((20, 1)))
    f0 /= np.linalg.norm(f0)
    phi = np.linspace(-0.3, 0.5, 20)
    f1 = np.linalg.qr(np.c_[np.cos(phi), np.sin(phi)])[0]
    normals, _ = polygon(9, 0.2)
    f2 = np.linalg.qr(normals)[0]
    return [
        (0, 1e-2, 2, "", lambda: f2),
        (-1, 5e-3, 1, "", lambda: f1),
        (-2, 2e-3, 0, "", lambda: f0),
        (-3, 1e-3, 0, "counting failed", lambda: None),
        (1, 3e-2, 50, "", lambda: pytest.fail("a step above max_delta_z must not be read")),
    ]


ATTRS = {"d": 2, "N": 20, "seed": 3}


def test_series_csv_rows_and_columns(tmp_path):
    out = tmp_path / "fv.csv"
    settings = SeriesSettings.from_config(max_delta_z=10, n_runs=2, n_particles=200, seed=3)
    written = forcevolume_series(_steps(), out, {"config_hash": "x"}, settings, ATTRS)
    series = load_forcevolume(out)
    frame, record = series.table, series.attrs["provenance"]
    assert list(frame.columns) == fv.COLUMNS
    assert frame["k"].tolist() == [-3, -2, -1, 0]  # sorted by P; Delta Z = 50 skipped
    assert frame.loc[frame.k == -2, "V_f"].item() == 1.0
    assert frame.loc[frame.k == -1, "method"].item() == "exact"
    missing = frame.loc[frame.k == -3]
    assert np.isnan(missing["log_V_f"].item()) and "counting failed" in missing["note"].item()
    assert not missing["converged"].item()
    assert record["config_hash"] == "x"
    assert not partial_dir(out).exists()
    # what the file is about comes from its header lines, not its path
    assert series.path == out
    assert {key: series.attrs[key] for key in ("d", "N", "seed")} == ATTRS
    assert series.attrs["settings"] == fv.series.asdict(settings)
    assert written.attrs == series.attrs and written.table.equals(frame)


def test_reader_refuses_old_and_incomplete_files(tmp_path):
    from jamming.io import FileFormatError, read_csv, write_csv

    out = tmp_path / "fv.csv"
    settings = SeriesSettings.from_config(max_delta_z=10, n_runs=2, n_particles=200, seed=3)
    forcevolume_series(_steps(), out, {}, settings, ATTRS)
    frame, header = read_csv(out, fv.KIND)
    old = tmp_path / "old.csv"  # the columns before the one uncertainty name
    write_csv(
        old,
        frame.rename(columns={"V_f_err": "stderr", "log_V_f_err": "log_stderr"}),
        fv.KIND,
        header,
    )
    with pytest.raises(FileFormatError, match=r"without columns \['V_f_err', 'log_V_f_err'\]"):
        load_forcevolume(old)
    headless = tmp_path / "headless.csv"
    write_csv(headless, frame, fv.KIND, {key: v for key, v in header.items() if key != "N"})
    with pytest.raises(FileFormatError, match=r"header lines \['N'\]"):
        load_forcevolume(headless)


def test_series_resumes_from_the_step_store(tmp_path):
    from jamming.io import SettingsMismatch, StepStore

    out = tmp_path / "fv.csv"
    settings = SeriesSettings.from_config(max_delta_z=10)
    fake = {c: 0 for c in fv.COLUMNS} | {
        "k": 0,
        "P": 1e-2,
        "delta_z": 2,
        "log_V_f": -123.0,
        "method": "exact",
        "note": "",
    }
    with StepStore(out, fv.KIND, fv.series.asdict(settings), {}) as store:
        store.save(0, fake)
    frame = forcevolume_series(_steps(), out, {}, settings, {**ATTRS, "seed": 0}).table
    assert frame.loc[frame.k == 0, "log_V_f"].item() == -123.0  # reused, not recomputed
    # Other settings: refused with the keys that differ; --no-resume starts afresh.
    with StepStore(out, fv.KIND, fv.series.asdict(settings), {}) as store:
        store.save(0, fake)
    other = SeriesSettings.from_config(max_delta_z=9)
    with pytest.raises(SettingsMismatch, match="max_delta_z: saved 10, now 9"):
        forcevolume_series(_steps(), out, {}, other, {**ATTRS, "seed": 0})
    frame = forcevolume_series(_steps(), out, {}, other, {**ATTRS, "seed": 0}, resume=False).table
    assert frame.loc[frame.k == 0, "log_V_f"].item() != -123.0


def test_interrupted_series_equals_uninterrupted_one(tmp_path):
    """Each step has its own random stream: steps saved before a kill, and steps computed
    after the resume, are bitwise those of a run that was never interrupted."""
    import pandas as pd

    from jamming.io import SettingsMismatch

    settings = SeriesSettings.from_config(
        max_delta_z=10, exact_max_delta_z=2, n_runs=2, n_particles=200, seed=3
    )
    normals, _ = polygon(8, 0.15)
    rare = np.linalg.qr(direct_sum(normals, normals))[
        0
    ]  # k = 6 > exact_max_delta_z + 1: rare_event

    def kill():
        raise KeyboardInterrupt  # the job is killed while it computes this step

    def steps(stop_at=None):
        for k, P, dz, flag, get in [
            (2, 5e-2, 5, "", lambda: rare),
            *_steps()[:4],
            (-4, 4e-4, 5, "", lambda: rare),
        ]:
            yield k, P, dz, flag, (kill if k == stop_at else get)

    source = {"source_sha256": "a"}
    whole = forcevolume_series(steps(), tmp_path / "a.csv", {}, settings, ATTRS, source=source)
    assert (whole.table["method"] == "rare_event").sum() == 2
    out = tmp_path / "b.csv"
    with pytest.raises(KeyboardInterrupt):
        forcevolume_series(steps(stop_at=-2), out, {}, settings, ATTRS, source=source)
    assert partial_dir(out).is_dir() and not out.exists()
    with pytest.raises(SettingsMismatch, match="source_sha256: saved 'a', now 'b'"):
        forcevolume_series(steps(), out, {}, settings, ATTRS, source={"source_sha256": "b"})
    resumed = forcevolume_series(steps(), out, {}, settings, ATTRS, source=source)
    cols = [c for c in fv.COLUMNS if c != "seconds"]
    pd.testing.assert_frame_equal(resumed.table[cols], whole.table[cols], check_exact=True)


def test_settings_defaults_come_from_the_schema():
    from jamming.config import section_defaults

    settings = SeriesSettings.from_config(seed=5)
    assert {
        key: getattr(settings, key) for key in section_defaults("forcevolume")
    } == section_defaults("forcevolume")
    assert settings.seed == 5
    with pytest.raises(TypeError):
        SeriesSettings(max_delta_z=10)  # no defaults in code
    with pytest.raises(ValueError, match="unknown force-volume settings"):
        SeriesSettings.from_config(n_run=3)
    with pytest.raises(ValueError, match="n_runs must be >= 2"):
        SeriesSettings.from_config(n_runs=1)
    with pytest.raises(ValueError, match="seed"):
        forcevolume_series([], "unused.csv", {}, settings, ATTRS)  # seed 3 != 5


def test_results_are_estimates():
    from jamming.estimate import Estimate

    res = solid_angle(np.eye(3) + 0.1, method="montecarlo", rng=0, n_samples=100_000)
    assert isinstance(res, Estimate) and isinstance(res, SolidAngleResult)
    assert res.stderr == pytest.approx(res.value * res.log_stderr, rel=1e-12)
    assert res.log_value == pytest.approx(math.log(res.value), rel=1e-12)


def test_command_line(tmp_path, monkeypatch, capsys):
    import pandas as pd

    import jamming.rigidity as rigidity
    from jamming import cli

    steps = _steps()[:4]
    table = pd.DataFrame(
        {
            "k": [s[0] for s in steps],
            "P": [s[1] for s in steps],
            "delta_z": [s[2] for s in steps],
            "flag": [s[3] for s in steps],
        }
    )
    bases = {s[0]: s[4]() for s in steps}
    series = types.SimpleNamespace(
        table=table, sss=lambda k: bases[k], attrs={"d": 2, "N": 20, "seed": 1}
    )
    monkeypatch.setattr(rigidity, "load_rigidity", lambda path: series)
    src = tmp_path / "in.h5"
    _rigidity_stub(src, series.attrs)  # the command reads d, N of its input before the work
    out = tmp_path / "out.csv"
    assert (
        cli.main(
            [
                "forcevolume",
                str(src),
                str(out),
                "--max-delta-z",
                "5",
                "--seed",
                "1",
                "--config-hash",
                "abc",
            ]
        )
        == 0
    )
    result = load_forcevolume(out)
    frame, record = result.table, result.attrs["provenance"]
    assert len(frame) == 4 and record["config_hash"] == "abc" and result.attrs["seed"] == 1
    assert result.attrs["settings"]["max_delta_z"] == 5 and result.attrs["d"] == 2
    assert cli.main(["forcevolume", str(src), str(out), "--n-runs", "1"]) == 2
    assert "n_runs must be >= 2" in capsys.readouterr().err
    assert cli.main(["forcevolume", str(src), str(out), "--seed", "2"]) == 2
    assert "differs from the seed 1" in capsys.readouterr().err
    assert cli.main(["forcevolume", str(tmp_path / "nope.h5"), str(out)]) == 2


def _rigidity_stub(path, attrs):
    """An HDF5 file of kind rigidity_series holding only d and N (the data is monkeypatched)."""
    from jamming.io import hdf5_atomic, provenance

    with hdf5_atomic(path, "rigidity_series", provenance(None, attrs["seed"])) as f:
        f.attrs["d"], f.attrs["N"] = attrs["d"], attrs["N"]
