"""Local pressures of a packing series: force moments of clusters of m + 1 particles.

What it computes (docs/science.md section 5):

- per-particle force moment g_i = (1/2) sum over contacts j of i of f_ij r_ij, so that
  sum_i g_i = sum over contacts f r (the global force moment);
- a cluster c = a seeding particle and its m nearest neighbours (centre distance,
  periodic minimum image), its force moment G_c = sum of g_i over the cluster, and its
  local pressure Pi_c = kappa * G_c / (d (m + 1)).

kappa is ONE constant for the whole series: kappa = N <v_p> / V at the reference step
(the packing fraction there, <v_p> the mean particle volume from the diameters, V the
box volume). With it <Pi_c> = P phi_ref / phi, i.e. <Pi_c> = P at the reference step and
within the (percent-level) change of the packing fraction elsewhere. Each cluster's own
volume is never used: the exponential tilt p(Pi) ~ Omega(Pi) exp(-alpha Pi) only holds
for a variable defined the same way in every packing of the series.

Contacts and forces come from :mod:`jamming.packings.contacts` (all touching pairs, rattlers
included, so that sum g_i reproduces the global pressure exactly). The periodic neighbour
search is scipy's cKDTree with a periodic box (no minimum image is written out here).

Files: ``localpressure_series`` (HDF5, layout docs/contracts.md), written by
:func:`write_samples` and read by :func:`load_samples`; its root attributes say what it is
about (``d``, ``N``, ``seed``, and the settings ``m``, ``n_clusters``, ``reference_k``,
with ``kappa``). Settings default to the scene schema's ``localpressure.*``.

This module must not estimate angoricity, fit anything, or define what a contact is.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from jamming.config import default
from jamming.io import PROVENANCE_PREFIX, hdf5_atomic, open_hdf5, read_hdf5_provenance
from jamming.packings import load_series
from jamming.packings.contacts import find_contacts, validate_packing
from jamming.packings.potential import packing_fraction
from jamming.packings.series import step_name  # the same group names as the packings series

KIND = "localpressure_series"


def particle_force_moments(positions, diameters, box_length) -> np.ndarray:
    """g_i = (1/2) sum_j f_ij r_ij with f = (2/s)(1 - r/s) (eps = 1), shape (N,)."""
    positions, diameters, box_length = validate_packing(positions, diameters, box_length)
    contacts = find_contacts(positions, diameters, box_length)
    n = positions.shape[0]
    # f r = 2 (r/s)(1 - r/s): dimensionless, independent of the length unit.
    fr = 2.0 * (contacts.distances / contacts.contact_distances) * contacts.overlaps
    half = 0.5 * fr
    return np.bincount(contacts.pairs[:, 0], weights=half, minlength=n) + np.bincount(
        contacts.pairs[:, 1], weights=half, minlength=n
    )


def cluster_members(positions, box_length: float, centers: np.ndarray, m: int) -> np.ndarray:
    """Indices (len(centers), m + 1): each centre and its m nearest particles (minimum image).

    The centre itself is column 0 (distance zero). Ties in distance are broken by cKDTree.
    """
    positions = np.asarray(positions, dtype=np.float64)
    n = positions.shape[0]
    if not 1 <= m <= n - 1:
        raise ValueError(f"m={m} neighbours per cluster: expected 1 <= m <= N - 1 = {n - 1}")
    wrapped = np.mod(positions, box_length)
    # cKDTree's periodic box needs coordinates in [0, L); mod can return L itself.
    wrapped[wrapped >= box_length] = 0.0
    tree = cKDTree(wrapped, boxsize=box_length)
    _, idx = tree.query(wrapped[centers], k=m + 1)
    idx = np.asarray(idx, dtype=np.int64).reshape(len(centers), m + 1)
    # Make the seeding particle column 0 even if a coincident particle was returned first.
    centers = np.asarray(centers, dtype=np.int64)
    first = idx[:, 0] != centers
    if first.any():
        for row in np.flatnonzero(first):
            members = idx[row]
            where = np.flatnonzero(members == centers[row])
            if where.size:
                members[[0, where[0]]] = members[[where[0], 0]]
            else:  # pragma: no cover - only with more than m coincident particles
                members[0] = centers[row]
    return idx


def cluster_force_moments(g: np.ndarray, members: np.ndarray) -> np.ndarray:
    """G_c = sum of g_i over each cluster (rows of ``members``)."""
    return np.asarray(g, dtype=np.float64)[members].sum(axis=1)


def draw_centers(n_particles: int, n_clusters: int, rng: np.random.Generator) -> np.ndarray:
    """Seeding particles: distinct when n_clusters <= N, else drawn with replacement.

    A packing has only N distinct clusters; more samples than N repeat some of them.
    """
    if n_clusters < 1:
        raise ValueError(f"n_clusters={n_clusters}: expected at least 1")
    if n_clusters <= n_particles:
        return np.sort(rng.choice(n_particles, size=n_clusters, replace=False)).astype(np.int64)
    return np.sort(rng.integers(0, n_particles, size=n_clusters)).astype(np.int64)


def local_pressures(
    positions, diameters, box_length, m: int, kappa: float, centers: np.ndarray
) -> np.ndarray:
    """Pi_c = kappa G_c / (d (m + 1)) for the clusters seeded by ``centers``."""
    positions, diameters, box_length = validate_packing(positions, diameters, box_length)
    n, d = positions.shape
    centers = np.asarray(centers, dtype=np.int64)
    if centers.size and (centers.min() < 0 or centers.max() >= n):
        raise ValueError(
            f"centers must be particle indices in [0, {n}), got range"
            f" [{centers.min()}, {centers.max()}]"
        )
    if not (np.isfinite(kappa) and kappa > 0):
        raise ValueError(f"kappa={kappa!r}: expected a positive finite constant")
    g = particle_force_moments(positions, diameters, box_length)
    # Query each distinct centre once (with replacement a centre may repeat).
    unique, inverse = np.unique(centers, return_inverse=True)
    G = cluster_force_moments(g, cluster_members(positions, box_length, unique, m))[inverse]
    return kappa * G / (d * (m + 1))


# ----------------------------------------------------------------------------- series


@dataclass
class LocalPressureSeries:
    """Cluster samples of every ladder step of one series (layout: docs/contracts.md).

    ``attrs``: d, N, seed, kappa, m, n_clusters, reference_k (the file's root attributes)
    and, once read from a file, ``provenance``; ``path`` is the file it was read from.
    """

    table: pd.DataFrame  # one row per step, sorted by P: k, P, m, kappa, n_clusters, mean_pi
    pi: dict[int, np.ndarray]  # k -> local pressures
    centers: dict[int, np.ndarray]  # k -> seeding particle of each sample
    attrs: dict = field(default_factory=dict)
    path: Path | None = None

    @property
    def pressures(self) -> np.ndarray:
        return self.table["P"].to_numpy()

    @property
    def kappa(self) -> float:
        return float(self.attrs["kappa"])

    def samples(self, k: int) -> np.ndarray:
        return self.pi[int(k)]


def step_seed(seed: int, k: int) -> np.random.Generator:
    """Independent, reproducible stream per (series seed, ladder step)."""
    return np.random.default_rng([int(seed), int(k) + 2**20])


def sample_series(
    steps: Iterable[tuple[int, float]],
    packing: Callable[[int], tuple[np.ndarray, np.ndarray, float]],
    m: int,
    n_clusters: int,
    seed: int,
    reference_k: int | None = None,
    extra: Mapping[int, Mapping] | None = None,
) -> LocalPressureSeries:
    """Local pressures of every step (k, P) of a series; ``packing(k)`` returns one packing.

    kappa is the packing fraction of step ``reference_k`` (the step nearest to it when
    absent; None: the scene's ``localpressure.reference_k``); clusters are drawn afresh
    for every step from a stream seeded by (seed, k).
    """
    if reference_k is None:
        reference_k = default("localpressure.reference_k")
    steps = sorted(((int(k), float(P)) for k, P in steps), key=lambda s: s[1])
    if not steps:
        raise ValueError("the packing series has no steps")
    if m < 1:
        raise ValueError(f"m={m}: expected at least 1 neighbour per cluster")
    if n_clusters < 1:
        raise ValueError(f"n_clusters={n_clusters}: expected at least 1")
    ks = np.array([k for k, _ in steps])
    ref = int(ks[np.argmin(np.abs(ks - reference_k))])
    positions, diameters, box = packing(ref)
    n, d = np.shape(positions)
    if m > n - 1:
        raise ValueError(f"m={m} neighbours per cluster: expected m <= N - 1 = {n - 1}")
    kappa = packing_fraction(diameters, box, d)
    rows, pis, cents = [], {}, {}
    for k, P in steps:
        positions, diameters, box = packing(k)
        centers = draw_centers(n, n_clusters, step_seed(seed, k))
        pi = local_pressures(positions, diameters, box, m, kappa, centers)
        pis[k], cents[k] = pi, centers
        row = {
            "k": k,
            "P": P,
            "m": m,
            "kappa": kappa,
            "n_clusters": n_clusters,
            "mean_pi": float(pi.mean()),
            "phi": packing_fraction(diameters, box, d),
        }
        if extra and k in extra:
            row.update({key: extra[k][key] for key in ("delta_z",) if key in extra[k]})
        rows.append(row)
    attrs = {
        "kappa": kappa,
        "m": m,
        "d": d,
        "N": n,
        "seed": int(seed),
        "reference_k": ref,
        "n_clusters": n_clusters,
    }
    return LocalPressureSeries(pd.DataFrame(rows), pis, cents, attrs)


def sample_packings_series(
    path, m: int, n_clusters: int, seed: int | None = None, reference_k: int | None = None
) -> LocalPressureSeries:
    """Local pressures of a packings series file (read with jamming.packings.load_series).

    ``seed`` None: the series' own seed; ``reference_k`` None: the scene's default.
    """
    series = load_series(path)
    table = series.table
    if seed is None:
        if "seed" not in series.attrs:
            raise ValueError(f"{path}: no 'seed' attribute to seed the cluster draws; give seed")
        seed = int(series.attrs["seed"])
    extra = {
        int(r["k"]): {"delta_z": int(r["delta_z"])}
        for _, r in table.iterrows()
        if "delta_z" in table.columns
    }
    result = sample_series(
        zip(table["k"], table["P"]), series.packing, m, n_clusters, seed, reference_k, extra
    )
    for key in ("d", "N"):
        if key in series.attrs and int(series.attrs[key]) != result.attrs[key]:
            raise ValueError(
                f"{path}: attribute {key}={series.attrs[key]} does not match the"
                f" packings ({key}={result.attrs[key]})"
            )
    return result


def write_samples(path, series: LocalPressureSeries, record: Mapping[str, str]) -> None:
    """Write a localpressure_series HDF5 file atomically (layout: docs/contracts.md)."""
    with hdf5_atomic(path, KIND, record) as f:
        for key, value in series.attrs.items():
            if key != "provenance":  # the record given here is this file's provenance
                f.attrs[key] = value
        steps = f.create_group("steps")
        for _, row in series.table.iterrows():
            k = int(row["k"])
            grp = steps.create_group(step_name(k))
            grp.create_dataset("pi", data=series.pi[k])
            grp.create_dataset("centers", data=series.centers[k])
            for key, value in row.items():
                grp.attrs[key] = value
        table = series.table.to_records(index=False)
        f.create_dataset("table", data=np.asarray(table))


def load_samples(path) -> LocalPressureSeries:
    """Read a localpressure_series file; FileFormatError for a foreign or broken file.

    ``.attrs`` holds the root attributes (d, N, seed, kappa, m, n_clusters, reference_k)
    and ``provenance`` (the record the file was written with).
    """
    path = Path(path)
    with open_hdf5(path, KIND) as f:
        attrs = {
            k: (v.item() if isinstance(v, np.generic) else v)
            for k, v in f.attrs.items()
            if k != "jamming_kind" and not k.startswith(PROVENANCE_PREFIX)
        }
        attrs["provenance"] = read_hdf5_provenance(f)
        table = pd.DataFrame(np.asarray(f["table"][()]))
        pis, cents = {}, {}
        for grp in f["steps"].values():
            k = int(grp.attrs["k"])
            pis[k] = np.asarray(grp["pi"][()], dtype=np.float64)
            cents[k] = np.asarray(grp["centers"][()], dtype=np.int64)
    table = table.sort_values("P", kind="stable").reset_index(drop=True)
    return LocalPressureSeries(table, pis, cents, attrs, path)
