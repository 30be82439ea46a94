"""The scenes a user runs: the default and medium scenes plan cleanly with every system,
every figure draws the paper's four dimensions, and the cost estimate of every scene runs.

- ``test_scene_dry_run``: ``snakemake -n`` of config.yaml and configs/medium.yaml plans
  one ladder, rigidity, force-volume and local-pressure job per (d, N, seed) of the
  scene, one angoricity job per (d, N), and every figure; the per-series jobs carry
  their chain's expected CPU minutes as priority, the largest system's the highest.
- ``test_every_figure_draws_four_dimensions``: a synthetic results tree with d = 2..5
  through ``jamming figure <name>`` (as the workflow calls it); each figure that shows
  systems must carry the paper's colour of every d.
- ``test_cluster_estimate_of_every_scene``: ``jamming cluster-estimate`` of each scene
  file prints a total, and the default scene's systems are the ones its comments name.
"""

from __future__ import annotations

import re
import subprocess
import types
from pathlib import Path

import numpy as np
import pytest
from conftest import job_stats
from matplotlib.colors import to_hex

from jamming import cluster, io, scaling
from jamming.config import load_scene
from jamming.constants import box_is_wide_enough, smallest_n
from jamming.figures import FIGURES, style
from jamming.testsystems import synthetic_system, write_synthetic_files

REPO = Path(__file__).resolve().parents[1]
SCENES = [
    "config.yaml",
    *sorted(str(p.relative_to(REPO)) for p in (REPO / "configs").glob("*.yaml")),
]
FOUR_D = [(2, 256), (3, 256), (4, 256), (5, 144)]


