"""Saddles on the ladder: a converged packing whose network has a negative curvature.

The stored packing is step k = -110 (P = 3.2e-8) of the default scene's d = 4, N = 256,
seed 0 series before saddles were checked: every net force is ~1e-11 of the mean
contact force, its stable network has Delta Z = -1, and its Hessian one negative
eigenvalue (~ -1.4e-7, the prestress on the floppy mode). Twenty-four successive steps
of that series were such saddles.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.sparse import diags

from jamming.packings.contacts import count_contacts
from jamming.packings.continuation import linear_response
from jamming.packings.minimize import MinimizeResult
from jamming.packings.newton import (
    network_hessian,
    network_state,
    newton_polish,
    preconditioned_solve,
)
from jamming.packings.saddle import descend, leave_saddles, negative_modes
from jamming.packings.secant import Trial
from jamming.packings.settings import LadderSettings

SKIN = 0.3 / 6  # the minimiser's skin / 6, as the continuation's linear response


@pytest.fixture(scope="module")
def saddle(test_data):
    z = np.load(test_data / "saddle_d4_N256_seed0_k-110.npz")
    D, L = z["diameters"], float(z["box_length"])
    response = linear_response(z["positions"], z["positions_lo"], D, L, SKIN * D.min())
    return z, D, L, response


def _found(z, D, L, response):
    state = response.state
    result = MinimizeResult(
        z["positions"], z["positions_lo"], state.energy, state.virial, state.residual,
        int(state.stable.sum()), True, 0, 0, 0, 0,
    )  # fmt: skip
    trial = Trial(result, D, L, 4)
    return {
        "trial": trial,
        "adjustments": 1,
        "fire_iterations": 0,
        "newton_iterations": 0,
        "pair_evaluations": 0,
        "factorizations": 1,
        "dP_dphi": float(z["dP_dphi"]),
        "fire_fallback": 1,
        "response": response,
    }


def test_the_stored_packing_is_a_converged_saddle(saddle):
    z, D, L, response = saddle
    assert response.state.residual <= 1e-10
    assert response.factor.negative == 1
    assert count_contacts(z["positions"], D, L)[-1].delta_z == -1


def test_negative_mode_matches_a_dense_eigensolver(saddle):
    z, D, L, response = saddle
    values, modes = negative_modes(z["positions"], D, L, response.state, 1)
    # the reference: every eigenvalue of the stable network's Hessian, densely
    a, dofs = network_hessian(z["positions"], D, L, response.state)
    keep = response.state.stable[dofs // 4]
    dense = np.linalg.eigh(a[keep][:, keep].toarray())
    assert values.shape == (1,) and modes.shape == (1, 256, 4)
    assert values[0] == pytest.approx(dense.eigenvalues[0], rel=1e-8)
    assert dense.eigenvalues[0] < 0 < dense.eigenvalues[1]
    reference = np.zeros(256 * 4)
    reference[dofs[keep]] = dense.eigenvectors[:, 0]
    assert abs(float(modes[0].ravel() @ reference)) == pytest.approx(1.0, abs=1e-8)
    assert not modes[0][~response.state.stable].any()  # rattlers stay put


def test_descending_the_mode_lowers_the_energy_and_a_minimum_stays(saddle):
    z, D, L, response = saddle
    _, modes = negative_modes(z["positions"], D, L, response.state, 1)
    scale = float(np.median(response.state.overlap[response.state.mask])) * float(D.mean())
    hi, lo, t, drop = descend(z["positions"], z["positions_lo"], D, L, modes[0], scale, 0.3)
    assert t != 0 and 0 < drop < 1
    from jamming.packings.neighbors import build_pairs

    pairs = build_pairs(hi, D, L, 0.3)
    assert network_state(hi, lo, D, L, pairs).energy < response.state.energy
    # a zero mode gives nothing to descend: the start comes back unchanged
    same = descend(z["positions"], z["positions_lo"], D, L, np.zeros_like(modes[0]), scale, 0.3)
    assert same[2] == 0.0 and np.array_equal(same[0], z["positions"])


def test_leave_saddles_reaches_a_minimum_at_the_target(saddle):
    z, D, L, response = saddle
    settings = LadderSettings.from_config(4, 256, 0, {"n_per_decade": 20, "P_min": 1e-8})
    found = leave_saddles(settings, _found(z, D, L, response), float(z["P_target"]), L)
    assert found["saddle_escapes"] >= 1
    assert found["negative_modes"] == 0
    trial = found["trial"]
    assert abs(trial.P / float(z["P_target"]) - 1) <= settings.P_tolerance
    assert trial.result.residual <= settings.residual_tolerance
    assert count_contacts(trial.result.positions, trial.diameters, L)[-1].delta_z >= 0
    # the work of the escape is added to the step's own
    assert found["fire_iterations"] > 0 and found["factorizations"] >= 2


def test_leave_saddles_keeps_a_minimum_as_it_is(saddle):
    z, D, L, response = saddle
    settings = LadderSettings.from_config(4, 256, 0, {"n_per_decade": 20, "P_min": 1e-8})
    found = leave_saddles(settings, _found(z, D, L, response), float(z["P_target"]), L)
    again = leave_saddles(settings, dict(found), float(z["P_target"]), L)
    assert again["saddle_escapes"] == 0 and again["negative_modes"] == 0
    assert again["trial"] is found["trial"]


# --- the corrector's early exit on an indefinite network -------------------------------


def _polish_saddle(saddle, **workspace):
    z, D, L, _ = saddle
    # a tolerance below the saddle's residual (4e-15 in extended precision), so that
    # Newton has to iterate
    hi, lo, state, its, ok = newton_polish(
        z["positions"], z["positions_lo"], D, L, 1e-18, 10, 20, SKIN, 0.0, workspace
    )  # fmt: skip
    return hi, its, ok, workspace


def test_newton_gives_up_at_a_negative_pivot_when_asked(saddle):
    z = saddle[0]
    hi, its, ok, workspace = _polish_saddle(saddle, stop_if_indefinite=True)
    assert not ok and workspace["failure"] == "indefinite"
    assert workspace["factorizations"] == 1 and workspace["indefinite"] == 1
    assert its == 0
    np.testing.assert_array_equal(hi, z["positions"])
    # without the flag the same start takes Newton steps on the saddle's network
    _, its, _, workspace = _polish_saddle(saddle)
    assert workspace.get("failure") != "indefinite" and its >= 1


def test_newton_gives_up_when_cg_meets_negative_curvature(saddle):
    """Preconditioned by the saddle's own (indefinite) factorisation, CG meets a direction
    of negative curvature: no factorisation is made, no step taken."""
    z, _, _, response = saddle
    hi, its, ok, workspace = _polish_saddle(
        saddle, stop_if_indefinite=True, preconditioner=response.factor
    )
    assert not ok and workspace["failure"] == "indefinite"
    assert workspace["factorizations"] == 0 and its == 0
    np.testing.assert_array_equal(hi, z["positions"])


def test_cg_reports_negative_curvature_and_converges_on_a_positive_matrix():
    identity = SimpleNamespace(dofs=np.arange(3), solver=SimpleNamespace(solve=lambda r: r))
    dofs = np.arange(3)
    rhs = np.array([0.0, 1.0, 0.0])
    indefinite = diags([1.0, -1.0, 2.0]).tocsr()
    y, its, converged, negative = preconditioned_solve(indefinite, dofs, rhs, identity, 1e-8)
    assert (its, converged, negative) == (1, False, True)
    rhs = np.array([1.0, 2.0, 3.0])
    positive = diags([1.0, 4.0, 2.0]).tocsr()
    y, its, converged, negative = preconditioned_solve(positive, dofs, rhs, identity, 1e-12)
    assert converged and not negative
    np.testing.assert_allclose(y, [1.0, 0.5, 1.5], rtol=1e-12)
