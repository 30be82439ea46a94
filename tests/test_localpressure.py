"""Local pressures: identities on the Goodrich reference packings, brute-force
references for the neighbour search and the force moments, invariances, file layout."""

from __future__ import annotations

import h5py
import numpy as np
import pandas as pd
import pytest
from conftest import GOODRICH_FILES as FILES

from jamming import io
from jamming.localpressure import (
    KIND,
    cluster_force_moments,
    cluster_members,
    draw_centers,
    load_samples,
    local_pressures,
    particle_force_moments,
    sample_series,
    write_samples,
)
from jamming.packings.potential import mean_particle_volume, packing_fraction
from jamming.packings.space import minimum_image


def arrays(goodrich, name, i):
    """(positions, diameters, box_length, O'Hern pressure) of a reference packing."""
    packing = goodrich(name, i)
    return packing.positions, packing.diameters, packing.box_length, packing.pressure_ohern


def brute_force_moments(pos, diam, L):
    """g_i from an all-pairs double loop (no KD-tree, no bincount)."""
    n = len(pos)
    g = np.zeros(n)
    for i in range(n):
        sep = minimum_image(pos - pos[i], L)
        r = np.sqrt((sep**2).sum(axis=1))
        s = 0.5 * (diam + diam[i])
        touch = (r < s) & (np.arange(n) != i)
        f = (2 / s[touch]) * (1 - r[touch] / s[touch])
        g[i] = 0.5 * np.sum(f * r[touch])
    return g


def brute_force_members(pos, L, centers, m):
    out = []
    for c in centers:
        sep = minimum_image(pos - pos[c], L)
        out.append(np.argsort((sep**2).sum(axis=1), kind="stable")[: m + 1])
    return np.array(out)


@pytest.mark.parametrize("name", FILES)
def test_sum_of_force_moments_is_the_reference_pressure(goodrich, name):
    """sum_i g_i = sum over contacts f r, so P = Vp sum g / (d V) = 2 Vp p_OHern
    (docs/science.md section 1)."""
    for i in range(10):
        pos, diam, L, p_ohern = arrays(goodrich, name, i)
        d = pos.shape[1]
        g = particle_force_moments(pos, diam, L)
        assert np.all(g >= 0)
        assert g.sum() / (d * L**d) == pytest.approx(2 * p_ohern, rel=1e-12)


@pytest.mark.parametrize("name", FILES[1:3])
def test_force_moments_and_members_match_brute_force(goodrich, name):
    pos, diam, L, _ = arrays(goodrich, name, 3)
    # Positions outside the box and shifted by whole box lengths: same packing.
    pos = pos + L * np.random.default_rng(0).integers(-2, 3, pos.shape)
    np.testing.assert_allclose(
        particle_force_moments(pos, diam, L),
        brute_force_moments(pos, diam, L),
        rtol=1e-12,
        atol=1e-15,
    )
    centers = np.arange(len(pos))
    for m in (1, 8, 20):
        got = cluster_members(pos, L, centers, m)
        ref = brute_force_members(pos, L, centers, m)
        assert np.all(got[:, 0] == centers)
        assert all(set(a) == set(b) for a, b in zip(got, ref))


@pytest.mark.parametrize("name", FILES)
def test_whole_system_cluster_gives_the_global_pressure(goodrich, name):
    """m = N - 1: every cluster is the packing, and with kappa = phi, Pi = P exactly."""
    pos, diam, L, p_ohern = arrays(goodrich, name, 0)
    n, d = pos.shape
    kappa = packing_fraction(diam, L, d)
    pi = local_pressures(pos, diam, L, n - 1, kappa, np.arange(0, n, 7))
    P_paper = 2 * mean_particle_volume(diam, d) * p_ohern
    np.testing.assert_allclose(pi, P_paper, rtol=1e-12)


def test_mean_local_pressure_over_all_centres(goodrich):
    """Every particle as a centre: sum_c G_c = sum_i g_i * (clusters containing i)."""
    pos, diam, L, p_ohern = arrays(goodrich, FILES[3], 2)
    n, d = pos.shape
    m = 20
    g = particle_force_moments(pos, diam, L)
    members = cluster_members(pos, L, np.arange(n), m)
    G = cluster_force_moments(g, members)
    indegree = np.bincount(members.ravel(), minlength=n)
    assert G.sum() == pytest.approx(np.dot(g, indegree), rel=1e-12)
    # <Pi> = P up to the variation of how many clusters hold each particle.
    kappa = packing_fraction(diam, L, d)
    pi = local_pressures(pos, diam, L, m, kappa, np.arange(n))
    P_paper = 2 * mean_particle_volume(diam, d) * p_ohern
    assert pi.mean() == pytest.approx(P_paper, rel=0.1)


