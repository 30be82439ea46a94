"""Figures: the geometry of Figure 1 against closed forms; every figure drawn from files."""

from __future__ import annotations

import math
import types

import numpy as np
import pandas as pd
import pytest

from jamming import io, scaling
from jamming.figures import (
    FIGURES,
    delta_z_collapse,
    entropy_comparison,
    fig1_method,
    fig2_force_volume,
    fig3_angoricity,
    fig4_constants,
    style,
)
from jamming.testsystems import synthetic_system, write_synthetic_files

# ----------------------------------------------------------------- Figure 1 geometry


def rows_at(angles, weights=None):
    w = np.ones(len(angles)) if weights is None else np.asarray(weights)
    return np.stack([np.cos(angles), np.sin(angles)], axis=1) * w[:, None]


def test_wedge_closed_form():
    psi = np.array([0.1, 0.5, -0.3, 0.2, 0.45])
    F = rows_at(psi, [1.0, 0.3, 2.0, 0.7, 1.1])
    w = fig1_method.allowed_wedge(F)
    # allowed phi in [max psi - pi/2, min psi + pi/2]: theta = pi - (max - min)
    assert w.theta == pytest.approx(math.pi - 0.8, abs=1e-12)
    # each end zeroes the contact that bounds it, and keeps every other force positive
    for lam, q in ((w.lam_low, w.zero_low), (w.lam_high, w.zero_high)):
        f = F @ lam
        assert abs(f[q]) < 1e-12
        assert np.all(np.delete(f, q) > 0)
    assert {w.zero_low, w.zero_high} == {1, 2}
    # rotating the basis by an orthogonal map leaves theta unchanged
    c, s = math.cos(1.1), math.sin(1.1)
    assert fig1_method.allowed_wedge(F @ np.array([[c, -s], [s, c]])).theta == pytest.approx(
        w.theta, abs=1e-12
    )


def test_wedge_matches_grid_count_on_random_sss():
    rng = np.random.default_rng(3)
    # a random 2-dim subspace containing a positive vector, orthonormalised
    pos = rng.uniform(0.5, 1.5, 12)
    other = rng.standard_normal(12)
    F, _ = np.linalg.qr(np.stack([pos, other], axis=1))
    w = fig1_method.allowed_wedge(F)
    phi = np.linspace(0, 2 * math.pi, 200001)[:-1]
    frac = np.mean(np.all(F @ np.stack([np.cos(phi), np.sin(phi)]) >= 0, axis=0))
    assert w.theta == pytest.approx(2 * math.pi * frac, abs=1e-4)


def test_wedge_failure_modes():
    with pytest.raises(ValueError, match="2 columns"):
        fig1_method.allowed_wedge(np.ones((5, 3)))
    # rows in every direction: no allowed combination
    with pytest.raises(ValueError, match="V_f = 0"):
        fig1_method.allowed_wedge(rows_at(np.linspace(0, 2 * math.pi, 7)[:-1]))


def test_pick_step():
    table = pd.DataFrame(
        {"k": [-2, -1, 0, 1], "P": [1e-4, 1e-3, 1e-2, 1e-1], "delta_z": [0, 1, 1, 3]}
    )
    assert fig1_method.pick_step(table) == 0
    with pytest.raises(ValueError, match="no ladder step with Delta Z = 1"):
        fig1_method.pick_step(table[table.delta_z != 1])


def tiny_packing():
    """A small periodic 2D arrangement with a contact list (geometry only)."""
    rng = np.random.default_rng(1)
    L = 4.0
    x = np.array(
        [[i + 0.5, j + 0.5] for i in range(4) for j in range(4)]
    ) + 0.05 * rng.standard_normal((16, 2))
    dia = np.where(np.arange(16) % 2 == 0, 1.0, 1.0)
    pairs = []
    for i in range(16):
        for j in range(i + 1, 16):
            r = x[j] - x[i]
            r -= L * np.round(r / L)
            if np.linalg.norm(r) < 1.1:
                pairs.append((i, j))
    return x, dia, L, np.array(pairs)


