"""Every bound a stage enforces when its job starts is enforced by the config validation.

The validation builds each stage's settings object from the scene (packings for every
system and for Figure 1, forcevolume, angoricity, scaling), so a value that passes the
schema but that a settings class refuses stops the scene before its first job, with the
config section named (issue 17.5); and it refuses a scene whose jobs need more memory
than the machine offers, naming the key (issue 17.7).
"""

from __future__ import annotations

import pytest

from jamming.config import ConfigError, validate_scene

BASE = {"systems": [{"d": 2, "N": 64}, {"d": 3, "N": 64}]}


def scene(**sections):
    return {"systems": [dict(s) for s in BASE["systems"]], **sections}


@pytest.mark.parametrize(
    "sections,message",
    [
        (
            {"scaling": {"fv_delta_z_min": 5, "fv_delta_z_max": 3}},
            r"config section 'scaling': dz_max=3 must be >= dz_min=5 \(scaling\.fv_delta_z_max",
        ),
        (
            {"packing": {"P_floor": 1e-30}},
            r"config section 'packing' \(for systems\[0\]: d=2, N=64\): P_floor=1e-30 is below",
        ),
        (
            {"angoricity": {"crossover_x_min": 10.0, "crossover_x_max": 1.0}},
            r"config section 'angoricity': crossover_x_min=10.0 >= crossover_x_max=1.0",
        ),
    ],
)
def test_values_the_stages_refuse_are_refused_by_the_validation(sections, message):
    with pytest.raises(ConfigError, match=message):
        validate_scene(scene(**sections))


@pytest.mark.parametrize(
    "target,where",
    [
        ("jamming.packings.settings.LadderSettings", "config section 'packing' (for systems[0]"),
        ("jamming.forcevolume.series.SeriesSettings", "config section 'forcevolume'"),
        ("jamming.angoricity.settings.AngoricitySettings", "config section 'angoricity'"),
        ("jamming.scaling.system.FitOptions", "config section 'scaling'"),
    ],
)
def test_every_stage_settings_class_is_built_by_the_validation(monkeypatch, target, where):
    """Whatever a settings class refuses (today's bounds and tomorrow's), the scene is refused."""
    import importlib

    module, name = target.rsplit(".", 1)
    cls = getattr(importlib.import_module(module), name)

    def refuse(self):
        raise ValueError("a bound of the stage")

    monkeypatch.setattr(cls, "__post_init__", refuse)
    with pytest.raises(ConfigError) as info:
        validate_scene(scene())
    assert str(info.value).startswith(where) and "a bound of the stage" in str(info.value)


def test_the_figure1_series_is_built_with_its_own_d_n_seed(monkeypatch):
    from jamming.packings.settings import LadderSettings

    made = []
    original = LadderSettings.__post_init__

    def record(self):
        made.append((self.d, self.N, self.seed))
        original(self)

    monkeypatch.setattr(LadderSettings, "__post_init__", record)
    full = validate_scene(scene(figure1={"N": 12, "seed": 4}))
    assert made == [(2, 64, full["seeds"][0]), (3, 64, full["seeds"][0]), (2, 12, 4)]


def test_a_fit_range_with_only_a_low_end_is_valid():
    full = validate_scene(scene(angoricity={"fit_P_min": 1e-5, "fit_P_max": None}))
    assert full["angoricity"]["fit_P_max"] is None


# ------------------------------------------------------------------ memory (17.7)


def test_the_memory_limit_is_what_the_machine_offers(monkeypatch):
    import os

    from jamming.memory import MB, memory_limit

    monkeypatch.delenv("JAMMING_MAX_MEMORY_MB", raising=False)
    limit, source = memory_limit()
    physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / MB
    assert 0 < limit <= physical
    assert source in ("physical memory", "the cgroup memory limit", "RLIMIT_AS (ulimit -v)")
    monkeypatch.setenv("JAMMING_MAX_MEMORY_MB", "1234.5")
    assert memory_limit() == (1234.5, "JAMMING_MAX_MEMORY_MB=1234.5")
    for bad in ("0", "-5", "nan", "lots"):
        monkeypatch.setenv("JAMMING_MAX_MEMORY_MB", bad)
        with pytest.raises(ValueError, match="expected a positive number of MB"):
            memory_limit()


def test_a_scene_whose_jobs_cannot_fit_in_memory_is_refused_by_key(monkeypatch):
    monkeypatch.setenv("JAMMING_MAX_MEMORY_MB", "16000")
    with pytest.raises(ConfigError) as info:
        validate_scene(scene(localpressure={"n_clusters": 10**9}))
    text = str(info.value)
    # the job that needs most is named: angoricity holds the clusters of every series,
    # 8 bytes each, of every step of the 4 series
    from jamming.cluster import ladder_steps
    from jamming.config import section_defaults
    from jamming.memory import BASE_MEMORY_MB, MB, format_mb

    # the system with the longest expected ladder (the first of equals)
    systems = [(s["d"], s["N"]) for s in BASE["systems"]]
    d, n = max(systems, key=lambda s: ladder_steps(*s, section_defaults("packing")))
    steps = ladder_steps(d, n, section_defaults("packing"))
    need = format_mb(BASE_MEMORY_MB + 8 * 10**9 * steps * 4 / MB)
    assert text.startswith(
        f"config key 'localpressure.n_clusters': one angoricity job of (d={d}, N={n}) needs at"
        f" least {need} of memory, more than the 15.6 GB available (JAMMING_MAX_MEMORY_MB=16000)"
    )
    with pytest.raises(ConfigError, match="config key 'forcevolume.n_particles'"):
        validate_scene(scene(forcevolume={"n_particles": 10**9}))
    # the limit of the machines that run the jobs, set on a login node
    monkeypatch.setenv("JAMMING_MAX_MEMORY_MB", str(10**9))
    validate_scene(scene(localpressure={"n_clusters": 10**9}))
    monkeypatch.setenv("JAMMING_MAX_MEMORY_MB", "300")
    with pytest.raises(ConfigError) as info:
        validate_scene({"systems": [{"d": 3, "N": 64}, {"d": 3, "N": 65536}]})
    assert str(info.value).startswith(
        "config key 'forcevolume.n_particles': one forcevolume job of (d=3, N=65536) needs"
    )
    assert "more than the 300 MB available (JAMMING_MAX_MEMORY_MB=300)" in str(info.value)


def test_the_memory_model_is_a_lower_bound_of_what_it_counts():
    from jamming.cluster import ladder_steps
    from jamming.config import section_defaults
    from jamming.memory import BASE_MEMORY_MB, MB, memory_need_mb

    config = {"localpressure": {"n_clusters": 1000}, "packing": {"n_per_decade": 10}}
    steps = ladder_steps(3, 256, {**section_defaults("packing"), "n_per_decade": 10})
    need = memory_need_mb("localpressure", 3, 256, config)
    # the local pressures (float64) and seeding particles (int64) of every step
    assert need == pytest.approx(BASE_MEMORY_MB + 1000 * steps * 16 / MB)
    assert memory_need_mb("localpressure", 3, 256, config, steps=7) == pytest.approx(
        BASE_MEMORY_MB + 1000 * 7 * 16 / MB
    )
    # at least positions, velocities and forces of the packing: 3 x 8 bytes per coordinate
    assert memory_need_mb("packings", 3, 10**6) > BASE_MEMORY_MB + 3 * 8 * 3e6 / MB
    assert memory_need_mb("scaling", 3, 256) == BASE_MEMORY_MB
