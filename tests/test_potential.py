"""Harmonic energy, forces, pressure and Hessian: Goodrich fixtures, NumPy reference,
finite differences, invariances; Verlet lists: cell list against brute force; the
minimiser's pair-table kernel against the NumPy reference."""

import h5py
import numpy as np
import pytest
from conftest import GOODRICH_FILES

from jamming.packings.neighbors import (
    _brute_force_pairs,
    _cell_pairs,
    build_pairs,
    cells_per_side,
    pair_table,
    two_largest_displacements_sq,
    verlet_pairs,
)
from jamming.packings.potential import (
    energy_and_forces,
    energy_and_pressure,
    harmonic_forces,
    hessian,
    mean_particle_volume,
    packing_fraction,
    table_forces,
)


def reference(positions, diameters, box_length, convention="paper"):
    """Pure NumPy: all pairs, minimum image; returns (U, forces, sum f r)."""
    n, d = positions.shape
    sep = positions[None, :, :] - positions[:, None, :]  # [i, j] = x_j - x_i
    sep -= box_length * np.round(sep / box_length)
    r = np.sqrt((sep**2).sum(-1))
    s = 0.5 * (diameters[:, None] + diameters[None, :])
    iu = np.triu_indices(n, 1)
    touch = np.zeros((n, n), bool)
    touch[iu] = r[iu] < s[iu]
    overlap = np.where(touch, 1 - r / np.where(touch, s, 1), 0.0)
    eps = 1.0 if convention == "paper" else 0.5
    energy = eps * np.sum(overlap**2)
    f = eps * 2 * overlap / s  # on j along +n_ij
    fr = np.where(touch, f / np.where(touch, r, 1), 0.0)[..., None] * sep
    forces = fr.sum(0) - fr.sum(1)
    return energy, forces, np.sum(f * np.where(touch, r, 0))