def test_invariances_translation_relabelling_and_length_unit(goodrich):
    pos, diam, L, _ = arrays(goodrich, FILES[2], 5)
    n, d = pos.shape
    centers = np.arange(0, n, 3)
    base = local_pressures(pos, diam, L, 12, 0.6, centers)
    shifted = local_pressures(pos + np.array([0.3, -1.7, 2.2]), diam, L, 12, 0.6, centers)
    np.testing.assert_allclose(shifted, base, rtol=1e-12)
    perm = np.random.default_rng(1).permutation(n)
    inverse = np.argsort(perm)
    relabelled = local_pressures(pos[perm], diam[perm], L, 12, 0.6, inverse[centers])
    np.testing.assert_allclose(relabelled, base, rtol=1e-12)
    # f r is dimensionless: the length unit drops out.
    scaled = local_pressures(3.7 * pos, 3.7 * diam, 3.7 * L, 12, 0.6, centers)
    np.testing.assert_allclose(scaled, base, rtol=1e-10)


def test_bad_input_is_refused(goodrich):
    pos, diam, L, _ = arrays(goodrich, FILES[0], 0)
    n = len(pos)
    with pytest.raises(ValueError, match="m=64"):
        local_pressures(pos, diam, L, n, 0.8, np.arange(3))
    with pytest.raises(ValueError, match="centers"):
        local_pressures(pos, diam, L, 5, 0.8, np.array([0, n]))
    with pytest.raises(ValueError, match="kappa"):
        local_pressures(pos, diam, L, 5, -1.0, np.arange(3))
    with pytest.raises(ValueError, match="n_clusters"):
        draw_centers(n, 0, np.random.default_rng(0))


def test_draw_centers_distinct_up_to_N():
    rng = np.random.default_rng(2)
    c = draw_centers(100, 100, rng)
    assert np.array_equal(c, np.arange(100))
    c = draw_centers(100, 250, rng)
    assert c.size == 250 and c.min() >= 0 and c.max() < 100


class Ladder:
    """A series of the Goodrich packings standing in for ladder steps."""

    def __init__(self, goodrich, name, ks):
        self.ks = list(ks)
        self.steps = {k: arrays(goodrich, name, i) for i, k in enumerate(self.ks)}

    def packing(self, k):
        pos, diam, L, _ = self.steps[k]
        return pos, diam, L

    def P(self, k):
        pos, diam, L, p = self.steps[k]
        return 2 * mean_particle_volume(diam, pos.shape[1]) * p


def test_sample_series_one_kappa_recorded_centres_reproducible(goodrich, tmp_path):
    lad = Ladder(goodrich, FILES[3], [-2, -1, 0, 1])
    steps = [(k, lad.P(k)) for k in lad.ks]
    a = sample_series(steps, lad.packing, m=10, n_clusters=50, seed=7)
    b = sample_series(steps, lad.packing, m=10, n_clusters=50, seed=7)
    pos0, diam0, L0 = lad.packing(0)
    kappa = packing_fraction(diam0, L0, 3)
    assert a.kappa == kappa and np.all(a.table["kappa"] == kappa)
    for k in lad.ks:
        np.testing.assert_array_equal(a.samples(k), b.samples(k))
        pos, diam, L = lad.packing(k)
        np.testing.assert_allclose(
            a.samples(k), local_pressures(pos, diam, L, 10, kappa, a.centers[k]), rtol=1e-14
        )
        assert len(np.unique(a.centers[k])) == 50
    assert not np.array_equal(a.centers[-2], a.centers[-1])  # fresh clusters every step
    c = sample_series(steps, lad.packing, m=10, n_clusters=50, seed=8)
    assert not np.array_equal(a.centers[0], c.centers[0])
    path = tmp_path / "lp.h5"
    write_samples(path, a, io.provenance("abc", 7))
    back = load_samples(path)
    assert back.kappa == kappa and back.attrs["m"] == 10 and back.attrs["d"] == 3
    # What the file is about is in its root attributes; provenance apart; the path kept.
    assert back.attrs["N"] == 128 and back.attrs["seed"] == 7 and back.path == path
    assert back.attrs["provenance"]["config_hash"] == "abc" and "jamming_kind" not in back.attrs
    assert back.attrs["reference_k"] == 0 and back.attrs["n_clusters"] == 50
    assert list(back.table["k"]) == list(a.table["k"]) and np.all(np.diff(back.pressures) >= 0)
    for k in lad.ks:
        np.testing.assert_array_equal(back.samples(k), a.samples(k))
        np.testing.assert_array_equal(back.centers[k], a.centers[k])
    with pytest.raises(io.FileFormatError, match="localpressure_series"):
        with io.hdf5_atomic(tmp_path / "other.h5", "packings_series", io.provenance()) as f:
            f.attrs["x"] = 1
        load_samples(tmp_path / "other.h5")


