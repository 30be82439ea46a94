"""``jamming cluster-estimate``: jobs and core-hours a scene needs, and the model against a run.

Reads and validates a scene file and prints the estimate of
:func:`jamming.cluster.scene_estimate` per stage. With ``--measured RUN --jobs JOBS``
it also reads a finished (or partial) run of that scene: the per-job CPU seconds in
JOBS (a TSV with columns ``cpu_s`` and ``args``, the arguments of each ``jamming``
call, as ``tests/cluster/job_cpu.py`` records them) and the work each job did from the
run's own outputs (ladder steps, force-volume rows, clusters). It prints measured
against predicted CPU per stage and, with ``--out``, writes ``cost_jobs.csv`` (one row
per job: units of work, CPU seconds, seconds per unit, the model's prediction for the
same units) through :func:`jamming.io.write_csv`. Argument checks and file reading
only; the model is ``jamming.cluster``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

STAGE_OF_COMMAND = {
    "packings": "packings",
    "rigidity": "rigidity",
    "forcevolume": "forcevolume",
    "localpressure": "localpressure",
    "angoricity": "angoricity",
    "scaling": "scaling",
    "figure": "figures",
    "work-precision": "work_precision",
}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "cluster-estimate",
        help="jobs and core-hours of a scene on a cluster (profiles/slurm)",
        description=(
            "Per stage: number of jobs, expected core-hours (the cost model of jamming.cluster),"
            " and the core-hours of walltime the jobs request on their first attempt; with"
            " --measured and --jobs, the model against the CPU seconds of a run."
        ),
    )
    p.add_argument("scene", type=Path, help="scene file, e.g. configs/paper.yaml")
    p.add_argument("--measured", type=Path, default=None, help="run folder (holds results/)")
    p.add_argument("--jobs", type=Path, default=None, help="per-job CPU seconds of that run (TSV)")
    p.add_argument("--out", type=Path, default=None, help="write cost_jobs.csv here")
    p.add_argument("--label", default=None, help="scene label in cost_jobs.csv (default: scene)")
    p.add_argument(
        "--wall",
        type=float,
        default=None,
        help="wall seconds of the whole run (for scene_runs.csv)",
    )
    p.add_argument(
        "--cpu",
        type=float,
        default=None,
        help="CPU seconds of the whole run, e.g. from /usr/bin/time (default: the jobs' sum)",
    )
    p.add_argument("--cores", type=int, default=2, help="cores the run was given (--cores)")
    p.add_argument("--note", default="", help="a remark for scene_runs.csv (e.g. 'machine shared')")
    p.set_defaults(func=run)


def run(args) -> int:
    from jamming.cluster import scene_estimate
    from jamming.config import load_scene

    if not args.scene.exists():
        raise ValueError(f"{args.scene}: no such scene file")
    if (args.measured is None) != (args.jobs is None):
        raise ValueError("--measured and --jobs go together (a run folder and its per-job CPU)")
    if args.measured is not None and not (args.measured / "results").is_dir():
        raise ValueError(f"--measured {args.measured}: no results/ folder in it")
    if args.jobs is not None and not args.jobs.is_file():
        raise ValueError(f"--jobs {args.jobs}: no such file")
    config = load_scene(args.scene)
    estimate = scene_estimate(config)
    print(f"{'stage':<15}{'jobs':>6}{'core-hours':>12}{'requested':>11}")
    for stage, row in estimate.items():
        print(
            f"{stage:<15}{row['jobs']:>6.0f}{row['core_hours']:>12.2f}{row['requested_core_hours']:>11.1f}"
        )
    total = {
        k: sum(r[k] for r in estimate.values())
        for k in ("jobs", "core_hours", "requested_core_hours")
    }
    print(
        f"{'total':<15}{total['jobs']:>6.0f}{total['core_hours']:>12.2f}{total['requested_core_hours']:>11.1f}"
    )
    if args.out is not None:
        write_estimate(config, args.out)
    if args.measured is not None:
        rows = measured_jobs(config, args.measured, args.jobs, args.label or config["scene"])
        compare(rows)
        if args.out is not None:
            write(rows, args.out, config)
            if args.wall is not None:
                write_run(rows, args, config)
    return 0


def write_estimate(config, out: Path) -> Path:
    """cost_estimate_<scene>.csv: per stage and (d, N) the jobs, units per job, seconds
    per unit, core-hours, and whether the model is measured or extrapolated there."""
    import pandas as pd

    from jamming import cluster, io

    seeds = len(config["seeds"])
    rows = []
    for stage, d, n, jobs in cluster.scene_jobs(config):
        seconds = cluster.estimated_seconds(stage, d, n, config, seeds)
        rows.append(
            {"stage": stage, "d": d, "N": n, "jobs": jobs,
             "units_per_job": cluster.units(stage, d, n, config, seeds),
             "s_per_unit": cluster.seconds_per_unit(stage, d, n),
             "hours_per_job": seconds / 3600, "core_hours": jobs * seconds / 3600,
             "attempts_at_cap": cluster.attempts_needed(stage, d, n, config),
             "basis": cluster.basis(stage, d, n)}
        )  # fmt: skip
    for stage in dict.fromkeys(r["stage"] for r in rows):
        if cluster.COMPILE_SECONDS.get(stage):
            rows.append({"stage": stage, "jobs": 0, "basis": "Numba compilation, once",
                         "core_hours": cluster.COMPILE_SECONDS[stage] / 3600})  # fmt: skip
    overhead = cluster.scene_estimate(config)["snakemake"]["core_hours"]
    rows.append({"stage": "snakemake", "jobs": 0, "core_hours": overhead,
                 "basis": "Snakemake itself, per job"})  # fmt: skip
    frame = pd.DataFrame(rows)
    # the rows that matter (>= 1 % of the total each), the rest summed, totals per stage
    total = frame["core_hours"].sum()
    big = frame[frame["core_hours"] >= 0.01 * total]
    rest = frame.drop(big.index)
    extra = [
        {
            "stage": f"the other {len(rest)} rows",
            "jobs": rest["jobs"].sum(),
            "core_hours": rest["core_hours"].sum(),
            "basis": "(each < 1 % of the total)",
        }
    ]
    extra += [
        {"stage": f"{stage} (all)", "jobs": g["jobs"].sum(), "core_hours": g["core_hours"].sum()}
        for stage, g in frame.groupby("stage", sort=False)
    ]
    extra.append({"stage": "total", "jobs": frame["jobs"].sum(), "core_hours": total})  # fmt: skip
    frame = pd.concat([big, pd.DataFrame(extra)], ignore_index=True)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"cost_estimate_{config['scene']}.csv"
    io.write_csv(path, frame, "benchmark", {**io.provenance(None), "benchmark": path.stem})
    print(f"wrote {path}")
    return path


# ------------------------------------------------------------------ a run's jobs


def _job(args_text: str) -> tuple[str, int | None, int | None, int | None] | None:
    words = args_text.split()
    if not words or words[0] not in STAGE_OF_COMMAND:
        return None
    stage = STAGE_OF_COMMAND[words[0]]
    flags = re.search(r"--d (\d+) --N (\d+) --seed (\d+)", args_text)
    if flags:
        return stage, int(flags[1]), int(flags[2]), int(flags[3])
    path = re.search(r"d(\d+)/N(\d+)/seed(\d+)\.", args_text)
    if path:
        return stage, int(path[1]), int(path[2]), int(path[3])
    system = re.search(r"d(\d+)/N(\d+)[/.]", args_text)
    if system:
        return stage, int(system[1]), int(system[2]), None
    return stage, None, None, None


def _ladder(path: Path):
    import h5py
    import numpy as np

    with h5py.File(path) as f:
        table = f["table"][()]
    dz = np.asarray(table["delta_z"])
    return table, int((dz > 0).sum()), int((dz <= 0).sum())


def _rigidity_units(path: Path, n_steps: int) -> float:
    """Units of a rigidity job (jamming.cluster.rigidity_steps) from its file: the full
    steps plus COUNTING_FRACTION x the counting calls its settings made. A file without
    the table or the settings (written before rank_every existed) did one full analysis
    per ladder step."""
    import h5py
    import numpy as np

    from jamming import cluster

    try:
        with h5py.File(path, "r") as f:
            attrs = dict(f.attrs)
            table = f["table"][()]
    except (OSError, KeyError):
        return float(n_steps)
    if "rank_every" not in attrs or "method" not in (table.dtype.names or ()):
        return float(len(table))
    every = int(attrs["rank_every"])
    cap = int(attrs.get("sss_max_per_delta_z", 0))
    counting = np.array([m.decode() if isinstance(m, bytes) else str(m) for m in table["method"]])
    counting = counting == "counting"
    dz, k = np.asarray(table["delta_z"]), np.asarray(table["k"])
    in_range = (dz >= 0) & (dz <= int(attrs["sss_max_delta_z"]))
    if cap > 0:  # the first pass counted every step, the second the unchosen ones in range
        calls = len(table) + int((in_range & counting).sum())
    else:  # rank steps went straight to the full analysis
        calls = int((k % every != 0).sum())
    return float((~counting).sum()) + cluster.COUNTING_FRACTION * calls


def _work(stage, d, N, seed, root: Path, config) -> float | None:
    """Units of work (jamming.cluster.UNITS) one job of the run did, from its outputs."""
    import pandas as pd

    from jamming import cluster

    if stage == "scaling":
        return len(config["systems"]) * config["scaling"]["n_bootstrap"] / 200.0
    if stage in ("figures", "work_precision"):
        return 1.0
    if d is None:
        return None
    series = root / f"results/packings/d{d}/N{N}/seed{seed}.h5"
    if stage == "angoricity":
        if not (root / f"results/angoricity/d{d}/N{N}.csv").is_file():
            return None
        steps = 0
        for seed_ in config["seeds"]:
            path = root / f"results/packings/d{d}/N{N}/seed{seed_}.h5"
            if path.is_file():
                steps += len(_ladder(path)[0])
        boot = config["angoricity"]["n_bootstrap"]
        return steps * boot / 200.0 if steps else None
    if not series.is_file():
        return None
    own = {"rigidity": "h5", "localpressure": "h5", "forcevolume": "csv"}
    if stage in own and not (root / f"results/{stage}/d{d}/N{N}/seed{seed}.{own[stage]}").is_file():
        return None  # the job has not finished
    table, jammed, iso = _ladder(series)
    if stage == "packings":
        density = (config["packing"]["n_per_decade"] / 20.0) ** (-cluster.LADDER_DENSITY_EXPONENT)
        return density * (jammed + cluster.isostatic_ratio(d) * iso)
    if stage == "rigidity":
        return _rigidity_units(root / f"results/rigidity/d{d}/N{N}/seed{seed}.h5", len(table))
    if stage == "localpressure":
        lp = config["localpressure"]
        return len(table) * lp["n_clusters"] / 1000.0 * (lp["m"] + 1) / 21.0
    if stage == "forcevolume":
        path = root / f"results/forcevolume/d{d}/N{N}/seed{seed}.csv"
        if not path.is_file():
            return None
        fv = pd.read_csv(path, comment="#")
        fvc = config["forcevolume"]
        rare = fv[fv["method"] == "rare_event"]
        return float(rare["delta_z"].sum()) * fvc["n_runs"] * fvc["n_particles"] / 1200.0
    return None


def measured_jobs(config, root: Path, jobs: Path, label: str) -> list[dict]:
    """One row per finished job of the run: stage, d, N, seed, units, CPU s, model CPU s."""
    import pandas as pd

    from jamming import cluster

    table = pd.read_csv(jobs, sep="\t")
    if not {"cpu_s", "args"} <= set(table.columns):
        raise ValueError(
            f"--jobs {jobs}: expected columns cpu_s and args, got {list(table.columns)}"
        )
    # a job's forked workers (exact hull in a subprocess) carry its arguments: one job
    table = table.groupby("args", as_index=False, sort=False)["cpu_s"].sum()
    rows = []
    for _, job in table.iterrows():
        parsed = _job(str(job["args"]))
        if parsed is None:
            continue
        stage, d, N, seed = parsed
        work = _work(stage, d, N, seed, root, config)
        if work is None:
            continue  # unfinished, or a job of no (d, N)
        d_model, n_model = (
            (d, N)
            if d is not None
            else max(
                ((int(s["d"]), int(s["N"])) for s in config["systems"]), key=lambda s: s[0] * s[1]
            )
        )
        cpu = float(job["cpu_s"])
        per_unit = cluster.seconds_per_unit(stage, d_model, n_model)
        rows.append(
            {
                "scene": label,
                "stage": stage,
                "d": d_model,
                "N": n_model,
                "seed": -1 if seed is None else seed,
                "units": work,
                "cpu_s": cpu,
                "seconds_per_unit": (
                    max(cpu - cluster.JOB_SECONDS, 0.0) / work if work > 0 else float("nan")
                ),
                "model_cpu_s": cluster.JOB_SECONDS + work * per_unit,
                # what the model predicts from the scene file alone (expected units)
                "scene_model_cpu_s": cluster.estimated_seconds(
                    stage, d_model, n_model, config, len(config["seeds"])
                ),
                "basis": cluster.basis(stage, d_model, n_model),
            }
        )
    if not rows:
        raise ValueError(f"--jobs {jobs}: no finished job of {root} found in it")
    return rows


def compare(rows: list[dict]) -> None:
    """Measured against predicted CPU seconds per stage, and in all: the model for the
    units each job did, and from the scene file alone."""
    print(
        f"\n{'stage':<15}{'jobs':>6}{'measured s':>12}{'model s':>10}{'ratio':>7}{'scene model s':>15}{'ratio':>7}"
    )

    def line(name, mine):
        m = sum(r["cpu_s"] for r in mine)
        p = sum(r["model_cpu_s"] for r in mine)
        q = sum(r["scene_model_cpu_s"] for r in mine)
        ratio = (p / m, q / m) if m else (float("nan"),) * 2
        print(
            f"{name:<15}{len(mine):>6}{m:>12.0f}{p:>10.0f}{ratio[0]:>7.2f}{q:>15.0f}{ratio[1]:>7.2f}"
        )

    for stage in dict.fromkeys(r["stage"] for r in rows):
        line(stage, [r for r in rows if r["stage"] == stage])
    line("total", rows)


def write(rows: list[dict], out: Path, config) -> Path:
    import pandas as pd

    from jamming import io

    out.mkdir(parents=True, exist_ok=True)
    path = out / "cost_jobs.csv"
    frame = pd.DataFrame(rows)
    record = {
        **io.provenance(None),
        "benchmark": "cost_jobs",
        "machine": "shared 2-core machine; CPU seconds (utime + stime) of each job",
        "systems": json.dumps(config["systems"]),
    }
    if path.is_file():  # keep the rows of other scenes
        old = pd.read_csv(path, comment="#")
        frame = pd.concat([old[old["scene"] != rows[0]["scene"]], frame], ignore_index=True)
    io.write_csv(path, frame, "benchmark", record)
    print(f"wrote {path}")
    write_model(frame, out)
    return path


def write_model(jobs, out: Path) -> Path:
    """cost_model.csv and .png: per (stage, d, N) the median measured seconds per unit of
    every scene in cost_jobs.csv, the benchmark points of jamming.cluster.MEASURED, and
    the model's seconds per unit there (the fitted scaling in N, per d)."""
    import pandas as pd

    from jamming import cluster, io

    series = jobs[jobs["stage"].isin([*cluster.SERIES_STAGES, "angoricity"])]
    rows = []
    for (scene, stage, d, n), group in series.groupby(["scene", "stage", "d", "N"]):
        rows.append(
            {"source": f"scene {scene}", "stage": stage, "d": d, "N": n, "jobs": len(group),
             "measured_s_per_unit": float(group["seconds_per_unit"].median())}
        )  # fmt: skip
    for p in cluster.MEASURED:
        if not p.source.startswith("default scene"):
            rows.append(
                {"source": p.source, "stage": p.stage, "d": p.d, "N": p.N, "jobs": 1,
                 "measured_s_per_unit": p.seconds}
            )  # fmt: skip
    frame = pd.DataFrame(rows)
    frame["model_s_per_unit"] = [
        cluster.seconds_per_unit(r.stage, int(r.d), int(r.N)) for r in frame.itertuples()
    ]
    frame["model_over_measured"] = frame["model_s_per_unit"] / frame["measured_s_per_unit"]
    frame["n_exponent"] = [cluster.n_exponent(r.stage, int(r.d))[0] for r in frame.itertuples()]
    frame["exponent_from"] = [cluster.n_exponent(r.stage, int(r.d))[1] for r in frame.itertuples()]
    frame["unit"] = [cluster.UNITS[s] for s in frame["stage"]]
    path = out / "cost_model.csv"
    record = {**io.provenance(None), "benchmark": "cost_model"}
    io.write_csv(path, frame, "benchmark", record)
    _chart(frame, out / "cost_model")
    print(f"wrote {path}")
    return path


