"""Scene configuration: defaults from the schema, and every kind of bad value refused."""

from __future__ import annotations

import copy
import subprocess

import pytest
import yaml

from jamming.config import ConfigError, load_scene, validate_scene
from jamming.constants import base_box_length, base_diameters, unit_ball_volume

MINIMAL = {"systems": [{"d": 3, "N": 64}]}


def test_defaults_are_filled_in():
    full = validate_scene(MINIMAL)
    assert full["packing"]["P_start"] == 1e-2
    assert full["packing"]["n_per_decade"] == 100
    assert full["packing"]["P_tolerance"] == 1e-5
    assert full["localpressure"]["m"] == 50
    assert full["seeds"] == [0, 1, 2, 3]
    assert full["figures"]["main_system"] == {"d": 3, "N": 64}


@pytest.mark.parametrize("path", ["config.yaml", "configs/ci.yaml", "configs/paper.yaml"])
def test_every_scene_is_valid(repo, path):
    full = load_scene(repo / path)
    assert full["systems"]


def test_paper_scene_has_the_papers_scale(repo):
    full = load_scene(repo / "configs/paper.yaml")
    assert {(s["d"], s["N"]) for s in full["systems"]} == {
        (d, n) for d in (2, 3, 4, 5) for n in (256, 1024, 4096)
    }
    assert full["packing"]["n_per_decade"] == 100
    assert full["localpressure"]["m"] == 50


def test_mean_particle_volume_closed_forms():
    import math

    from jamming.packings.potential import mean_particle_volume

    def vp(d):
        return mean_particle_volume(base_diameters(d, 256), d)

    assert vp(3) == pytest.approx(math.pi / 6, rel=1e-15)
    assert vp(4) == pytest.approx(math.pi**2 / 32, rel=1e-15)
    # 2D 50:50 of diameters 1 and 1.4: (pi/4)(1 + 1.96)/2
    assert vp(2) == pytest.approx(math.pi / 4 * 1.48, rel=1e-15)
    # Box of N particles at phi_J: N Vp / L^d = phi_J
    assert 256 * vp(5) / base_box_length(5, 256) ** 5 == pytest.approx(0.31, rel=1e-14)
    assert unit_ball_volume(2) == pytest.approx(math.pi, rel=1e-15)


def test_defaults_come_from_the_schema():
    from jamming.config import default, section_defaults

    assert default("packing.P_max") == section_defaults("packing")["P_max"]
    full = validate_scene({"systems": [{"d": 3, "N": 64}]})
    sections = (
        "packing",
        "rigidity",
        "forcevolume",
        "localpressure",
        "angoricity",
        "scaling",
        "figures",
        "figure1",
    )
    for section in sections:
        assert {k: full[section][k] for k in section_defaults(section)} == section_defaults(section)
    with pytest.raises(KeyError, match="packing.nope"):
        default("packing.nope")


def _with(**changes):
    cfg = copy.deepcopy(MINIMAL)
    for dotted, value in changes.items():
        node = cfg
        *head, last = dotted.split("__")
        for key in head:
            node = node.setdefault(key, {})
        node[last] = value
    return cfg


