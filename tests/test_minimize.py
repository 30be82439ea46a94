"""FIRE 2.0 + Newton polish: residual target reached in extended precision, unjammed
states recognised, budgets enforced with a clear error."""

import numpy as np
import pytest

from jamming.packings.contacts import count_contacts
from jamming.packings.fire import fire
from jamming.packings.minimize import MinimizationError, MinimizeOptions, minimize, residual
from jamming.packings.potential import (
    energy_and_forces,
    energy_and_pressure,
    hessian,
    mean_particle_volume,
)


def random_start(d, n, phi, seed=0):
    rng = np.random.default_rng(seed)
    diam = np.where(np.arange(n) < n // 2, 1.0, 1.4) if d == 2 else np.ones(n)
    box = (n * mean_particle_volume(diam, d) / phi) ** (1 / d)
    return rng.uniform(0, box, (n, d)), diam, box


@pytest.mark.parametrize("d,n,phi", [(2, 64, 0.88), (3, 64, 0.68), (4, 128, 0.5), (5, 128, 0.34)])
def test_fire_plus_newton_reaches_residual(d, n, phi):
    x, diam, box = random_start(d, n, phi)
    result = minimize(x, diam, box, MinimizeOptions(tolerance=1e-10))
    assert result.jammed
    assert result.residual <= 1e-10
    assert result.newton_iterations >= 1
    # independent re-evaluation of the residual from the returned packing
    assert residual(result.positions, diam, box, result.positions_lo) <= 1e-10
    _, stable, count = count_contacts(result.positions, diam, box)
    assert count.delta_z >= 0 and count.n_stable == result.n_stable
    # at a minimum the Hessian of the stable network (one particle pinned) is positive
    H = hessian(result.positions, diam, box).toarray()
    idx = np.flatnonzero(stable)[1:]
    dofs = (idx[:, None] * d + np.arange(d)).ravel()
    assert np.linalg.eigvalsh(H[np.ix_(dofs, dofs)])[0] > 0
    energy, P = energy_and_pressure(result.positions, diam, box)
    assert energy == pytest.approx(result.energy, rel=1e-8)
    assert P > 0


def test_positions_are_in_box_and_lo_is_small():
    x, diam, box = random_start(3, 64, 0.68, seed=1)
    result = minimize(x, diam, box)
    assert np.all((result.positions >= 0) & (result.positions < box))
    assert np.abs(result.positions_lo).max() <= 1e-15 * box


def test_newton_beats_fire_alone_and_fire_still_converges():
    x, diam, box = random_start(3, 64, 0.68, seed=2)
    x_fire, its, status, res, _ = fire(x, diam, box, tolerance=1e-8, max_iterations=500_000)
    assert status == 0 and res <= 1e-8
    _, forces = energy_and_forces(x_fire, diam, box)
    assert np.abs(forces).max() > 0
    polished = minimize(x_fire, diam, box)
    assert polished.residual <= 1e-10 and polished.fire_iterations == 0


@pytest.mark.parametrize("d,n,phi", [(3, 256, 0.68), (5, 128, 0.34)])
def test_fire_alone_reaches_its_residual_with_fixed_images_and_in_tiny_boxes(d, n, phi):
    """d = 3: pair table with one periodic image per pair for a Verlet list's lifetime;
    d = 5, N = 128: box narrower than 2 (max D + 2 skin), minimum image per evaluation."""
    x, diam, box = random_start(d, n, phi, seed=6)
    assert (box < 2 * (diam.max() + 2 * 0.3)) == (d == 5)
    x_fire, its, status, res, _ = fire(x, diam, box, tolerance=1e-8, max_iterations=500_000)
    assert status == 0 and res <= 1e-8 and its > 100
    # independent re-evaluation (all pairs, minimum image, stable particles only)
    assert residual(x_fire, diam, box) <= 1e-8


def test_unjammed_state_is_recognised():
    x, diam, box = random_start(3, 64, 0.35, seed=3)
    result = minimize(x, diam, box)
    assert not result.jammed
    assert result.energy == 0.0
    assert energy_and_pressure(result.positions, diam, box)[0] < 1e-25


def test_budget_exceeded_raises_with_residual():
    x, diam, box = random_start(3, 64, 0.68, seed=4)
    with pytest.raises(MinimizationError, match="residual reached") as info:
        minimize(x, diam, box, MinimizeOptions(max_fire_iterations=50))
    assert info.value.residual > 1e-10
    assert info.value.fire_iterations <= 50


def test_same_input_gives_bitwise_same_output():
    x, diam, box = random_start(2, 64, 0.88, seed=5)
    a = minimize(x, diam, box)
    b = minimize(x.copy(), diam.copy(), box)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(
        a.positions_lo, b.positions_lo
    )


def test_conjugate_gradient_newton_for_large_systems(monkeypatch):
    """Above LU_MAX_DOFS the Newton system is solved by block-Jacobi CG (d = 5,
    N = 4096 would need > 1.5 GB of LU fill): same minimum, same residual target."""
    import jamming.packings.newton as newton

    x, diam, box = random_start(3, 64, 0.68, seed=6)
    lu = minimize(x, diam, box)
    monkeypatch.setattr(newton, "LU_MAX_DOFS", 10)
    cg = minimize(x, diam, box)
    assert cg.residual <= 1e-10
    np.testing.assert_allclose(
        cg.positions + cg.positions_lo, lu.positions + lu.positions_lo, atol=1e-9
    )


@pytest.mark.parametrize("d,phi", [(3, 0.68), (4, 0.5)])
def test_multifrontal_newton_factor_agrees_with_superlu(monkeypatch, d, phi):
    """Above MULTIFRONTAL_MIN_DOFS (d >= 3) the Newton matrix is factored by the
    multifrontal L D L^T: its solves equal SuperLU's to round-off, at a minimum (no
    negative eigenvalue) and on a saddle (the random start), where it counts the same
    negative eigenvalues as SuperLU's pivots. The saddle's factors get a rattler spring of
    1e-6: with the tiny default the random right-hand side pushes its rattlers sideways
    against 1e-12 contact stiffnesses, and two correct solvers agree only to about 1e-4."""
    import jamming.packings.newton as newton
    from jamming.packings.neighbors import build_pairs

    x, diam, box = random_start(d, 64, phi, seed=6)
    r = minimize(x, diam, box)
    rhs = np.random.default_rng(0).normal(size=x.shape)
    factors = {}
    for threshold in (10**9, 0):
        monkeypatch.setattr(newton, "MULTIFRONTAL_MIN_DOFS", threshold)
        for name, (hi, lo) in {
            "start": (x, None),
            "minimum": (r.positions, r.positions_lo),
        }.items():
            lo = np.zeros_like(hi) if lo is None else lo
            pairs = build_pairs(hi, diam, box, 0.05 * diam.min())
            state = newton.network_state(hi, lo, diam, box, pairs)
            with monkeypatch.context() as m:
                if name == "start":
                    m.setattr(newton, "RATTLER_SPRING", 1e-6)
                factors[threshold, name] = newton.Factor(hi, diam, box, state)
    lu, mf = factors[10**9, "minimum"], factors[0, "minimum"]
    assert (lu.method, mf.method) == ("superlu", "multifrontal")
    assert lu.negative == mf.negative == 0
    ref = lu.solve(rhs)
    assert np.abs(mf.solve(rhs) - ref).max() <= 1e-12 * np.abs(ref).max()
    saddle_lu, saddle = factors[10**9, "start"], factors[0, "start"]
    assert saddle.method == "multifrontal" and saddle.negative == saddle_lu.negative > 0
    ref = saddle_lu.solve(rhs)
    assert np.abs(saddle.solve(rhs) - ref).max() <= 1e-9 * np.abs(ref).max()
    # the whole minimisation with the multifrontal factor: the same minimum
    monkeypatch.setattr(newton, "MULTIFRONTAL_MIN_DOFS", 0)
    again = minimize(x, diam, box)
    assert again.residual <= 1e-10
    np.testing.assert_allclose(
        again.positions + again.positions_lo, r.positions + r.positions_lo, atol=1e-9
    )


def test_kernels_per_dimension_have_names_of_their_own():
    """Same-named closures got symbols differing only by a per-process counter, so a
    cached kernel could link against another dimension's (FIRE went astray after a
    run in another d)."""
    from jamming.packings import potential
    from jamming.packings.fire import FIRE_KERNELS

    names = [k.py_func.__qualname__ for k in FIRE_KERNELS.values()]
    names += [getattr(potential, f"_table_forces_{d}").py_func.__qualname__ for d in range(2, 9)]
    assert len(set(names)) == len(names) == 14


@pytest.mark.parametrize("d,n,phi", [(2, 64, 0.88), (3, 64, 0.68)])
def test_result_energy_and_virial_are_those_of_its_positions(d, n, phi):
    """Issue 19: a Newton whose internal forces were halved still reached a valid
    minimum, but reported half the virial. The result's energy and virial are those
    that energy_and_pressure finds from its positions alone."""
    from jamming.packings.potential import pressure_from_virial

    x, diam, box = random_start(d, n, phi, seed=7)
    result = minimize(x, diam, box)
    energy, P = energy_and_pressure(result.positions, diam, box)
    assert result.energy == pytest.approx(energy, rel=1e-9)
    assert pressure_from_virial(result.virial, diam, box, d, "paper") == pytest.approx(P, rel=1e-9)


def test_newton_from_a_tight_fire_result_needs_two_or_three_iterations():
    """From FIRE at a residual of 1e-8 the contact set is settled and Newton is in its
    quadratic range: 1e-8 -> ~1e-16 (relative to the forces' scale) in one to three
    steps. A wrong Jacobian or force (halved, say) takes ~10."""
    x, diam, box = random_start(3, 64, 0.68, seed=2)
    x_fire, _, status, res, _ = fire(x, diam, box, tolerance=1e-8, max_iterations=500_000)
    assert status == 0 and res <= 1e-8
    polished = minimize(x_fire, diam, box)
    assert polished.fire_iterations == 0 and polished.residual <= 1e-10
    assert 1 <= polished.newton_iterations <= 3


def test_minimisation_error_carries_fire_s_end_state():
    x, diam, box = random_start(2, 32, 0.9, seed=1)
    options = MinimizeOptions(max_fire_iterations=5, fire_retries=0, newton_first_below=0.0)
    with pytest.raises(MinimizationError) as info:
        minimize(x, diam, box, options)
    positions = info.value.positions
    assert positions.shape == x.shape
    assert np.all((positions >= 0) & (positions < box))
    assert not np.array_equal(positions, np.mod(x, box))  # FIRE moved them