def random_packing(d, n, phi, seed=0):
    rng = np.random.default_rng(seed)
    diam = np.where(np.arange(n) < n // 2, 1.0, 1.4) if d == 2 else np.ones(n)
    vp = mean_particle_volume(diam, d)
    box = (n * vp / phi) ** (1 / d)
    return rng.uniform(0, box, (n, d)), diam, box


def goodrich_count(folder, name) -> int:
    with h5py.File(folder / name) as f:
        return f["Energy"].shape[0]


@pytest.mark.parametrize("name", GOODRICH_FILES)
def test_goodrich_energy_and_pressure(name, goodrich, goodrich_dir):
    for i in range(goodrich_count(goodrich_dir, name)):
        packing = goodrich(name, i)  # refuses a non-cubic box
        positions, diameters, box_length = packing.positions, packing.diameters, packing.box_length
        d = positions.shape[1]
        energy, p = energy_and_pressure(positions, diameters, box_length, convention="ohern")
        assert energy == pytest.approx(packing.energy_ohern, rel=1e-12, abs=0)
        assert p == pytest.approx(packing.pressure_ohern, rel=1e-12, abs=0)
        # the paper's P is 2 Vp p_ohern, and its energy has no factor 1/2
        energy_p, P = energy_and_pressure(positions, diameters, box_length)
        assert energy_p == pytest.approx(2 * energy, rel=1e-14)
        assert P == pytest.approx(2 * mean_particle_volume(diameters, d) * p, rel=1e-14)


def test_goodrich_fixture_count(goodrich_dir):
    assert sorted(p.name for p in goodrich_dir.glob("*.nc")) == sorted(GOODRICH_FILES)
    assert sum(goodrich_count(goodrich_dir, name) for name in GOODRICH_FILES) == 40


@pytest.mark.parametrize("d,n,phi", [(2, 40, 0.9), (3, 60, 0.7), (5, 200, 0.4), (8, 1000, 0.05)])
@pytest.mark.parametrize("convention", ["paper", "ohern"])
def test_kernel_matches_numpy_reference(d, n, phi, convention):
    x, diam, box = random_packing(d, n, phi)
    energy, forces = energy_and_forces(x, diam, box, convention)
    e_ref, f_ref, fr_ref = reference(x, diam, box, convention)
    assert energy > 0
    assert energy == pytest.approx(e_ref, rel=1e-12)
    np.testing.assert_allclose(forces, f_ref, rtol=0, atol=1e-12 * np.abs(f_ref).max())
    _, p = energy_and_pressure(x, diam, box, convention)
    vp = mean_particle_volume(diam, d) if convention == "paper" else 1.0
    assert p == pytest.approx(vp * fr_ref / (d * box**d), rel=1e-12)


@pytest.mark.parametrize("d,n,phi", [(2, 30, 0.9), (3, 40, 0.7), (5, 200, 0.4)])
def test_forces_are_minus_gradient(d, n, phi):
    x, diam, box = random_packing(d, n, phi, seed=1)
    _, forces = energy_and_forces(x, diam, box)
    h = 1e-6
    for i, a in [(0, 0), (3, d - 1), (n - 1, 1)]:
        xp, xm = x.copy(), x.copy()
        xp[i, a] += h
        xm[i, a] -= h
        grad = (energy_and_forces(xp, diam, box)[0] - energy_and_forces(xm, diam, box)[0]) / (2 * h)
        assert -grad == pytest.approx(forces[i, a], rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("d,n,phi", [(2, 30, 0.9), (3, 40, 0.7), (4, 100, 0.55)])
@pytest.mark.parametrize("convention", ["paper", "ohern"])
def test_pressure_is_affine_dilation_derivative(d, n, phi, convention):
    """P = -Vp dU/dV (paper), p = -dU/dV (ohern), by dilating box and positions together."""
    x, diam, box = random_packing(d, n, phi, seed=2)
    _, p = energy_and_pressure(x, diam, box, convention)
    h = 1e-6

    def u(scale):
        return energy_and_pressure(x * scale, diam, box * scale, convention)[0]

    du_dscale = (u(1 + h) - u(1 - h)) / (2 * h)
    dv_dscale = d * box**d
    vp = mean_particle_volume(diam, d) if convention == "paper" else 1.0
    assert p == pytest.approx(-vp * du_dscale / dv_dscale, rel=1e-6)


@pytest.mark.parametrize("d,n,phi", [(2, 24, 0.9), (3, 30, 0.7), (5, 200, 0.4)])
def test_hessian_matches_force_differences(d, n, phi):
    x, diam, box = random_packing(d, n, phi, seed=3)
    H = hessian(x, diam, box).toarray()
    assert np.allclose(H, H.T, atol=1e-13)
    # translations are zero modes
    for a in range(d):
        t = np.zeros((n, d))
        t[:, a] = 1
        assert np.abs(H @ t.ravel()).max() < 1e-12
    h = 1e-7
    for i, a in [(0, 0), (5, d - 1)]:
        xp, xm = x.copy(), x.copy()
        xp[i, a] += h
        xm[i, a] -= h
        column = -(
            energy_and_forces(xp, diam, box)[1] - energy_and_forces(xm, diam, box)[1]
        ).ravel() / (2 * h)
        np.testing.assert_allclose(
            H[:, i * d + a], column, rtol=0, atol=1e-6 * np.abs(column).max()
        )
    assert np.allclose(hessian(x, diam, box, "ohern").toarray(), 0.5 * H)


def test_pressure_is_unit_free_and_translation_invariant():
    x, diam, box = random_packing(3, 50, 0.7, seed=4)
    e, P = energy_and_pressure(x, diam, box)
    e2, P2 = energy_and_pressure(3.7 * x, 3.7 * diam, 3.7 * box)
    assert e2 == pytest.approx(e, rel=1e-12) and P2 == pytest.approx(P, rel=1e-12)
    e3, P3 = energy_and_pressure(x + np.array([0.3, -7.1, 2 * box]), diam, box)
    assert e3 == pytest.approx(e, rel=1e-10) and P3 == pytest.approx(P, rel=1e-10)
    assert packing_fraction(diam, box, 3) == pytest.approx(0.7)


def test_bad_convention_and_input_refused():
    x, diam, box = random_packing(2, 10, 0.8)
    with pytest.raises(ValueError, match="convention"):
        energy_and_pressure(x, diam, box, convention="lammps")
    with pytest.raises(ValueError, match="box_length"):
        energy_and_pressure(x, diam, 1.0)


@pytest.mark.parametrize("d,n,phi", [(2, 400, 0.85), (3, 500, 0.64)])
def test_cell_list_equals_brute_force(d, n, phi):
    x, diam, box = random_packing(d, n, phi, seed=5)
    skin = 0.3
    m = cells_per_side(diam, box, skin)
    assert m >= 3
    cells = _cell_pairs(x, diam, box, skin, m)
    brute = _brute_force_pairs(x, diam, box, skin)
    np.testing.assert_array_equal(cells, brute)
    assert len(brute) > n


def test_verlet_list_in_d5_small_box_contains_every_contact():
    x, diam, box = random_packing(5, 300, 0.31, seed=6)
    assert box < 6  # only ~5 diameters wide: brute-force build
    pairs = verlet_pairs(x, diam, box, skin=0.3)
    _, forces_all, _ = reference(x, diam, box)
    _, forces = energy_and_forces(x, diam, box)
    np.testing.assert_allclose(forces, forces_all, atol=1e-12)
    assert np.all(pairs[:, 0] < pairs[:, 1])


@pytest.mark.parametrize(
    "d,n,phi", [(2, 300, 0.86), (3, 400, 0.66), (4, 300, 0.5), (5, 800, 0.34), (6, 1000, 0.06)]
)
def test_table_forces_match_numpy_reference_after_moves(d, n, phi):
    """The minimiser's kernel (pair table: fixed image per pair, built once) against the
    all-pairs NumPy reference, on positions moved by up to skin/2 after the build (some
    lie outside [0, L) from the start; none is re-wrapped)."""
    x, diam, box = random_packing(d, n, phi, seed=7)
    rng = np.random.default_rng(8)
    x += box * rng.integers(-1, 2, size=(n, 1)) * (np.arange(n) % 7 == 0)[:, None]
    skin = 0.3
    assert box > 2 * (diam.max() + 2 * skin)  # else FIRE asks for the minimum image afresh
    pairs = build_pairs(x, diam, box, skin)
    table = pair_table(x, diam, box, pairs)
    step = rng.normal(size=x.shape)
    step *= 0.49 * skin / np.linalg.norm(step, axis=1, keepdims=True)
    moved = np.ascontiguousarray(x + step)
    e_ref, f_ref, _ = reference(moved, diam, box)
    v = rng.normal(size=x.shape)
    forces = np.empty_like(x)
    energy, fsum, n_c, fmax_sq, ff, power, vv = table_forces(moved, *table, forces, v, 0.0)
    assert energy == pytest.approx(e_ref, rel=1e-12)
    _, _, fsum_ref, n_ref = harmonic_forces(
        moved, diam, box, build_pairs(moved, diam, box, 0.0), np.empty_like(x)
    )
    assert fsum == pytest.approx(fsum_ref, rel=1e-12)
    np.testing.assert_allclose(forces, f_ref, rtol=0, atol=1e-12 * np.abs(f_ref).max())
    # the sums FIRE takes from the same pass
    assert fmax_sq == pytest.approx(np.max(np.sum(f_ref**2, axis=1)), rel=1e-10)
    assert ff == pytest.approx(np.sum(f_ref**2), rel=1e-10)
    assert power == pytest.approx(np.sum(f_ref * v), rel=1e-9, abs=1e-12 * np.sqrt(ff * vv))
    assert vv == pytest.approx(np.sum(v**2), rel=1e-12)
    assert n_c == n_ref
    # without velocities the last two sums are 0 and the forces are the same
    again = np.empty_like(x)
    out = table_forces(moved, *table, again, np.empty((0, d)), 0.0)
    np.testing.assert_array_equal(again, forces)
    assert out[5] == 0.0 and out[6] == 0.0


def test_pair_table_rows_images_and_order():
    x, diam, box = random_packing(2, 200, 0.85, seed=9)
    x[:10] += box  # outside the box: the shift must take the images into account
    pairs = build_pairs(x, diam, box, 0.3)
    row_start, partner, shift, inverse_sigma = pair_table(x, diam, box, pairs)
    n, d = x.shape
    assert row_start.dtype == np.uint32 and partner.dtype == np.uint32
    assert row_start[0] == 0 and row_start[-1] == len(pairs)
    for i in range(n):
        lo, hi = int(row_start[i]), int(row_start[i + 1])
        js = partner[lo:hi].astype(np.int64)
        # the same partners as the list, nearest (in r / s) first
        np.testing.assert_array_equal(np.sort(js), pairs[pairs[:, 0] == i, 1])
        sep = x[js] - x[i] + shift[lo * d : hi * d].reshape(-1, d)
        minimum = x[js] - x[i]
        minimum -= box * np.round(minimum / box)
        np.testing.assert_allclose(sep, minimum, atol=1e-12)
        np.testing.assert_allclose(inverse_sigma[lo:hi], 2 / (diam[i] + diam[js]))
        gap = np.sqrt((sep**2).sum(1)) * inverse_sigma[lo:hi]
        assert np.all(np.diff(gap) >= 0)


def test_table_forces_with_minimum_image_in_a_narrow_box():
    """d = 5, L ~ 2.3 < 2 (max D + 2 skin): with box_length given, each evaluation finds
    the minimum image itself, so moved and re-wrapped positions give the reference."""
    x, diam, box = random_packing(5, 128, 0.34, seed=10)
    assert box < 2 * (diam.max() + 0.6)
    table = pair_table(x, diam, box, build_pairs(x, diam, box, 0.3))
    rng = np.random.default_rng(11)
    step = rng.normal(size=x.shape)
    step *= 0.49 * 0.3 / np.linalg.norm(step, axis=1, keepdims=True)
    moved = np.ascontiguousarray(np.mod(x + step, box))  # re-wrapped on purpose
    e_ref, f_ref, _ = reference(moved, diam, box)
    forces = np.empty_like(x)
    energy, fsum, *_ = table_forces(moved, *table, forces, np.empty((0, 5)), box)
    assert energy == pytest.approx(e_ref, rel=1e-12)
    _, _, fsum_ref, _ = harmonic_forces(
        moved, diam, box, build_pairs(moved, diam, box, 0.0), np.empty_like(x)
    )
    assert fsum == pytest.approx(fsum_ref, rel=1e-12)
    np.testing.assert_allclose(forces, f_ref, rtol=0, atol=1e-12 * np.abs(f_ref).max())


def test_two_largest_displacements_and_the_list_they_keep_complete():
    x, diam, box = random_packing(3, 400, 0.66, seed=12)
    rng = np.random.default_rng(13)
    moved = x + rng.normal(scale=0.02, size=x.shape)
    first, second = two_largest_displacements_sq(moved, x)
    sq = np.sort(np.sum((moved - x) ** 2, axis=1))
    np.testing.assert_allclose([first, second], [sq[-1], sq[-2]], rtol=1e-14)
    # moves with sqrt(first) + sqrt(second) < skin keep every contact in the old list
    skin = 0.3
    scale = 0.99 * skin / (np.sqrt(first) + np.sqrt(second))
    moved = x + scale * (moved - x)
    old = {tuple(p) for p in build_pairs(x, diam, box, skin)}
    new = {tuple(p) for p in build_pairs(moved, diam, box, 0.0)}
    assert new <= old and len(new) > 0