BAD = [
    ("d below range", {"systems": [{"d": 1, "N": 64}]}, "systems.0.d"),
    ("d above range", {"systems": [{"d": 9, "N": 64}]}, "systems.0.d"),
    ("N too small for m", _with(localpressure__m=64), "localpressure.m"),
    (
        "N too small for the box",
        {"systems": [{"d": 5, "N": 20}], "localpressure": {"m": 5}},
        "systems[0].N",
    ),
    ("negative pressure", _with(packing__P_start=-1e-2), "packing.P_start"),
    ("zero pressure", _with(packing__P_max=0), "packing.P_max"),
    ("unordered pressures", _with(packing__P_start=0.5, packing__P_max=0.1), "P_start < P_max"),
    ("n_per_decade zero", _with(packing__n_per_decade=0), "packing.n_per_decade"),
    ("unknown top-level key", _with(colour="red"), "Additional properties"),
    ("unknown nested key", _with(packing__stepz=3), "stepz"),
    ("no systems", {"seeds": [0]}, "systems"),
    ("duplicate system", {"systems": [{"d": 3, "N": 64}, {"d": 3, "N": 64}]}, "listed twice"),
    ("unknown estimator", _with(angoricity__estimators=["magic"]), "angoricity.estimators.0"),
    (
        "main system not in scene",
        _with(figures__main_system={"d": 2, "N": 64}),
        "figures.main_system",
    ),
    ("tolerance too loose", _with(packing__P_tolerance=0.5), "packing.P_tolerance"),
    (
        "basis limit below the force volume's",
        _with(rigidity__sss_max_delta_z=10),
        "forcevolume.max_delta_z=40, got 10",
    ),
    (
        "basis cap other than the force volume's",
        _with(rigidity__sss_max_per_delta_z=1),
        "'rigidity.sss_max_per_delta_z'",
    ),
    (
        "basis cap without a force-volume cap",
        _with(rigidity__sss_max_per_delta_z=2, forcevolume__max_per_delta_z=0),
        "expected 0, got 2",
    ),
    ("negative basis cap", _with(rigidity__sss_max_per_delta_z=-1), "rigidity.sss_max_per_delta_z"),
    ("rank_every zero", _with(rigidity__rank_every=0), "rigidity.rank_every"),
]


@pytest.mark.parametrize("name,cfg,expected", BAD, ids=[b[0] for b in BAD])
def test_bad_values_are_refused_with_the_key_named(name, cfg, expected):
    with pytest.raises(ConfigError) as info:
        validate_scene(cfg)
    assert expected in str(info.value)


def test_snakemake_refuses_a_bad_config_before_any_job(tmp_path, repo, snakemake_bin):
    bad = copy.deepcopy(MINIMAL)
    bad["systems"][0]["d"] = 1
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(bad))
    run = subprocess.run(
        [str(snakemake_bin), "-s", str(repo / "Snakefile"), "--configfile", str(path), "-n"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode != 0
    output = run.stdout + run.stderr
    assert "invalid configuration" in output and "systems.0.d" in output
    assert not (tmp_path / "results").exists()


def test_scaling_and_figure_commands_take_their_defaults_from_the_schema():
    from jamming.cli import build_parser
    from jamming.config import default

    parser = build_parser()
    args = parser.parse_args(
        [
            "scaling",
            "--rigidity",
            "r",
            "--forcevolume",
            "f",
            "--out",
            "s",
            "--fits-out",
            "j",
            "--entropy-out",
            "e",
        ]
    )
    assert args.min_pn2 == default("scaling.B_min_PN2")
    assert args.max_P == default("scaling.B_max_P")
    assert args.dz_min == default("scaling.fv_delta_z_min")
    assert args.dz_max == default("scaling.fv_delta_z_max")
    assert args.n_bootstrap == default("scaling.n_bootstrap")
    assert args.estimator == default("angoricity.main_estimator")
    assert args.m == default("localpressure.m")
    thinning = [
        ["thinning", "--rigidity", "r", "--forcevolume", "f", "--localpressure", "l"]
        + ["--out", "o", "--cheapest-out", "c"],
        ["thinning-proxy", "--fine", "a", "--coarse", "b"],
    ]
    for argv in thinning:
        args = parser.parse_args(argv)
        assert args.min_pn2 == default("scaling.B_min_PN2")
        assert args.max_P == default("scaling.B_max_P")
        assert parser.parse_args([*argv, "--B-max-P", "0.05"]).max_P == 0.05
    args = parser.parse_args(["figure", "fig4_constants", "--summary", "s", "--out", "o"])
    assert args.formats == default("figures.formats")
