"""Work-precision of the workflow by thinning a finished scene (jamming.thinning).

The scenes here are synthetic and tiny: ladders and force volumes that follow the paper's
model exactly (jamming.testsystems.synthetic_system), local pressures with a known
angoricity (jamming.testsystems.scene_ladder_series). The rule itself is checked by a
dry run of the ci scene; the end-to-end run of the ci scene through it is slow-marked.
"""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pandas as pd
import pytest

from jamming.angoricity import AngoricitySettings
from jamming.packings.settings import LadderSettings
from jamming.scaling import FitOptions
from jamming.testsystems import synthetic_system
from jamming.testsystems.ladders import ladder_alpha, scene_ladder_series
from jamming.testsystems.systems import SCALING_MODEL
from jamming.thinning import (
    FinishedScene,
    FinishedSystem,
    Knobs,
    SceneShape,
    Setting,
    cheapest,
    refit_system,
    setting_config,
    setting_cost,
    settings_for,
    shifts,
    summary,
    thin_system,
    thinned_targets,
    work_precision,
)
from jamming.thinning.settings import auto_seeds, auto_strides

N, M, CLUSTERS, RUNS = 64, 8, 200, 3
A_TRUE, P_C_TRUE = 70.0, 1e-3
# Narrow local-pressure distributions (relative width 10 %): neighbours overlap at 20 and
# 10 per decade, not at 2 per decade (alpha changes by 3x per step there)
SHAPE_K = 100.0


def synthetic_scene(n_series=4, per_decade=20, cap=0, seed=3) -> FinishedScene:
    """One (d = 2, N = 64) system; force volumes with Delta Z > 6 marked rare-event."""
    rng = np.random.default_rng(seed)
    sd = synthetic_system(
        d=2, N=N, n_series=n_series, per_decade=per_decade, noise_dz=0.3, noise_lv=0.05,
        rng=rng, integer_dz=True, m=M,
    )  # fmt: skip
    system = FinishedSystem(2, N, {}, {}, {}, {}, {})
    P = np.sort(sd.ladder.loc[sd.ladder["series"] == 0, "P"].to_numpy())
    ks = np.sort(sd.ladder.loc[sd.ladder["series"] == 0, "k"].to_numpy()).astype(int)
    lps = scene_ladder_series(
        rng, P, ladder_alpha(P, A_TRUE, P_C_TRUE), n_series=n_series, N=N, m=M,
        n_clusters=CLUSTERS, shape=SHAPE_K,
    )  # fmt: skip
    from jamming.thinning import ThinnedSeries

    for s in range(n_series):
        lad = sd.ladder[sd.ladder["series"] == s].drop(columns="series").reset_index(drop=True)
        fv = sd.forcevolume[sd.forcevolume["series"] == s].drop(columns="series")
        rare = fv["delta_z"].to_numpy() > 6
        fv = fv.assign(
            log_V_f_err=np.where(rare, 0.05, 0.0), method=np.where(rare, "rare_event", "exact")
        ).reset_index(drop=True)
        system.ladder[s], system.forcevolume[s] = lad, fv
        system.fv_failed[s] = pd.DataFrame(columns=["k", "P", "delta_z", "note"])
        samples = {int(k): lps[s].samples(i) for i, k in enumerate(ks)}
        attrs = {"d": 2, "N": N, "m": M, "seed": s, "n_clusters": CLUSTERS}
        system.localpressure[s] = ThinnedSeries(pd.DataFrame({"k": ks, "P": P}), samples, attrs)
        for stage in ("packings", "rigidity"):
            system.seconds.setdefault(stage, {})[s] = pd.DataFrame({"k": lad["k"], "seconds": 1.0})
        system.seconds.setdefault("forcevolume", {})[s] = pd.DataFrame(
            {"k": fv["k"], "seconds": np.where(rare, 10.0, 1.0)}
        )
    return FinishedScene([system], per_decade, 1e-2, M, CLUSTERS, RUNS, cap, 40)


@pytest.fixture(scope="module")
def scene():
    return synthetic_scene()


def fit_settings():
    opts = FitOptions.from_config(None, n_bootstrap=20, min_pn2=3.0)
    ang = AngoricitySettings.from_config(None, n_bootstrap=20)
    return opts, ang


# ------------------------------------------------------------------ the ladder targets