def test_plot_method_draws_and_saves(tmp_path):
    x, dia, L, pairs = tiny_packing()
    rng = np.random.default_rng(0)
    F, _ = np.linalg.qr(
        np.stack([rng.uniform(0.5, 1.5, len(pairs)), rng.standard_normal(len(pairs))], axis=1)
    )
    fig, wedge = fig1_method.plot_method(x, dia, L, pairs, F)
    assert len(fig.axes) == 5
    # an extremal panel draws one contact as zero (dashed collection)
    extremal = fig.axes[3]
    assert len(extremal.collections) == 2
    paths = style.save(fig, tmp_path / "fig1", ["pdf", "png"])
    assert all(p.stat().st_size > 1000 for p in paths)


def test_fig1_make_needs_delta_z_one(tmp_path, monkeypatch):
    table = pd.DataFrame({"k": [0, 1], "P": [1e-2, 1e-1], "delta_z": [2, 3]})
    fake = lambda path: types.SimpleNamespace(table=table, attrs={"d": 2}, packing=None)  # noqa: E731
    monkeypatch.setattr("jamming.packings.load_series", fake)
    with pytest.raises(ValueError, match="Delta Z = 1"):
        fig1_method.make(tmp_path / "x.h5", tmp_path / "fig1")


# ----------------------------------------------------------------- style


def test_style_paper_conventions():
    assert style.color(2) == "#d62728" and style.color(5) == "#2ca02c"
    assert [style.marker(n) for n in (256, 1024, 4096)] == ["o", "s", "^"]
    assert len({style.marker(n) for n in (32, 64, 128, 256, 512, 1024, 2048, 4096)}) == 8
    with pytest.raises(ValueError, match="format"):
        style.save(style.figure(), "/tmp/x", ["svg"])


# ----------------------------------------------------------------- figures from files


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A results tree in the stages' layouts for three systems, and the scaling outputs."""
    root = tmp_path_factory.mktemp("results")
    rng = np.random.default_rng(5)
    systems = [
        synthetic_system(d=d, N=n, n_series=3, noise_lv=0.4, noise_dz=1.0, integer_dz=True, rng=rng)
        for d, n in ((2, 64), (2, 128), (3, 128))
    ]
    files = write_synthetic_files(root, systems, fit_extra={"fit_P_min": None, "fit_P_max": 1e-2})
    table, record, curves = scaling.summarize(
        systems, scaling.FitOptions.from_config(n_bootstrap=10)
    )
    tables = root / "tables"
    scaling.write_summary(
        table,
        record,
        curves,
        tables / "summary.csv",
        tables / "summary_fits.json",
        tables / "entropy_comparison.csv",
        io.provenance(None),
    )
    return types.SimpleNamespace(
        root=root,
        fv=files.forcevolume,
        rig=files.rigidity,
        curves=files.angoricity,
        files=files,
        summary=tables / "summary.csv",
        fits=tables / "summary_fits.json",
        entropy=tables / "entropy_comparison.csv",
        systems=systems,
    )


@pytest.fixture
def rigidity_files(results, monkeypatch):
    """The synthetic rigidity series in place of jamming.rigidity.load_rigidity."""
    monkeypatch.setattr("jamming.rigidity.load_rigidity", results.files.load_rigidity)


def _check(paths):
    assert sorted(p.suffix for p in paths) == [".pdf", ".png"]
    for p in paths:
        assert p.stat().st_size > 2000


def test_fig2_from_files(results, tmp_path):
    _check(fig2_force_volume.make(results.fv, results.summary, 3, 128, tmp_path / "fig2"))
    summary = scaling.load_summary(results.summary).table
    fig = fig2_force_volume.plot_force_volume(results.systems[2].forcevolume, 3, 128, summary)
    # the fit line is log10(C gamma^dz) of the summary row
    line = [ln for ln in fig.axes[0].lines if "gamma" in str(ln.get_label())][0]
    x, y = line.get_data()
    row = summary[(summary.d == 3) & (summary.N == 128)].iloc[0]
    np.testing.assert_allclose(y, np.log10(row.C) + x * np.log10(row.gamma), rtol=1e-12)
    with pytest.raises(ValueError, match="main system d=5"):
        fig2_force_volume.make(results.fv, results.summary, 5, 128, tmp_path / "x")


