"""Config values that pass JSON Schema but would fail a job later are refused by key.

JSON Schema lets NaN and infinity pass every numeric bound and takes 1.0 as an
integer; PyYAML reads ``1e-2`` (no decimal point) as a string. Each case here once
got through validation and broke later (while the job graph was built, or in a job).
"""

import math

import pytest
import yaml

from jamming.config import ConfigError, validate_scene
from jamming.constants import box_is_wide_enough, smallest_n

BASE = {"systems": [{"d": 3, "N": 64}]}


def _scene(**sections):
    cfg = {"systems": [dict(s) for s in BASE["systems"]]}
    cfg.update(sections)
    return cfg


def test_yaml_floats_without_a_decimal_point_are_numbers():
    raw = yaml.safe_load("packing: {P_start: 1e-2, P_max: 3e-1}\nsystems: [{d: 3, N: 64}]\n")
    assert raw["packing"]["P_start"] == "1e-2"  # what PyYAML does
    full = validate_scene(raw)
    assert full["packing"]["P_start"] == 0.01 and full["packing"]["P_max"] == 0.3


def test_a_string_that_is_not_a_number_is_refused_with_how_to_write_it():
    with pytest.raises(ConfigError, match=r"packing\.P_start.*1\.0e-2"):
        validate_scene(_scene(packing={"P_start": "ten"}))


@pytest.mark.parametrize(
    "section,key",
    [
        ("packing", "P_max"),
        ("packing", "isostatic_decades"),
        ("packing", "P_min"),
        ("packing", "P_tolerance"),
        ("packing", "residual_tolerance"),
        ("scaling", "B_min_PN2"),
        ("scaling", "B_max_P"),
        ("forcevolume", "exact_time_budget"),
        ("angoricity", "fit_P_max"),
    ],
)
@pytest.mark.parametrize("value", [math.inf, math.nan])
def test_non_finite_numbers_are_refused(section, key, value):
    with pytest.raises(ConfigError, match=rf"'{section}\.{key}'.*not a finite number"):
        validate_scene(_scene(**{section: {key: value}}))


@pytest.mark.parametrize(
    "cfg,key",
    [
        ({"systems": [{"d": 3, "N": 64.0}]}, "systems.0.N"),
        ({"systems": [{"d": 3.0, "N": 64}]}, "systems.0.d"),
        (_scene(seeds=[0, 1.0]), "seeds.1"),
        (_scene(localpressure={"m": 8.0}), "localpressure.m"),
        (_scene(packing={"n_per_decade": 20.0}), "packing.n_per_decade"),
    ],
)
def test_integers_must_be_integers(cfg, key):
    with pytest.raises(ConfigError, match=rf"'{key}'.*not an integer"):
        validate_scene(cfg)


def test_booleans_are_not_numbers():
    with pytest.raises(ConfigError, match="packing.n_per_decade"):
        validate_scene(_scene(packing={"n_per_decade": True}))


def test_figure1_box_is_checked_like_every_system():
    assert not box_is_wide_enough(2, 6) and box_is_wide_enough(2, smallest_n(2))
    with pytest.raises(ConfigError, match=r"'figure1\.N'.*use N >= 7"):
        validate_scene(_scene(figure1={"N": 6}))
    validate_scene(_scene(figure1={"N": smallest_n(2)}))


@pytest.mark.parametrize("d", [2, 3, 4, 5])
def test_smallest_n_is_the_edge_of_the_box_rule(d):
    n = smallest_n(d)
    assert box_is_wide_enough(d, n) and (n == d + 2 or not box_is_wide_enough(d, n - 1))


def test_the_box_is_checked_at_the_top_of_the_ladder():
    """The particles grow with P: d = 5, N = 128 has a box wide enough at the start
    but not at P = 0.316 (a default-scene series failed at its last step with "box_length
    2.32487 is too small for diameters up to 1.16979"); refused before any work, with the
    N that would do. Its own lower P_max lets it through."""
    from jamming.constants import diameter_growth

    assert box_is_wide_enough(5, 128) and not box_is_wide_enough(5, 128, 0.316)
    # the bound covers what the d = 5, N = 128 series met at P = 0.316
    assert 1.16979 / 1.0 <= diameter_growth(5, 0.316)
    scene = {"systems": [{"d": 5, "N": 128}], "packing": {"P_max": 0.316}}
    with pytest.raises(
        ConfigError, match=rf"systems\[0\]\.N'.*P=0\.316.*N >= {smallest_n(5, 0.316)}"
    ):
        validate_scene(scene)
    validate_scene({**scene, "systems": [{"d": 5, "N": 128, "P_max": 0.1}]})
    validate_scene({**scene, "systems": [{"d": 5, "N": smallest_n(5, 0.316)}]})


def test_a_system_p_max_must_lie_between_p_start_and_the_scene_p_max():
    for bad in (2.0, 1e-3):
        with pytest.raises(ConfigError, match=r"systems\[0\]\.P_max'.*packing\.P_start"):
            validate_scene({"systems": [{"d": 3, "N": 64, "P_max": bad}]})


def test_a_system_p_max_reaches_its_ladder_and_the_cost_model():
    from jamming.cluster import units
    from jamming.config import system_packing

    scene = validate_scene(
        {"systems": [{"d": 3, "N": 64, "P_max": 0.1}, {"d": 3, "N": 128}], "packing": {}}
    )
    assert system_packing(scene, 3, 64)["P_max"] == 0.1
    assert system_packing(scene, 3, 128)["P_max"] == scene["packing"]["P_max"] == 1.0
    # one decade less at the top: 20 fewer steps at the default 20 per decade
    steps = units("packings", 3, 64, scene), units("packings", 3, 128, scene)
    assert steps[0] < steps[1]