@pytest.mark.parametrize("scene", ["config.yaml", "configs/medium.yaml"])
def test_scene_dry_run(tmp_path, snakemake_bin, scene):
    config = load_scene(REPO / scene)
    systems = {(s["d"], s["N"]) for s in config["systems"]}
    assert {d for d, _ in systems} == {2, 3, 4, 5}, "every dimension of the paper"
    run = subprocess.run(
        [
            str(snakemake_bin),
            "-s",
            str(REPO / "Snakefile"),
            "-n",
            "--configfile",
            str(REPO / scene),
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    text = run.stdout + run.stderr
    counts = job_stats(text)
    n_series = len(systems) * len(config["seeds"])
    # the Figure 1 series is one more ladder unless it is one of the scene's series
    fig1 = config["figure1"]
    extra = 0 if (fig1["d"], fig1["N"]) in systems and fig1["seed"] in config["seeds"] else 1
    assert counts["packings"] == n_series + extra
    for rule in ("rigidity", "forcevolume", "localpressure"):
        assert counts[rule] == n_series, (rule, counts)
    assert counts["angoricity"] == len(systems)
    assert counts["figure"] == len(FIGURES)
    for d, n in systems:
        for seed in config["seeds"]:
            assert f"results/forcevolume/d{d}/N{n}/seed{seed}.csv" in text
    # the longest per-series chains first: every job of a system has its chain's expected
    # CPU minutes as its priority, the same for all its stages, growing with the cost
    priority = {}
    for block in re.split(r"\n(?:local)?rule ", text)[1:]:
        rule = block.split(":", 1)[0]
        if rule in cluster.SERIES_STAGES:
            series = re.search(r"wildcards: d=(\d+), N=(\d+), seed=\d+", block)
            value = re.search(r"priority: ([\d.]+)", block)
            assert value, f"a {rule} job without a priority"
            system = (int(series.group(1)), int(series.group(2)))
            priority.setdefault(system, set()).add(float(value.group(1)))
    assert systems <= set(priority), priority
    assert all(len(values) == 1 for values in priority.values()), priority
    chain = {system: values.pop() for system, values in priority.items()}
    biggest = max(systems, key=lambda s: s[0] * s[1])
    assert max(systems, key=chain.get) == biggest, chain
    assert min(chain.values()) > 0, chain


# ------------------------------------------------------------------- four dimensions


@pytest.fixture(scope="module")
def four_d(tmp_path_factory):
    """A results tree in the stages' layouts for d = 2..5, and the scaling outputs."""
    root = tmp_path_factory.mktemp("four_d")
    rng = np.random.default_rng(11)
    systems = [
        synthetic_system(d=d, N=n, n_series=3, noise_lv=0.4, noise_dz=1.0, integer_dz=True, rng=rng)
        for d, n in FOUR_D
    ]
    files = write_synthetic_files(root, systems, fit_extra={"fit_P_min": None, "fit_P_max": 1e-2})
    table, record, curves = scaling.summarize(
        systems, scaling.FitOptions.from_config(n_bootstrap=10)
    )
    tables = root / "tables"
    paths = [tables / n for n in ("summary.csv", "summary_fits.json", "entropy_comparison.csv")]
    scaling.write_summary(table, record, curves, *paths, io.provenance(None))
    return types.SimpleNamespace(files=files, summary=paths[0], fits=paths[1], entropy=paths[2])


def _colours(fig) -> set[str]:
    """Every colour a figure's lines, markers and collections carry, as hex."""
    from matplotlib.collections import Collection
    from matplotlib.lines import Line2D

    found = set()
    for artist in fig.findobj():
        if isinstance(artist, Line2D):
            for c in (
                artist.get_color(),
                artist.get_markerfacecolor(),
                artist.get_markeredgecolor(),
            ):
                try:
                    found.add(to_hex(c))
                except ValueError:
                    pass
        elif isinstance(artist, Collection):
            for c in (*artist.get_facecolors(), *artist.get_edgecolors()):
                found.add(to_hex(c))
    return found


def test_every_figure_draws_four_dimensions(four_d, tmp_path, monkeypatch):
    from jamming.cli import main

    monkeypatch.setattr("jamming.rigidity.load_rigidity", four_d.files.load_rigidity)
    drawn = {}
    save = style.save

    def keep(fig, stem, formats=("pdf", "png"), record=None):
        drawn[Path(stem).name] = _colours(fig)
        return save(fig, stem, formats, record)

    monkeypatch.setattr(style, "save", keep)
    summary = ["--summary", str(four_d.summary)]
    inputs = {
        "fig2_force_volume": ["--forcevolume", *map(str, four_d.files.forcevolume), *summary]
        + ["--d", "3", "--N", "256"],
        "fig3_angoricity": ["--angoricity", *map(str, four_d.files.angoricity), *summary],
        "fig4_constants": summary,
        "delta_z_collapse": ["--rigidity", *map(str, four_d.files.rigidity), *summary]
        + ["--fits", str(four_d.fits)],
        "entropy_comparison": ["--entropy", str(four_d.entropy), *summary],
    }
    assert set(inputs) | {"fig1_method"} == set(FIGURES)
    for name, options in inputs.items():
        assert main(["figure", name, *options, "--out", str(tmp_path / name)]) == 0, name
        assert (tmp_path / f"{name}.png").stat().st_size > 2000
    want = {style.COLORS[d] for d, _ in FOUR_D}
    # Fig. 2 is the main system (d = 3) with its insets over every system.
    for name in ("fig3_angoricity", "fig4_constants", "delta_z_collapse", "entropy_comparison"):
        assert want <= drawn[name], (name, want - drawn[name])
    assert style.COLORS[3] in drawn["fig2_force_volume"]


# ------------------------------------------------------------------- cost estimates


@pytest.mark.parametrize("scene", [*SCENES, "tests/cluster/cost_validation.yaml"])
def test_cluster_estimate_of_every_scene(scene, capsys, tmp_path):
    from jamming.cli import main

    assert main(["cluster-estimate", str(REPO / scene), "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    total = re.search(r"^total\s+(\d+)\s+([\d.]+)", text, re.M)
    assert total and float(total.group(2)) > 0, text
    # the per-system table sums to the same total
    name = load_scene(REPO / scene)["scene"]
    table = io.read_csv(tmp_path / f"cost_estimate_{name}.csv", "benchmark")
    frame = table[0] if isinstance(table, tuple) else table.table
    # the stages' rows sum to the total, and so do the big rows and the rest
    stages = frame[frame["stage"].str.endswith("(all)")]
    whole = float(frame[frame["stage"] == "total"]["core_hours"].iloc[0])
    assert whole == pytest.approx(stages["core_hours"].sum(), rel=1e-9)
    parts = frame[~frame["stage"].str.endswith("(all)") & (frame["stage"] != "total")]
    assert whole == pytest.approx(parts["core_hours"].sum(), rel=1e-9)
    assert float(total.group(2)) == pytest.approx(whole, abs=0.006)


def test_default_scene_d5_is_the_smallest_n_allowed_up_to_p_max():
    """d = 5 at N = 144: the box stays wider than two diameters at the top of the
    ladder, where the particles have grown (N = 128, which the start box allows, failed
    at its last step and is refused now)."""
    config = load_scene(REPO / "config.yaml")
    n5 = [s["N"] for s in config["systems"] if s["d"] == 5]
    P_max = config["packing"]["P_max"]
    assert n5 == [144]
    assert box_is_wide_enough(5, 128) and not box_is_wide_enough(5, 128, P_max)
    assert n5[0] >= smallest_n(5, P_max) > 128


# ------------------------------------------------------------------- the claims block


def test_slope_in_ln_n_against_closed_forms():
    from jamming.docs_claims import slope_in_ln_n

    # two points: the slope through them and the propagated error of their difference
    slope, err = slope_in_ln_n([256, 1024], [1.0, 2.0], [0.1, 0.1])
    assert slope == pytest.approx(1 / np.log(4))
    assert err == pytest.approx(np.hypot(0.1, 0.1) / np.log(4))
    # three points on a line: the line, whatever the weights
    slope, _ = slope_in_ln_n([256, 1024, 4096], 3 + 0.5 * np.log([256, 1024, 4096]), [1, 2, 3])
    assert slope == pytest.approx(0.5)
    # one N, or no usable error: no slope
    assert all(np.isnan(slope_in_ln_n([256, 256], [1.0, 2.0], [0.1, 0.1])))
    assert all(np.isnan(slope_in_ln_n([256, 1024], [1.0, 2.0], [0.1, np.nan])))


def test_claims_block_of_a_four_dimension_summary(four_d):
    from jamming import docs_pages

    body, shown = docs_pages.render("claims", four_d.summary.parents[1])
    assert shown == "results/tables/summary.csv"
    table = scaling.load_summary(four_d.summary).table
    for d, _ in FOUR_D:
        row = table[table.d == d].iloc[0]
        b = docs_pages.format_value(row.B_d, row.B_d_err)
        assert f"| {d} | {b} |" in body
    # one N per d: no slope in ln N, said so
    assert body.count("(one N)") == 2 * len(FOUR_D)
    # the trend across d at each d's smallest N has three steps per constant
    assert body.count("(each d at its smallest N)") == 2 * (len(FOUR_D) - 1)
    assert body.rstrip().endswith("UTC)._")


def test_run_block_names_the_scene_or_says_it_has_none(tmp_path):
    import pandas as pd

    from jamming import docs_pages

    frame = pd.DataFrame(
        [{"scene": "default", "date_utc": "2026-12-15 12:00", "commit": "abcdef123", "cores": 2,
          "wall_s": 900.0, "cpu_s": 1500.0, "jobs": 77, "note": "shared"}]
    )  # fmt: skip
    io.write_csv(tmp_path / "benchmarks/scene_runs.csv", frame, "benchmark", io.provenance(None))
    body, _ = docs_pages.render("run:default", tmp_path)
    assert (
        "| default | 2026-12-15 12:00 | abcdef1 | 2 | 15.0 min | 25.0 min | 77 | shared |" in body
    )
    body, _ = docs_pages.render("run:medium", tmp_path)
    assert body.startswith("(no run of scene 'medium'")