@pytest.mark.parametrize("n", [100, 20, 12])
def test_thinned_targets_are_the_coarser_ladders_targets_exactly(n):
    fine = LadderSettings.from_config(2, 128, 0, {"n_per_decade": n, "P_max": 0.32})
    ks = np.arange(-8 * n, fine.k_max() + 1)
    for s in (d for d in range(1, n + 1) if n % d == 0):
        coarse = LadderSettings.from_config(2, 128, 0, {"n_per_decade": n // s, "P_max": 0.32})
        kept = ks[ks % s == 0]
        want = np.array([coarse.pressure(int(k) // s) for k in kept])
        got = thinned_targets(fine.P_start, n, s, ks)
        assert np.array_equal(got, want)  # bit for bit, not approximately
        # the same floats as the fine ladder's own targets of the kept steps
        assert np.array_equal(got, [fine.pressure(int(k)) for k in kept])
        # the coarse ladder's top rung is the last kept rung of the fine one
        assert coarse.k_max() == fine.k_max() // s


def test_a_stride_that_does_not_divide_the_ladder_is_refused():
    with pytest.raises(ValueError, match="stride=3 does not divide n_per_decade=20"):
        thinned_targets(1e-2, 20, 3, [0, 3])


# ------------------------------------------------------------------ knobs


SHAPE = SceneShape(
    n_per_decade=20, n_seeds=4, min_steps=58, n_clusters=1000, n_runs=3, max_per_delta_z=2
)


def test_settings_from_the_schema_defaults():
    got = [s.label for s in settings_for(Knobs.from_config(), SHAPE)]
    assert got == [
        "full", "stride=2", "stride=4", "stride=5", "stride=10", "seeds=2", "seeds=3",
        "clusters=0.5", "clusters=0.25", "clusters=0.1", "fv_runs=2", "fv_per_delta_z=1",
    ]  # fmt: skip
    assert auto_strides(SHAPE) == (2, 4, 5, 10)
    assert auto_strides(SceneShape(5, 2, 17, 200, 2, 2)) == ()  # 5 would leave 4 steps
    assert auto_seeds(SHAPE) == (2, 3)
    assert auto_seeds(SceneShape(100, 20, 500, 1000, 4, 2)) == (2, 5, 10, 15)
    assert auto_seeds(SceneShape(5, 2, 17, 200, 2, 2)) == ()


@pytest.mark.parametrize(
    "knob, value, message",
    [
        ("strides", [3], r"thinning\.strides: 3 does not divide the scene's n_per_decade=20"),
        ("strides", [20], r"thinning\.strides: 20 leaves about 3 ladder steps"),
        ("seeds", [1], r"thinning\.seeds: 1 series are too few"),
        ("seeds", [5], r"thinning\.seeds: 5 is more than the scene's 4 seeds"),
        ("cluster_fractions", [0.01], r"leaves 10 of the scene's 1000 clusters"),
        ("cluster_fractions", [1.5], r"not a fraction"),
        ("fv_runs", [4], r"thinning\.fv_runs: 4 is more than the scene's 3 runs"),
        ("fv_per_delta_z", [0], r"not a cap"),
    ],
)
def test_a_knob_that_leaves_too_little_to_fit_is_refused(knob, value, message):
    with pytest.raises(ValueError, match=message):
        settings_for(Knobs.from_config(None, **{knob: value}), SHAPE)


def test_the_scenes_thinning_settings_are_checked_before_any_job(repo):
    import yaml

    from jamming.config import validate_scene
    from jamming.thinning.settings import check_config

    for scene in ("config.yaml", "configs/ci.yaml", "configs/paper.yaml"):
        config = validate_scene(yaml.safe_load((repo / scene).read_text()))
        assert check_config(config)[0].label == "full"
    config["thinning"]["strides"] = [3]  # the paper scene: 100 per decade
    with pytest.raises(ValueError, match=r"strides: 3 does not divide .* n_per_decade=100"):
        check_config(config)


# ------------------------------------------------------------------ thinning


def test_each_knob_keeps_what_it_says(scene):
    system = scene.systems[0]
    full = thin_system(scene, system, Setting("full"))
    assert full.seeds == [0, 1, 2, 3] and len(full.data.ladder) == 4 * 81

    two = thin_system(scene, system, Setting("stride", 2))
    assert (two.data.ladder["k"] % 2 == 0).all() and len(two.data.ladder) == 4 * 41
    assert (two.data.forcevolume["k"] % 2 == 0).all()  # no cap: the steps on the grid
    assert all((s.table["k"] % 2 == 0).all() for s in two.localpressure)

    seeds = thin_system(scene, system, Setting("seeds", 2))
    assert seeds.seeds == [0, 1] and set(seeds.data.ladder["series"]) == {0, 1}
    assert len(seeds.localpressure) == 2

    quarter = thin_system(scene, system, Setting("clusters", 0.25))
    again = thin_system(scene, system, Setting("clusters", 0.25))
    for kept, same, orig in zip(quarter.localpressure, again.localpressure, full.localpressure):
        for k in orig.table["k"]:
            sub, whole = kept.samples(k), orig.samples(k)
            assert sub.size == 50 and np.isin(sub, whole).all()
            assert np.array_equal(sub, same.samples(k))  # the same draw every time
    assert quarter.data.ladder.equals(full.data.ladder)


def test_fewer_runs_add_the_noise_of_the_missing_runs_to_rare_event_steps_only(scene):
    system = scene.systems[0]
    full = thin_system(scene, system, Setting("full")).data.forcevolume
    two = thin_system(scene, system, Setting("fv_runs", 2)).data.forcevolume
    rare = full["delta_z"].to_numpy() > 6
    diff = (two["log_V_f"] - full["log_V_f"]).to_numpy()
    assert np.all(diff[~rare] == 0.0) and np.all(diff[rare] != 0.0)
    # SD 0.05 sqrt(3/2 - 1) per step; over the rare-event steps of 4 series, within 40 %
    want = 0.05 * math.sqrt(RUNS / 2 - 1)
    assert rare.sum() > 40
    assert 0.6 * want < np.std(diff[rare]) < 1.4 * want


def test_a_cap_per_delta_z_and_a_stride_under_a_cap():
    capped = synthetic_scene(cap=2)
    system = capped.systems[0]
    one = thin_system(capped, system, Setting("fv_per_delta_z", 1)).data.forcevolume
    assert one.groupby(["series", "delta_z"]).size().max() == 1
    # a coarser ladder run with the cap computes min(cap, its own steps of that Delta Z)
    fv = thin_system(capped, system, Setting("stride", 5)).data.forcevolume
    for s, table in system.ladder.items():
        coarse = table[table["k"] % 5 == 0]["delta_z"].value_counts()
        mine = fv[fv["series"] == s]["delta_z"].value_counts()
        allowed = system.forcevolume[s]["delta_z"].value_counts()
        for dz, n in mine.items():
            assert n == min(capped.max_per_delta_z, allowed[dz], int(coarse.get(dz, 0)))


# ------------------------------------------------------------------ refit and shifts


def test_the_full_setting_gives_the_model_constants_back(scene):
    opts, ang = fit_settings()
    row = refit_system(thin_system(scene, scene.systems[0], Setting("full")), opts, ang)
    assert row["B"] == pytest.approx(SCALING_MODEL.B, rel=0.02)
    assert row["gamma"] == pytest.approx(SCALING_MODEL.gamma, rel=0.05)
    for name, true in (("A", A_TRUE), ("P_c", P_C_TRUE)):
        assert row[f"{name}_status"] == "ok"
        assert abs(row[name] - true) < 4 * row[f"{name}_err"], (name, row[name], true)
    assert all(row[f"{c}_status"] == "ok" for c in ("B", "gamma", "C", "h_f", "dz_c"))


def test_a_constant_that_cannot_be_fitted_is_recorded_not_raised(scene):
    opts, ang = fit_settings()
    # 2 per decade: neighbouring local pressures no longer overlap
    row = refit_system(thin_system(scene, scene.systems[0], Setting("stride", 10)), opts, ang)
    for name in ("A", "P_c", "h_f", "dz_c"):
        assert math.isnan(row[name]) and row[f"{name}_status"].startswith("angoricity not fitted")
        assert "overlap" in row[f"{name}_status"]
    assert row["B_status"] == "ok" and np.isfinite(row["B"])
    # no force volume in the fit range: gamma, C cannot be fitted, B still can
    bare = synthetic_scene(n_series=2)
    fvs = bare.systems[0].forcevolume
    for s in fvs:
        fvs[s] = fvs[s].iloc[:0]
    row = refit_system(thin_system(bare, bare.systems[0], Setting("full")), opts, ang)
    assert math.isnan(row["gamma"]) and row["gamma_status"].startswith("not fitted")
    assert row["B_status"] == "ok"


def test_shifts_in_units_of_the_full_error():
    full = {c: 1.0 for c in ("B", "gamma", "C", "P_c", "A", "h_f", "dz_c")}
    full.update({f"{c}_err": 0.1 for c in full})
    row = {**full, "B": 1.15, "B_err": 0.2, "A": math.nan}
    out = shifts(row, full)
    assert out["B_shift"] == pytest.approx(0.15)
    assert out["B_shift_over_err"] == pytest.approx(1.5) and out["B_within"] == 0.0
    assert out["B_err_ratio"] == pytest.approx(2.0)
    assert out["gamma_within"] == 1.0 and math.isnan(out["A_within"])


# ------------------------------------------------------------------ cost and the table


def test_cost_follows_the_model_and_scales_a_stage_the_model_has_no_term_for(scene, monkeypatch):
    from jamming.thinning.cost import scene_config

    base = scene_config(scene)
    assert setting_config(base, Setting("stride", 4))["packing"]["n_per_decade"] == 5
    assert setting_config(base, Setting("seeds", 2))["seeds"] == [0, 1]
    assert setting_config(base, Setting("clusters", 0.5))["localpressure"]["n_clusters"] == 100
    system = scene.systems[0]

    def flat(config):  # a cost model without any term for the knobs
        return {s: {"core_hours": 1.0} for s in ("packings", "forcevolume", "localpressure")}

    monkeypatch.setattr("jamming.cluster.scene_estimate", flat)
    setting = Setting("fv_per_delta_z", 1)
    thinned = {(2, N): thin_system(scene, system, setting)}
    cost = setting_cost(scene, setting, thinned, base)
    fv = system.forcevolume
    kept = thinned[(2, N)].data.forcevolume
    rare = {s: set(t.loc[t["method"] == "rare_event", "k"]) for s, t in fv.items()}
    secs = sum(10.0 if k in rare[s] else 1.0 for s, k in zip(kept["series"], kept["k"]))
    total = sum(np.where(t["method"] == "rare_event", 10.0, 1.0).sum() for t in fv.values())
    assert cost["core_hours"] == pytest.approx(2.0 + secs / total)
    assert "no fv_per_delta_z term" in cost["cost_basis"]
    # recorded seconds: 1 s per packings and rigidity step, the kept force volumes
    ladder = sum(len(t) for t in system.ladder.values())
    assert cost["core_hours_measured"] == pytest.approx((2 * ladder + secs) / 3600)


def test_work_precision_table_and_the_cheapest_setting(scene):
    opts, ang = fit_settings()
    settings = [Setting("full"), Setting("stride", 2), Setting("clusters", 0.5)]
    table = work_precision(scene, settings, opts, ang)
    assert len(table) == 3 * 7
    full = table[table["knob"] == "full"]
    assert (full["shift"] == 0).all() and (full["within"] == 1).all()
    assert (full["cost_fraction"] == 1).all()
    # the clusters knob does not touch the ladders: B and gamma do not move
    clusters = table[table["knob"] == "clusters"].set_index("constant")
    assert clusters.loc["B", "shift"] == 0 and clusters.loc["gamma", "shift"] == 0
    rows = summary(table).set_index("setting")
    assert list(rows.index) == ["full", "stride=2", "clusters=0.5"]
    assert rows.loc["full", ["B", "P_c", "dz_c"]].tolist() == [0.0, 0.0, 0.0]
    assert rows.loc["clusters=0.5", "B"] == 0.0 and rows.loc["full", "not_fitted"] == 0

    made = pd.DataFrame(
        [
            ("full", math.nan, "full", 2, 64, "B", 1.0, 1.0, 0.0),
            ("stride", 2, "stride=2", 2, 64, "B", 0.5, 0.5, 1.0),
            ("stride", 5, "stride=5", 2, 64, "B", 0.2, 0.2, 0.0),
            ("full", math.nan, "full", 3, 64, "B", 1.0, 1.0, 0.0),
            ("stride", 2, "stride=2", 3, 64, "B", 0.5, 0.5, 1.0),
            ("stride", 5, "stride=5", 3, 64, "B", 0.2, 0.2, 1.0),
        ],
        columns=["knob", "knob_value", "setting", "d", "N", "constant", "core_hours",
                 "cost_fraction", "within"],
    )  # fmt: skip
    made = made.assign(
        core_hours_measured=made["core_hours"], full=1.0, full_err=0.1, shift_over_err=np.where(made["within"] == 1, 0.5, 2.0),
        err_ratio=1.0,
    )  # fmt: skip
    best = cheapest(made).set_index(["constant", "knob"])
    # stride=5 is cheaper but leaves d = 2 outside the error bar: stride=2 it is
    assert best.loc[("B", "stride"), "setting"] == "stride=2"
    assert best.loc[("B", "any"), "cost_fraction"] == 0.5
    assert ("gamma", "stride") not in best.index  # a constant without rows has no answer
    # a cost model without a term for the knob: equal model costs, the recorded cost decides
    flat = made.assign(core_hours=1.0)
    assert cheapest(flat).set_index(["constant", "knob"]).loc[("B", "any"), "setting"] == (
        "stride=2"
    )


# ------------------------------------------------------------------ the rule


def test_the_rule_on_the_ci_scene_dry_run(tmp_path, repo, snakemake_bin):
    run = subprocess.run(
        [str(snakemake_bin), "-s", str(repo / "Snakefile"), "-n", "-p",
         "results/thinning/work_precision.csv", "--configfile", str(repo / "configs/ci.yaml")],
        cwd=tmp_path, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    line = next(x for x in run.stdout.splitlines() if "jamming thinning" in x)
    assert "--localpressure results/localpressure/d2/N32/seed0.h5" in line
    # null knobs are left to the scene; the ci scene's settings reach the refits
    assert "--strides" not in line and "--seeds" not in line
    assert "--n-bootstrap 20" in line and "--bridge-gaps" in line
    assert "--min-pn2 3 --B-max-P 0.1" in line  # the scene's B fit range reaches the refits
    assert "results/thinning/thinning_P_c.png" in run.stdout


def test_the_report_caption_is_clean_restructuredtext(repo):
    from types import SimpleNamespace

    import jinja2
    import yaml
    from docutils.core import publish_parts

    from jamming.config import validate_scene

    config = validate_scene(yaml.safe_load((repo / "configs/ci.yaml").read_text()))
    text = (repo / "workflow/report/thinning.rst").read_text()
    env = jinja2.Environment(trim_blocks=True, lstrip_blocks=True)
    rendered = env.from_string(text).render(snakemake=SimpleNamespace(config=config))
    assert "scene ``ci``" in rendered
    overrides = {"halt_level": 1, "report_level": 1}
    publish_parts(rendered, writer="html", settings_overrides=overrides)


@pytest.mark.slow
def test_the_ci_scene_runs_through_the_rule(tmp_path, repo, snakemake_bin):
    from jamming.io import read_csv

    run = subprocess.run(
        [str(snakemake_bin), "-s", str(repo / "Snakefile"), "--cores", "1",
         "results/thinning/work_precision.csv", "--configfile", str(repo / "configs/ci.yaml")],
        cwd=tmp_path, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    table, attrs = read_csv(
        tmp_path / "results/thinning/work_precision.csv", "thinning_work_precision"
    )
    assert attrs["stage"] == "thinning" and set(table["constant"]) >= {"B", "P_c", "h_f"}
    assert (
        "full" in set(table["setting"]) and (tmp_path / "results/thinning/thinning_B.png").is_file()
    )
    assert (tmp_path / "results/benchmarks/thinning_summary.csv").is_file()
    # a stride the ci scene's 5 per decade cannot be thinned to: one line, exit 2, no output
    res = tmp_path / "results"
    refused = subprocess.run(
        [str(snakemake_bin.parent / "jamming"), "thinning",
         "--rigidity", *map(str, sorted(res.glob("rigidity/d*/N*/seed*.h5"))),
         "--forcevolume", *map(str, sorted(res.glob("forcevolume/d*/N*/seed*.csv"))),
         "--localpressure", *map(str, sorted(res.glob("localpressure/d*/N*/seed*.h5"))),
         "--strides", "2", "--out", str(tmp_path / "x.csv"),
         "--cheapest-out", str(tmp_path / "y.csv")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert refused.returncode == 2 and not (tmp_path / "x.csv").exists()
    assert refused.stderr.strip().splitlines() == [
        "jamming thinning: error: thinning.strides: 2 does not divide the scene's"
        " n_per_decade=5: every step in 2 is not a ladder of whole steps per decade"
    ]
