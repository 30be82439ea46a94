"""Exact closed forms of the solid angle: the arc (k = 2), the Van Oosterom-Strackee fan
(k = 3) and simplicial cones at any k (Botev's orthant probability).

Each function takes the irredundant rows of a prepared cone (``jamming.forcevolume.cone``)
and returns log P, the Gaussian probability of the cone (docs/science.md section 8).
Cones that are none of these go to ``jamming.forcevolume.cubature``. This module picks no
method and never falls back to another one.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import ConvexHull

from jamming.forcevolume.cone import ReducedCone
from jamming.forcevolume.orthant import orthant_probability
from jamming.forcevolume.result import ExactRefused


def arc_log_p(rows: np.ndarray) -> float:
    """k = 2, two irredundant unit normals: the cone's angle is pi - angle(a1, a2)."""
    cos = float(np.clip(rows[0] @ rows[1], -1.0, 1.0))
    angle = math.pi - math.acos(cos)
    return math.log(angle) - math.log(2.0 * math.pi) if angle > 0 else -np.inf


def van_oosterom_strackee(r1, r2, r3) -> np.ndarray:
    """Solid angle of the spherical triangle with unit vertices r1, r2, r3 (rows of arrays).

    tan(Omega/2) = |det[r1 r2 r3]| / (1 + r1.r2 + r2.r3 + r3.r1); atan2 keeps Omega > pi right.
    """
    r1, r2, r3 = (np.atleast_2d(r) for r in (r1, r2, r3))
    num = np.abs(np.einsum("ij,ij->i", r1, np.cross(r2, r3)))
    den = (
        1.0
        + np.einsum("ij,ij->i", r1, r2)
        + np.einsum("ij,ij->i", r2, r3)
        + np.einsum("ij,ij->i", r3, r1)
    )
    return 2.0 * np.arctan2(num, den)


def polygon_log_p(red: ReducedCone) -> float:
    """k = 3: vertices of the cross-section polygon, fan of VOS triangles around u."""
    verts = cross_section_vertices(red.G)
    angles = np.arctan2(verts[:, 1], verts[:, 0])
    verts = verts[np.argsort(angles)]
    rays = red.u[None, :] + verts @ red.U.T
    rays /= np.linalg.norm(rays, axis=1)[:, None]
    nxt = np.roll(rays, -1, axis=0)
    axis = np.broadcast_to(red.u, rays.shape)
    omega = float(van_oosterom_strackee(axis, rays, nxt).sum())
    return math.log(omega) - math.log(4.0 * math.pi)


def cross_section_vertices(G: np.ndarray) -> np.ndarray:
    """Vertices of Pi = {x : G x >= -1} as the facets of its polar conv(-G) (Qhull)."""
    hull = ConvexHull(-G)
    normals, offsets = hull.equations[:, :-1], hull.equations[:, -1]
    if np.any(offsets >= 0):
        raise ExactRefused("cross-section polar hull does not contain the origin (numerical)")
    verts = normals / (-offsets)[:, None]
    # Facets that Qhull did not merge can repeat a vertex; drop repeats.
    scale = max(1.0, float(np.abs(verts).max()))
    _, first = np.unique(np.round(verts / scale, 10), axis=0, return_index=True)
    return verts[np.sort(first)]


def simplicial_log_p(rows: np.ndarray, n_samples: int, rng) -> tuple[float, float, dict, bool]:
    """Gaussian measure of {A z >= 0}, A square invertible: orthant probability of A A^T."""
    sigma = rows @ rows.T
    sigma = 0.5 * (sigma + sigma.T)
    res = orthant_probability(sigma, n_samples=n_samples, rng=rng)
    diag = {
        "orthant_log_upper_bound": res.log_upper_bound,
        "orthant_converged": res.converged,
        "orthant_seconds": res.seconds,
        **{f"orthant_{k}": v for k, v in res.diagnostics.items() if k != "perm"},
    }
    return res.log_p, res.log_stderr, diag, res.converged