def _chart(frame, stem: Path) -> None:
    """Measured seconds per unit against N (points) and the model's scaling (lines)."""
    import numpy as np

    from jamming import cluster
    from jamming.figures import style

    stages = [s for s in cluster.SERIES_STAGES if s in set(frame["stage"])]
    fig = style.figure(style.PAGE, 2.2)
    axes = fig.subplots(1, max(len(stages), 1), squeeze=False)[0]
    for ax, stage in zip(axes, stages, strict=False):
        mine = frame[frame["stage"] == stage]
        labelled = set()  # one legend entry per d (the scenes share a colour)
        for d, group in mine.groupby("d"):
            ns = np.geomspace(100, 5000, 30)
            ax.plot(ns, [cluster.seconds_per_unit(stage, int(d), int(n)) for n in ns],
                    color=style.color(int(d)), lw=0.8)  # fmt: skip
            for src, sub in group.groupby("source"):
                filled = src.startswith("scene")
                label = f"d = {d}" if filled and d not in labelled else None
                if filled:
                    labelled.add(d)
                ax.plot(sub["N"], sub["measured_s_per_unit"], ls="none", marker="o",
                        color=style.color(int(d)), mfc=style.color(int(d)) if filled else "none",
                        label=label)  # fmt: skip
        ax.set(xscale="log", yscale="log", xlabel="N", title=stage)
    axes[0].set_ylabel("CPU s per unit")
    axes[0].legend(frameon=False)
    style.save(fig, stem, ("png", "pdf"))