def test_fig3_collapses_model_data(results, tmp_path):
    _check(fig3_angoricity.make(results.curves, results.summary, "logistic", tmp_path / "fig3"))
    sd = results.systems[0]
    s = fig3_angoricity.scaled(sd.curve, sd.angoricity_fit)
    np.testing.assert_allclose(s.y, 1 / s.x + 1 / np.sqrt(s.x), rtol=1e-10)


def test_fig4_from_files(results, tmp_path):
    _check(fig4_constants.make(results.summary, tmp_path / "fig4"))


def test_entropy_comparison_from_files(results, tmp_path):
    _check(entropy_comparison.make(results.entropy, results.summary, tmp_path / "ent"))
    with pytest.raises(ValueError, match="no entropy curves"):
        entropy_comparison.plot_entropy(
            scaling.load_entropy_curves(results.entropy).table.iloc[:0],
            scaling.load_summary(results.summary).table,
        )


def test_delta_z_collapse_from_files(results, tmp_path, rigidity_files):
    _check(delta_z_collapse.make(results.rig, results.summary, results.fits, tmp_path / "dz"))


def test_cli_figure_and_scaling(results, tmp_path, rigidity_files):
    from jamming.cli import main

    assert (
        main(
            [
                "figure",
                "fig4_constants",
                "--summary",
                str(results.summary),
                "--out",
                str(tmp_path / "f4"),
                "--formats",
                "png",
            ]
        )
        == 0
    )
    assert (tmp_path / "f4.png").exists() and not (tmp_path / "f4.pdf").exists()
    out = tmp_path / "s.csv"
    rc = main(
        [
            "scaling",
            "--rigidity",
            *map(str, results.rig),
            "--forcevolume",
            *map(str, results.fv),
            "--angoricity",
            *map(str, results.curves),
            "--n-bootstrap",
            "5",
            "--out",
            str(out),
            "--fits-out",
            str(tmp_path / "s.json"),
            "--entropy-out",
            str(tmp_path / "e.csv"),
        ]
    )
    assert rc == 0
    assert len(scaling.load_summary(out).table) == len(results.systems)
    assert (
        main(
            [
                "scaling",
                "--rigidity",
                "x",
                "--forcevolume",
                "y",
                "--n-bootstrap",
                "-1",
                "--out",
                "a",
                "--fits-out",
                "b",
                "--entropy-out",
                "c",
            ]
        )
        == 2
    )


def test_cli_figure_refuses_missing_and_foreign_inputs(results, tmp_path, capsys):
    from jamming.cli import main

    assert (
        main(
            [
                "figure",
                "fig2_force_volume",
                "--summary",
                str(results.summary),
                "--out",
                str(tmp_path / "f2"),
            ]
        )
        == 2
    )
    assert "figure fig2_force_volume needs --forcevolume --d --N" in capsys.readouterr().err
    assert (
        main(
            [
                "figure",
                "fig4_constants",
                "--summary",
                str(results.summary),
                "--fits",
                str(results.fits),
                "--out",
                str(tmp_path / "f4"),
            ]
        )
        == 2
    )
    assert "figure fig4_constants takes no --fits" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_cli_draws_every_figure_from_files(results, tmp_path, rigidity_files):
    """Each figure through `jamming figure <name>`, its inputs as options (as the workflow calls it)."""
    from jamming.cli import main

    inputs = {
        "fig2_force_volume": [
            "--forcevolume",
            *map(str, results.fv),
            "--summary",
            str(results.summary),
            "--d",
            "3",
            "--N",
            "128",
        ],
        "fig3_angoricity": [
            "--angoricity",
            *map(str, results.curves),
            "--summary",
            str(results.summary),
            "--estimator",
            "logistic",
        ],
        "fig4_constants": ["--summary", str(results.summary)],
        "delta_z_collapse": [
            "--rigidity",
            *map(str, results.rig),
            "--summary",
            str(results.summary),
            "--fits",
            str(results.fits),
        ],
        "entropy_comparison": [
            "--entropy",
            str(results.entropy),
            "--summary",
            str(results.summary),
        ],
    }
    assert set(inputs) | {"fig1_method"} == set(FIGURES)
    for name, options in inputs.items():
        assert main(["figure", name, *options, "--out", str(tmp_path / name)]) == 0, name
        _check([tmp_path / f"{name}.pdf", tmp_path / f"{name}.png"])


