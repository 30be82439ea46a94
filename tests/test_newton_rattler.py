"""Newton polish where a rattler rests on nearly coplanar contacts (a real ladder trial).

The stored start is a secant trial of step k = -53 of the default scene's d = 3, N = 256,
seed 1 series. Particle 212 there has three contacts with overlaps of a few 1e-6 of the
mean, so it is a rattler, and its cage is nearly flat. With a sideways spring of 1e-6
contact stiffnesses on rattler dofs, Newton converged linearly (about 2/3 per step) and
the ladder stopped at P = 2.5e-5 (docs/stages/packings.md, "Rattlers in the Newton
system"); with :data:`jamming.packings.newton.RATTLER_SPRING` (1e-12) it converges in
two steps.
"""

from __future__ import annotations

import numpy as np

import jamming.packings.newton as newton
from jamming.packings.contacts import stable_mask


def _start(test_data):
    z = np.load(test_data / "newton_d3_N256_seed1_k-53.npz")
    diameters = z["diameters"]
    # as jamming.packings.minimize: the first network holds the pairs the shrink opened
    margin = max(0.0, float(np.max(z["previous_diameters"] / diameters)) - 1.0)
    return z, diameters, margin


def _polish(z, diameters, margin):
    workspace = {}
    hi, lo, state, its, ok = newton.newton_polish(
        z["positions"],
        z["positions_lo"],
        diameters,
        float(z["box_length"]),
        1e-10,
        30,
        int(z["max_contact_changes"]),
        float(z["skin"]) / 6,
        margin,
        workspace,
    )
    return hi, state, its, ok, workspace


def test_newton_converges_quadratically_with_a_rattler_on_a_flat_cage(test_data):
    z, diameters, margin = _start(test_data)
    hi, state, its, ok, workspace = _polish(z, diameters, margin)
    assert ok, workspace.get("failure")
    assert state.residual <= 1e-10
    assert its <= 5
    n, d = hi.shape
    assert not stable_mask(n, d, state.contacts)[212]  # the rattler stays a rattler
    assert state.stable.sum() == stable_mask(n, d, state.contacts).sum()


def test_a_stiff_rattler_spring_stalls_newton_on_the_same_start(test_data, monkeypatch):
    # The cause, not just the cure: the old spring alone makes this start fail.
    monkeypatch.setattr(newton, "RATTLER_SPRING", 1e-6)
    z, diameters, margin = _start(test_data)
    _, state, _, ok, _ = _polish(z, diameters, margin)
    assert not ok
    assert state.residual > 1e-8