def test_sample_series_refuses_bad_settings(goodrich):
    lad = Ladder(goodrich, FILES[0], [0])
    with pytest.raises(ValueError, match="m=64"):
        sample_series([(0, 1e-3)], lad.packing, m=64, n_clusters=10, seed=0)
    with pytest.raises(ValueError, match="no steps"):
        sample_series([], lad.packing, m=5, n_clusters=10, seed=0)


def write_packings_series(path, lad, d, n):
    """A packings series file in the docs/contracts.md layout (the fields that the
    local-pressure stage reads), for the command line."""
    from jamming.packings.series import KIND as PACKINGS_KIND
    from jamming.packings.series import step_name

    rows = []
    with io.hdf5_atomic(path, PACKINGS_KIND, io.provenance("cfg", 3)) as f:
        for key, value in {
            "d": d,
            "N": n,
            "seed": 3,
            "convention": "paper",
            "P_start": 1e-2,
            "n_per_decade": 10,
            "complete": True,
        }.items():
            f.attrs[key] = value
        steps = f.create_group("steps")
        for k in lad.ks:
            pos, diam, L = lad.packing(k)
            g = steps.create_group(step_name(k))
            g.create_dataset("positions", data=pos)
            g.create_dataset("positions_lo", data=np.zeros_like(pos))
            g.create_dataset("diameters", data=diam)
            row = {"k": k, "box_length": L, "P": lad.P(k), "delta_z": 5}
            for key, value in row.items():
                g.attrs[key] = value
            rows.append(row)
        f.create_dataset("table", data=pd.DataFrame(rows).to_records(index=False))


def test_cli_localpressure_end_to_end(goodrich, tmp_path):
    from jamming.cli import main

    lad = Ladder(goodrich, FILES[2], [-1, 0, 1])
    src = tmp_path / "seed3.h5"
    write_packings_series(src, lad, 3, 128)
    out = tmp_path / "lp" / "seed3.h5"
    rc = main(
        [
            "localpressure",
            "--input",
            str(src),
            "--output",
            str(out),
            "--m",
            "12",
            "--n-clusters",
            "40",
            "--config-hash",
            "cfg",
        ]
    )
    assert rc == 0
    lp = load_samples(out)
    with h5py.File(out) as f:
        assert f.attrs["jamming_kind"] == KIND and f.attrs["provenance_config_hash"] == "cfg"
        assert f.attrs["provenance_seed"] == "3" and "steps/k+0000/pi" in f
    assert len(lp.table) == 3 and lp.attrs["seed"] == 3 and lp.attrs["N"] == 128
    assert lp.kappa == pytest.approx(packing_fraction(lad.packing(0)[1], lad.packing(0)[2], 3))
    assert set(lp.table["delta_z"]) == {5}
    assert main(["localpressure", "--input", str(src), "--output", str(out), "--m", "0"]) == 2
    assert (
        main(["localpressure", "--input", str(tmp_path / "missing.h5"), "--output", str(out)]) == 2
    )


def test_defaults_come_from_the_schema(goodrich):
    """The command line and sample_series take their defaults from the scene schema."""
    import argparse

    from jamming.commands import localpressure as command
    from jamming.config import default

    parser = argparse.ArgumentParser()
    command.register(parser.add_subparsers())
    args = parser.parse_args(["localpressure", "--input", "a.h5", "--output", "b.h5"])
    assert args.m == default("localpressure.m")
    assert args.n_clusters == default("localpressure.n_clusters")
    assert args.reference_k == default("localpressure.reference_k")
    lad = Ladder(goodrich, FILES[3], [-1, 0, 1])
    steps = [(k, lad.P(k)) for k in lad.ks]
    implicit = sample_series(steps, lad.packing, m=5, n_clusters=20, seed=1)
    explicit = sample_series(
        steps,
        lad.packing,
        m=5,
        n_clusters=20,
        seed=1,
        reference_k=default("localpressure.reference_k"),
    )
    assert implicit.attrs == explicit.attrs