def test_every_figure_has_a_cli_name():
    import importlib

    from jamming.commands.figures import FILE_OPTIONS

    for name in FIGURES:
        module = importlib.import_module(f"jamming.figures.{name}")
        assert hasattr(module, "make"), name
        assert set(module.INPUTS) <= set(FILE_OPTIONS), name
        assert set(module.SETTINGS) <= {"d", "N", "estimator"}, name


def test_figures_do_not_import_each_other():
    """Shared drawing helpers live in style and insets; no figure imports another."""
    import ast
    from pathlib import Path

    import jamming.figures as package

    for path in Path(package.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
                for name in names:
                    for figure in FIGURES:
                        assert not name.endswith(f"figures.{figure}"), f"{path.name} imports {name}"


def test_wedge_equals_force_volume_stage():
    forcevolume = pytest.importorskip("jamming.forcevolume")
    rng = np.random.default_rng(11)
    F, _ = np.linalg.qr(np.stack([rng.uniform(0.2, 1.0, 20), rng.standard_normal(20)], axis=1))
    theta = fig1_method.allowed_wedge(F).theta
    assert forcevolume.force_volume(F, method="exact").value == pytest.approx(theta, rel=1e-10)


@pytest.mark.slow
def test_fig1_on_a_real_tiny_series(tmp_path):
    """The packing stage's tiny 2D series down to Delta Z = 1, then Figure 1 from it.

    Whether a 16-particle series passes through Delta Z = 1 depends on the seed (some
    stay at Delta Z = 2 down to the floor), so the first of a few seeds that does is used.
    """
    from jamming.cli import main
    from jamming.packings import load_series

    for seed in range(5):
        series = tmp_path / f"results/packings/d2/N16/seed{seed}.h5"
        assert (
            main(
                [
                    "packings",
                    "--d",
                    "2",
                    "--N",
                    "16",
                    "--seed",
                    str(seed),
                    "--out",
                    str(series),
                    "--P-max",
                    "0.0101",
                    "--n-per-decade",
                    "40",
                    "--stop-delta-z",
                    "1",
                ]
            )
            == 0
        )
        if (load_series(series).table["delta_z"] == 1).any():
            break
    else:
        pytest.fail("none of seeds 0-4 of a d=2, N=16 ladder reached Delta Z = 1")
    paths, wedge = fig1_method.make(series, tmp_path / "fig1_method")
    _check(paths)
    assert 0 < wedge.theta < math.pi


def test_saved_figures_carry_provenance(tmp_path):
    import json

    import matplotlib.pyplot as plt
    from PIL import Image

    from jamming import __version__
    from jamming.figures import style
    from jamming.io import provenance

    fig = plt.figure()
    fig.add_subplot().plot([0, 1], [0, 1])
    png, pdf = style.save(
        fig, tmp_path / "p", formats=("png", "pdf"), record=provenance("cafe", seed=3)
    )[0:2]
    record = json.loads(Image.open(png).text["jamming_provenance"])
    assert record["package_version"] == __version__
    assert record["config_hash"] == "cafe" and record["seed"] == "3"
    assert b"cafe" in pdf.read_bytes()


def test_legend_labels_are_integers_when_the_table_holds_floats():
    """A summary read with pandas may give d and N as floats: "d=2", never "d=2.0"."""
    from jamming.figures.style import legend_handles

    labels = [h.get_label() for h in legend_handles([(2.0, 256.0), (5.0, 144.0)])]
    assert labels == ["$d=2$", "$d=5$", "$N=144$", "$N=256$"]
