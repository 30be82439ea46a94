"""The cost model of jamming.cluster: units of work from the scene, seconds per unit
through the measured points, requests, the paper scene's jobs, and the slowest job
against the walltime limit through its checkpoints (the SLURM run of that: tests/test_cluster.py).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from jamming import cluster
from jamming.config import load_scene

REPO = Path(__file__).resolve().parents[1]

# --- the cost model --------------------------------------------------------------------

PAPER = load_scene(REPO / "configs/paper.yaml")


def test_ladder_steps_follow_delta_z_scaling():
    # Delta Z = B N sqrt(P) = 1 at P = (B N)^-2: d = 3, N = 256 -> 4.24e-7, 6.37 decades.
    iso = (6.0 * 256) ** -2
    assert cluster.isostatic_pressure(3, 256) == pytest.approx(iso)
    packing = {"P_max": 1.0, "n_per_decade": 100, "P_floor": 1e-12, "P_min": 1.0}
    assert cluster.lowest_pressure(3, 256, packing) == pytest.approx(iso)
    assert cluster.ladder_steps(3, 256, packing) == math.ceil(100 * 2 * math.log10(6.0 * 256)) + 1
    assert cluster.isostatic_steps(3, 256, packing) == 0
    # isostatic_decades below that point; P_min when it is lower; never below P_floor
    deep = {**packing, "isostatic_decades": 1.5}
    assert cluster.lowest_pressure(3, 256, deep) == pytest.approx(iso * 10**-1.5)
    assert cluster.isostatic_steps(3, 256, deep) == 150
    assert cluster.lowest_pressure(3, 256, {**packing, "P_min": 1e-8}) == 1e-8
    assert cluster.lowest_pressure(2, 4096, {**deep, "P_floor": 1e-3}) == 1e-3
    # Each 4x in N adds 2 log10(4) decades below; the steps with Delta Z <= 100 do not
    # depend on N or d (Delta Z from 1 to 101 is 2 log10(101) decades).
    assert cluster.ladder_steps(3, 1024, packing) - cluster.ladder_steps(3, 256, packing) in (
        120,
        121,
        122,
    )
    for d, n in [(2, 256), (3, 4096), (5, 1024)]:
        assert (
            cluster.small_delta_z_steps(d, n, packing, 100)
            == math.ceil(100 * 2 * math.log10(101)) + 1
        )


def test_force_volume_steps_follow_the_cap_per_delta_z():
    packing = {"P_max": 1.0, "n_per_decade": 100, "P_min": 1e-8}
    fv = {"max_delta_z": 40, "exact_max_delta_z": 6, "n_runs": 4, "n_particles": 300}
    # 2 log10((z + 1) / z) decades at Delta Z = z: 100 per decade gives > 2 steps up to
    # z = 42, so a cap of 2 takes 2 of every Delta Z
    capped = cluster.forcevolume_steps(
        3, 1024, {"packing": packing, "forcevolume": {**fv, "max_per_delta_z": 2}}
    )
    assert capped["exact"] == 12 and capped["rare_event"] == 68
    # rare-event units: Delta Z x population / 1200, summed over the steps
    assert capped["rare_event_units"] == pytest.approx(2 * sum(range(7, 41)) * 1200 / 1200)
    # no cap (0): every step with 1 <= Delta Z <= 40
    free = cluster.forcevolume_steps(
        3, 1024, {"packing": packing, "forcevolume": {**fv, "max_per_delta_z": 0}}
    )
    assert free["exact"] + free["rare_event"] == pytest.approx(100 * 2 * math.log10(41))
    # none above P_max: d = 2, N = 4 reaches Delta Z = B N sqrt(P_max) = 8.4 at most
    small = cluster.forcevolume_steps(
        2, 4, {"packing": packing, "forcevolume": {**fv, "max_per_delta_z": 0}}
    )
    assert small["rare_event"] == pytest.approx(100 * 2 * math.log10(9 / 7))


def test_rigidity_units_are_the_full_steps_and_a_fraction_for_the_counting():
    """Defaults (no cap, rank_every 1): every ladder step is one full unit, as before
    issue 15; a cap and rank_every = 10 (the paper scene) leave the basis at the capped
    steps, the rank at one step in ten, and COUNTING_FRACTION of a unit elsewhere."""
    default = {k: v for k, v in PAPER.items() if k != "rigidity"}
    for d, n in [(2, 256), (3, 1024), (5, 4096)]:
        packing = cluster.system_packing(PAPER, d, n)
        steps = cluster.ladder_steps(d, n, packing)
        assert cluster.units("rigidity", d, n, default) == steps
        both = {**default, "rigidity": {"sss_max_per_delta_z": 0, "rank_every": 1}}
        assert cluster.units("rigidity", d, n, both) == steps
        assert cluster.rigidity_steps(d, n, default)["counting"] == 0
        paper = cluster.rigidity_steps(d, n, PAPER)
        # 2 of each Delta Z = 1 .. 40 (> 2 steps each at 100 per decade) and 2 at Delta Z = 0
        assert paper["basis"] == 2 * 40 + 2
        assert paper["full"] == pytest.approx(82 + (steps - 82) / 10)
        assert cluster.units("rigidity", d, n, PAPER) == pytest.approx(
            paper["full"] + cluster.COUNTING_FRACTION * paper["counting"]
        )
        assert cluster.units("rigidity", d, n, PAPER) < steps / 3
        # rank_every alone saves the factorisations; a cap alone keeps a full analysis at
        # every step (a unit is a full step, with or without F) and adds the counting pass
        alone = cluster.units("rigidity", d, n, {**default, "rigidity": {"rank_every": 10}})
        assert alone < steps
        cap = cluster.units("rigidity", d, n, {**default, "rigidity": {"sss_max_per_delta_z": 2}})
        assert cap == pytest.approx(steps * (1 + cluster.COUNTING_FRACTION))
    assert 0 < cluster.COUNTING_FRACTION < 0.1
    est = cluster.scene_estimate(PAPER)
    assert sum(row["core_hours"] for row in est.values()) <= 500


def test_seconds_per_unit_go_through_the_measured_points():
    assert cluster.MEASURED, "the model has no measured points"
    for point in cluster.MEASURED:
        if point.stage not in (*cluster.SERIES_STAGES, "angoricity"):
            continue
        own = [
            math.log(p.seconds)
            for p in cluster.MEASURED
            if (p.stage, p.d, p.N) == (point.stage, point.d, point.N)
        ]
        model = cluster.seconds_per_unit(point.stage, point.d, point.N)
        assert model == pytest.approx(math.exp(np.mean(own)), rel=1e-9), point
        assert cluster.basis(point.stage, point.d, point.N) == "measured"
    # between two measured N: a straight line in log N - log t
    d3 = sorted({p.N for p in cluster.MEASURED if (p.stage, p.d) == ("packings", 3)})
    if len(d3) >= 2:
        a, b = d3[0], d3[1]
        mid = int(round(math.sqrt(a * b)))
        geometric = math.sqrt(
            cluster.seconds_per_unit("packings", 3, a) * cluster.seconds_per_unit("packings", 3, b)
        )
        assert cluster.seconds_per_unit("packings", 3, mid) == pytest.approx(geometric, rel=1e-3)
        assert cluster.basis("packings", 3, mid) == "interpolated"
        assert cluster.n_exponent("packings", 3)[1] == "fitted on d = 3"
    with pytest.raises(ValueError, match="stage='ladder'"):
        cluster.seconds_per_unit("ladder", 3, 256)


def test_requests_grow_with_size_and_attempt_and_respect_the_cap(monkeypatch):
    for stage in ("packings", "rigidity", "forcevolume", "localpressure"):
        small = cluster.estimated_minutes(stage, 2, 256, PAPER)
        assert cluster.estimated_minutes(stage, 2, 1024, PAPER) > small
        assert cluster.estimated_minutes(stage, 5, 256, PAPER) > small
        assert cluster.mem_mb(stage, 5, 4096) > cluster.mem_mb(stage, 2, 256)
        assert cluster.mem_mb(stage, 3, 256, attempt=2) == pytest.approx(
            1.5 * cluster.mem_mb(stage, 3, 256), abs=1
        )
    first = cluster.runtime_minutes("packings", 2, 256, PAPER)
    assert first == math.ceil(
        cluster.STARTUP_MINUTES
        + cluster.SAFETY * cluster.estimated_minutes("packings", 2, 256, PAPER)
    )
    assert cluster.runtime_minutes("packings", 2, 256, PAPER, attempt=2) in (
        2 * first - 1,
        2 * first,
    )
    # the largest job's request, uncapped, is above 10 h: the cap bounds it
    uncapped = math.ceil(
        cluster.STARTUP_MINUTES
        + cluster.SAFETY * cluster.estimated_minutes("packings", 5, 4096, PAPER)
    )
    assert uncapped > 600
    assert cluster.runtime_minutes("packings", 5, 4096, PAPER) == min(
        uncapped, cluster.DEFAULT_MAX_RUNTIME_MIN
    )
    monkeypatch.setenv("JAMMING_MAX_RUNTIME_MIN", "600")
    assert cluster.runtime_minutes("packings", 5, 4096, PAPER) == 600


def test_bad_input_is_refused_with_the_value(monkeypatch):
    with pytest.raises(ValueError, match="stage='packing'"):
        cluster.mem_mb("packing", 3, 256)
    with pytest.raises(ValueError, match="attempt=0"):
        cluster.runtime_minutes("packings", 3, 256, PAPER, attempt=0)
    with pytest.raises(ValueError, match="N=1"):
        cluster.mem_mb("packings", 3, 1)
    monkeypatch.setenv("JAMMING_MAX_RUNTIME_MIN", "a day")
    with pytest.raises(ValueError, match="JAMMING_MAX_RUNTIME_MIN='a day'"):
        cluster.max_runtime_minutes()


def test_scene_estimate_counts_jobs():
    est = cluster.scene_estimate(PAPER)
    n_series = len(PAPER["systems"]) * len(PAPER["seeds"])
    # every series, and the Figure 1 series (d = 2, N = 16: not a system of the scene)
    assert est["packings"]["jobs"] == n_series + 1 == 241
    assert est["rigidity"]["jobs"] == n_series
    assert est["angoricity"]["jobs"] == len(PAPER["systems"])
    assert est["scaling"]["jobs"] == 1
    from jamming.figures import FIGURES

    assert est["figures"]["jobs"] == len(FIGURES)
    assert est["work_precision"]["jobs"] == 2
    assert all(v["core_hours"] > 0 for v in est.values())
    # the core-hours are the jobs' expected seconds, summed
    packings = sum(
        jobs * cluster.estimated_seconds(stage, d, n, PAPER, len(PAPER["seeds"]))
        for stage, d, n, jobs in cluster.scene_jobs(PAPER)
        if stage == "packings"
    )
    compile_h = cluster.COMPILE_SECONDS.get("packings", 0.0) / 3600
    assert est["packings"]["core_hours"] == pytest.approx(packings / 3600 + compile_h)


# --- the slowest job against the walltime limit -----------------------------------------

# Stages whose jobs save every finished step and resume from there (jamming.io.StepStore).
CHECKPOINTED = ("packings", "rigidity", "forcevolume", "localpressure")


def test_slowest_paper_job_fits_the_walltime_through_its_checkpoints():
    """At a 24 h limit every job of the paper scene ends within the profile's attempts:
    a checkpointed job may need several (each resumes from the last), any other one."""
    profile = yaml.safe_load((REPO / "profiles/slurm/config.yaml").read_text())
    attempts = 1 + int(profile["retries"])
    jobs = [(stage, d, n) for stage, d, n, _ in cluster.scene_jobs(PAPER)]
    slowest = max(jobs, key=lambda job: cluster.estimated_minutes(*job, PAPER))
    assert slowest[0] in CHECKPOINTED, slowest
    need = cluster.attempts_needed(*slowest, PAPER)
    assert need <= attempts, (slowest, need, attempts)
    for stage, d, n in jobs:
        if stage not in CHECKPOINTED:
            assert cluster.attempts_needed(stage, d, n, PAPER) == 1, (stage, d, n)
    # the count is the estimate x SAFETY over the usable part of the cap
    minutes = cluster.SAFETY * cluster.estimated_minutes(*slowest, PAPER)
    usable = cluster.max_runtime_minutes() - cluster.STARTUP_MINUTES
    assert need == max(1, math.ceil(minutes / usable))


def test_measured_jobs_count_the_work_each_finished_job_did(tmp_path):
    """`cluster-estimate --measured`: units from the run's own outputs, forked workers of
    one job summed, unfinished jobs left out."""
    import h5py
    import pandas as pd

    from jamming.commands.cluster import measured_jobs

    config = load_scene(REPO / "config.yaml")
    root = tmp_path / "run"
    series = root / "results/packings/d3/N256/seed0.h5"
    series.parent.mkdir(parents=True)
    dz = np.array([0] * 10 + [5] * 30)
    with h5py.File(series, "w") as f:
        f["table"] = np.rec.fromarrays([np.arange(40), dz], names="k,delta_z")
    rigidity = root / "results/rigidity/d3/N256/seed0.h5"
    rigidity.parent.mkdir(parents=True)
    rigidity.write_bytes(b"")
    jobs = pd.DataFrame(
        {
            "cpu_s": [10.0, 1.5, 0.5, 7.0],
            "args": [
                "packings --d 3 --N 256 --seed 0 --out results/packings/d3/N256/seed0.h5",
                "rigidity results/packings/d3/N256/seed0.h5 results/rigidity/d3/N256/seed0.h5",
                "rigidity results/packings/d3/N256/seed0.h5 results/rigidity/d3/N256/seed0.h5",
                "localpressure --input results/packings/d3/N256/seed0.h5 --output x",
            ],
        }
    )
    tsv = tmp_path / "jobs.tsv"
    jobs.to_csv(tsv, sep="\t", index=False)
    rows = {r["stage"]: r for r in measured_jobs(config, root, tsv, "t")}
    assert set(rows) == {"packings", "rigidity"}  # no local-pressure output: unfinished
    units = 30 + cluster.isostatic_ratio(3) * 10
    assert rows["packings"]["units"] == pytest.approx(units)
    assert rows["packings"]["seconds_per_unit"] == pytest.approx(
        (10.0 - cluster.JOB_SECONDS) / units
    )
    assert rows["rigidity"]["cpu_s"] == pytest.approx(2.0)  # the job and its worker
    assert rows["rigidity"]["units"] == 40