def write_run(rows: list[dict], args, config) -> Path:
    """Add (or replace) this scene's row of scene_runs.csv: date, commit, wall, CPU."""
    import datetime

    import pandas as pd

    from jamming import io

    summary = args.measured / "results/tables/summary.csv"
    commit = "unknown"
    if summary.is_file():
        for line in summary.read_text().splitlines():
            if line.startswith("# git_commit:"):
                commit = line.split(":", 1)[1].strip()
                break
    else:  # a partial run: the commit its ladders recorded
        import h5py

        for path in sorted((args.measured / "results/packings").glob("d*/N*/seed*.h5")):
            with h5py.File(path) as f:
                commit = str(f.attrs.get("provenance_git_commit", commit))
            break
    when = summary.stat().st_mtime if summary.is_file() else args.jobs.stat().st_mtime
    stamp = datetime.datetime.fromtimestamp(when, datetime.UTC)
    row = {
        "scene": rows[0]["scene"],
        "date_utc": stamp.strftime("%Y-%m-%d %H:%M"),
        "commit": commit,
        "cores": args.cores,
        "wall_s": args.wall,
        "cpu_s": args.cpu if args.cpu is not None else sum(r["cpu_s"] for r in rows),
        "jobs": len(rows),
        "note": args.note,
    }
    from jamming import cluster

    # the model from the scene file for the jobs that ran (all of them when the run is
    # complete), with the scheduler's share and the one-off compilation
    planned = sum(jobs for *_, jobs in cluster.scene_jobs(config))
    model = sum(r["scene_model_cpu_s"] for r in rows)
    model += len(rows) * cluster.SCHEDULER_SECONDS_PER_JOB + sum(cluster.COMPILE_SECONDS.values())
    row["scene_jobs"] = planned
    row["model_cpu_s"] = model
    row["model_over_measured"] = model / row["cpu_s"]
    fitted = any(p.source.startswith(f"{row['scene']} scene") for p in cluster.MEASURED)
    row["fitted_on"] = "yes" if fitted else "no (validation)"
    path = args.out / "scene_runs.csv"
    frame = pd.DataFrame([row])
    if path.is_file():
        old = pd.read_csv(path, comment="#", keep_default_na=False)
        frame = pd.concat([old[old["scene"] != row["scene"]], frame], ignore_index=True)
    io.write_csv(path, frame, "benchmark", {**io.provenance(None), "benchmark": "scene_runs"})
    print(f"wrote {path}")
    return path
