"""The workflow on a real SLURM cluster, its SLURM profile, and the cluster cost model.

- ``test_slurm_profile_dry_run``: every scene plans under ``--workflow-profile
  profiles/slurm`` and every job asks for memory and a walltime within the cap (no
  SLURM or root needed).
- ``test_ci_scene_on_slurm_and_fault_recovery`` (marker ``cluster``): starts a private
  one-node SLURM cluster (tests/cluster/start_slurm.sh; root + Debian packages), runs
  the default target of configs/ci.yaml through ``--executor slurm``, and checks that
  every output exists and holds the numbers of a local run. Then it cancels a running
  ladder job with scancel, reruns, and shows that the checkpointed steps were kept (not
  recomputed) and that the result equals an uninterrupted run. Skipped with the reason
  where no cluster can be started (not root, no apt-get and no SLURM).
- ``test_a_ladder_longer_than_its_walltime_ends_through_its_checkpoints`` (marker
  ``cluster``): the 24 h limit scaled down to one minute; a ladder that needs more ends
  through the profile's retries, resuming from its step store.
- The cost model itself: tests/test_cluster_cost.py.
"""

from __future__ import annotations

import copy
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import job_stats

from jamming import cluster

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
SNAKEMAKE = BIN / "snakemake"
SCRIPTS = REPO / "tests" / "cluster"
SCENES = [
    "config.yaml",
    *sorted(str(p.relative_to(REPO)) for p in (REPO / "configs").glob("*.yaml")),
]

# Each snakemake call on the cluster is wrapped in `timeout -s INT` (the SLURM plugin
# ignores SIGTERM while it polls); seconds, overridable for slow machines.
RUN_TIMEOUT = int(os.environ.get("JAMMING_CLUSTER_RUN_TIMEOUT", "420"))
# Fast polling for a one-node test cluster (a real cluster keeps the profile's values);
# the plugin backs off by 10 s per status check that sees no job finish.
FAST_POLLING = [
    "--slurm-init-seconds-before-status-checks",
    "2",
    "--seconds-between-status-checks",
    "2",
    "--latency-wait",
    "10",
]


def _run(args, cwd, env=None, timeout=None):
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def _tail(run, n=6000):
    return f"exit {run.returncode}\n--- stdout\n{run.stdout[-n:]}\n--- stderr\n{run.stderr[-n:]}"


# --- the SLURM profile, everywhere -----------------------------------------------------


def _dry_run_jobs(text: str) -> list[dict]:
    """(rule, resources) of every job a dry run prints."""
    jobs = []
    for block in re.split(r"\n(?=(?:local)?rule \w+:)", text):
        head = re.match(r"(?:local)?rule (\w+):", block)
        res = re.search(r"^\s+resources: (.*)$", block, re.M)
        if head and res:
            resources = dict(item.split("=", 1) for item in res.group(1).split(", ") if "=" in item)
            jobs.append({"rule": head.group(1), "resources": resources})
    return jobs


@pytest.mark.parametrize("scene", SCENES)
def test_slurm_profile_dry_run(tmp_path, scene):
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}"}
    run = _run(
        [
            str(SNAKEMAKE),
            "-s",
            str(REPO / "Snakefile"),
            "-n",
            "--workflow-profile",
            str(REPO / "profiles/slurm"),
            "--configfile",
            str(REPO / scene),
        ],
        cwd=tmp_path,
        env=env,
        timeout=300,
    )
    assert run.returncode == 0, _tail(run)
    text = run.stdout + run.stderr
    jobs = _dry_run_jobs(text)
    assert jobs and len(jobs) == job_stats(text)["total"], f"dry run of {scene}:\n{text[-3000:]}"
    cap = cluster.max_runtime_minutes()
    for job in jobs:
        if job["rule"] == "all":
            continue
        res = job["resources"]
        assert "mem_mb" in res and "runtime" in res, job
        runtime = int(float(res["runtime"]))
        assert 1 <= runtime <= cap, (
            f"{scene}: {job['rule']} asks for {runtime} min, over a typical walltime limit ({cap} min):"
            " SLURM refuses such a job. Cap it (common.smk: runtime_for, jamming.cluster); a stage"
            " that checkpoints resumes on the profile's retry"
        )
        assert 100 <= int(float(res["mem_mb"])) <= 256_000, job


def test_slurm_profile_is_opt_in():
    """The profile must not apply by itself: nothing in a default profile location."""
    assert not (REPO / "profiles" / "default").exists()
    profile = yaml.safe_load((REPO / "profiles/slurm/config.yaml").read_text())
    assert profile["executor"] == "slurm"
    assert profile["slurm-status-command"] == "squeue"
    assert profile["rerun-incomplete"] is True and profile["retries"] >= 1
    # Account and partition are the user's, never the repository's.
    text = json.dumps(profile)
    assert "slurm_account" not in text and "slurm_partition" not in text


# --- comparing two results trees by their numbers -------------------------------------


def _ignored(name: str) -> bool:
    """Provenance and wall-clock timings differ between runs by design."""
    return (
        name.startswith("provenance")
        or name == "seconds"
        or name.endswith("_seconds")
        or name == "timings"
    )


def _equal(a, b) -> bool:
    if isinstance(a, bytes):
        a = a.decode()
    if isinstance(b, bytes):
        b = b.decode()
    a_arr, b_arr = np.asarray(a), np.asarray(b)
    if a_arr.dtype.names or b_arr.dtype.names:
        if a_arr.dtype.names != b_arr.dtype.names or a_arr.shape != b_arr.shape:
            return False
        return all(_equal(a_arr[f], b_arr[f]) for f in a_arr.dtype.names if not _ignored(f))
    if a_arr.shape != b_arr.shape:
        return False
    if a_arr.dtype.kind in "fc" and b_arr.dtype.kind in "fc":
        return bool(np.array_equal(a_arr, b_arr, equal_nan=True))
    if a_arr.dtype.kind == "O" or b_arr.dtype.kind == "O":
        # Mixed columns (text with gaps read as NaN): equal where equal or both missing.
        return all(
            x == y or (pd.isna(x) and pd.isna(y)) for x, y in zip(a_arr.ravel(), b_arr.ravel())
        )
    return bool(np.array_equal(a_arr, b_arr))


def _hdf5_differences(path_a: Path, path_b: Path) -> list[str]:
    diffs = []
    with h5py.File(path_a) as fa, h5py.File(path_b) as fb:

        def compare(obj_a, obj_b, where):
            attrs_a = {k for k in obj_a.attrs if not _ignored(k)}
            attrs_b = {k for k in obj_b.attrs if not _ignored(k)}
            if attrs_a != attrs_b:
                diffs.append(f"{where}: attributes {sorted(attrs_a ^ attrs_b)} in one file only")
            for key in sorted(attrs_a & attrs_b):
                if not _equal(obj_a.attrs[key], obj_b.attrs[key]):
                    diffs.append(f"{where}@{key}: {obj_a.attrs[key]!r} != {obj_b.attrs[key]!r}")
            if isinstance(obj_a, h5py.Dataset):
                if not _equal(obj_a[()], obj_b[()]):
                    diffs.append(f"{where}: dataset values differ")
                return
            if set(obj_a) != set(obj_b):
                diffs.append(f"{where}: members {sorted(set(obj_a) ^ set(obj_b))} in one file only")
            for key in sorted(set(obj_a) & set(obj_b)):
                if not _ignored(key):
                    compare(obj_a[key], obj_b[key], f"{where}/{key}")

        compare(fa, fb, path_a.name)
    return diffs


def _json_strip(doc):
    if isinstance(doc, dict):
        return {k: _json_strip(v) for k, v in doc.items() if not _ignored(k)}
    if isinstance(doc, list):
        return [_json_strip(v) for v in doc]
    return doc


def _file_differences(path_a: Path, path_b: Path) -> list[str]:
    if path_a.suffix == ".h5":
        return _hdf5_differences(path_a, path_b)
    if path_a.suffix == ".csv":
        frame_a = pd.read_csv(path_a, comment="#")
        frame_b = pd.read_csv(path_b, comment="#")
        keep = [c for c in frame_a.columns if not _ignored(c)]
        if list(frame_a.columns) != list(frame_b.columns) or len(frame_a) != len(frame_b):
            return [f"{path_a.name}: columns or rows differ"]
        return [
            f"{path_a.name}:{c} differs"
            for c in keep
            if not _equal(frame_a[c].to_numpy(), frame_b[c].to_numpy())
        ]
    if path_a.suffix == ".json":
        a, b = (_json_strip(json.loads(p.read_text())) for p in (path_a, path_b))
        return [] if a == b else [f"{path_a.name}: JSON content differs"]
    # Figures and other binaries embed creation dates: they must exist and be non-empty.
    return [] if path_b.stat().st_size > 0 else [f"{path_b}: empty"]


def _compare_trees(reference: Path, other: Path) -> list[str]:
    """Differences between two results/ trees (files missing on either side, numbers)."""

    def files(root):
        return {
            p.relative_to(root)
            for p in root.rglob("*")
            if p.is_file() and not p.name.startswith(".")
        }

    ref_files, other_files = files(reference), files(other)
    diffs = [f"missing on the cluster: {p}" for p in sorted(ref_files - other_files)]
    diffs += [f"only on the cluster: {p}" for p in sorted(other_files - ref_files)]
    for rel in sorted(ref_files & other_files):
        diffs += [f"{rel}: {d}" for d in _file_differences(reference / rel, other / rel)]
    return diffs


def test_compare_trees_sees_a_changed_number_and_ignores_provenance(tmp_path):
    """The comparison that the cluster test relies on can fail, and only on numbers."""
    from jamming.io import hdf5_atomic, provenance, write_csv

    for name, value, created in (("a", 1.0, "x"), ("b", 1.0, "y"), ("c", 1.0 + 1e-15, "x")):
        root = tmp_path / name / "results"
        record = {**provenance("h", 0), "created_utc": created}
        with hdf5_atomic(root / "s.h5", "demo", record) as f:
            f.create_dataset(
                "table", data=np.array([(value, 0.5)], dtype=[("P", "f8"), ("seconds", "f8")])
            )
            f.attrs["seconds"] = len(created)
        frame = pd.DataFrame({"P": [value, 2.0], "seconds": [len(name), 0], "flag": ["", "low"]})
        write_csv(root / "t.csv", frame, "demo", record)
    assert _compare_trees(tmp_path / "a/results", tmp_path / "b/results") == []
    diffs = _compare_trees(tmp_path / "a/results", tmp_path / "c/results")
    assert any("s.h5" in d and "table" in d for d in diffs) and any("t.csv" in d for d in diffs)
    (tmp_path / "c/results/t.csv").unlink()
    assert "missing on the cluster: t.csv" in _compare_trees(
        tmp_path / "a/results", tmp_path / "c/results"
    )


# --- a real cluster ---------------------------------------------------------------------


def _start_cluster() -> tuple[Path, dict]:
    if os.geteuid() != 0:
        pytest.skip(
            f"cluster test: needs root to start munge/slurmctld/slurmd (running as uid {os.geteuid()})"
        )
    if not shutil.which("slurmctld") and not shutil.which("apt-get"):
        pytest.skip("cluster test: SLURM is not installed and there is no apt-get to install it")
    state = Path(tempfile.mkdtemp(prefix="jamming-slurm.", dir="/tmp"))
    deadline = time.monotonic() + 300
    while True:
        start = _run(["bash", str(SCRIPTS / "start_slurm.sh"), str(state)], cwd=REPO, timeout=600)
        if start.returncode != 75 or time.monotonic() > deadline:
            break
        time.sleep(5)  # another test cluster holds /etc/slurm/slurm.conf: wait for it
    if start.returncode == 77:
        shutil.rmtree(state, ignore_errors=True)
        pytest.skip("cluster test: " + start.stderr.strip().splitlines()[-1])
    if start.returncode != 0:
        _stop_cluster(state)
        pytest.fail(f"could not start the test cluster:\n{_tail(start)}")
    env = {
        **os.environ,
        "SLURM_CONF": str(state / "slurm.conf"),
        "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
        "NUMBA_NUM_THREADS": "1",
    }
    return state, env


def _stop_cluster(state: Path) -> None:
    stop = _run(
        ["bash", str(SCRIPTS / "stop_slurm.sh"), str(state), "--remove"], cwd=REPO, timeout=120
    )
    assert stop.returncode == 0, _tail(stop)


def _snakemake(
    cwd: Path, env: dict, configfile: Path, *args, slurm: bool, timeout: int = RUN_TIMEOUT
):
    cmd = _snakemake_command(configfile, *args, slurm=slurm, timeout=timeout)
    return _run(cmd, cwd=cwd, env=env, timeout=timeout + 60)


class _Background:
    """A local snakemake run started beside a SLURM one: the local reference of a
    comparison needs no cluster, and the SLURM run leaves cores idle while it submits
    and polls, so the two overlap instead of running one after the other."""

    def __init__(self, cwd: Path, env: dict, configfile: Path, *args, timeout=RUN_TIMEOUT):
        self.cmd = _snakemake_command(configfile, *args, slurm=False, timeout=timeout)
        self.timeout = timeout + 60
        self.out, self.err = tempfile.TemporaryFile("w+"), tempfile.TemporaryFile("w+")
        self.proc = subprocess.Popen(
            self.cmd, cwd=cwd, env=env, stdout=self.out, stderr=self.err, text=True
        )

    def result(self) -> subprocess.CompletedProcess:
        try:
            code = self.proc.wait(timeout=self.timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
        texts = []
        for handle in (self.out, self.err):
            handle.seek(0)
            texts.append(handle.read())
            handle.close()
        return subprocess.CompletedProcess(self.cmd, code, *texts)


def _snakemake_command(configfile: Path, *args, slurm: bool, timeout: int) -> list[str]:
    cmd = [str(SNAKEMAKE), "-s", str(REPO / "Snakefile"), "--configfile", str(configfile)]
    if slurm:
        cmd = [
            "timeout",
            "-s",
            "INT",
            "-k",
            "30",
            str(timeout),
            *cmd,
            "--workflow-profile",
            str(REPO / "profiles/slurm"),
            "--jobs",
            "4",
            *FAST_POLLING,
        ]
    else:
        cmd += ["--cores", "2"]
    return [*cmd, *args]


def _slurm_jobs(env: dict) -> list[tuple[str, str, str]]:
    """(job id, state, comment) of the cluster's jobs; the plugin's comment names the rule."""
    out = _run(["squeue", "-h", "-t", "all", "-o", "%i|%T|%k"], cwd=REPO, env=env, timeout=30)
    return [tuple(line.split("|", 2)) for line in out.stdout.splitlines() if line.count("|") == 2]


def _checkpoint_steps(folder: Path) -> dict[str, tuple[float, np.ndarray]]:
    """Ladder checkpoint files (jamming.io.StepStore: one per finished step): seconds, positions."""
    from jamming.io.store import read_fields

    steps = {}
    for path in sorted(folder.glob("k*.h5")):
        with h5py.File(path) as f:
            fields = read_fields(f)
            steps[path.stem] = (float(fields["seconds"]), fields["positions"])
    return steps


@pytest.fixture(scope="module")
def slurm_cluster():
    """One test cluster for the module's tests: they share the xdist group "slurm", so
    one worker runs them one after the other while the other workers go on (a cluster
    each would wait for the other's /etc/slurm/slurm.conf, a worker idle meanwhile)."""
    state, env = _start_cluster()
    try:
        yield env
    finally:
        _stop_cluster(state)
    assert not Path("/etc/slurm/slurm.conf").is_symlink() or not os.readlink(
        "/etc/slurm/slurm.conf"
    ).startswith(str(state))


def _job_env(cluster_env: dict, tmp_path: Path) -> dict:
    env = dict(cluster_env)
    # One compile cache for every run of a test (`make test` sets one for the whole
    # suite, warmed by the tests before), which the local and the SLURM runs share.
    env.setdefault("NUMBA_CACHE_DIR", str(tmp_path / "numba_cache"))
    return env


@pytest.mark.cluster
@pytest.mark.workflow
@pytest.mark.slow
@pytest.mark.xdist_group("slurm")
def test_ci_scene_on_slurm_and_fault_recovery(tmp_path, slurm_cluster):
    env = _job_env(slurm_cluster, tmp_path)
    _check_ci_scene(tmp_path, env)
    _check_cancel_and_resume(tmp_path, env)
    assert not [j for j in _slurm_jobs(env) if j[1] in ("PENDING", "RUNNING", "COMPLETING")]


def _check_ci_scene(tmp_path: Path, env: dict) -> None:
    ci = REPO / "configs/ci.yaml"
    local, remote = tmp_path / "local", tmp_path / "slurm"
    local.mkdir()
    remote.mkdir()
    reference = _Background(local, env, ci)
    # No retries here: a job of the tiny scene that fails once fails again, and the
    # count of submissions below must be one per job.
    run = _snakemake(remote, env, ci, "--retries", "0", slurm=True)
    done = reference.result()
    assert done.returncode == 0, "local run of configs/ci.yaml failed\n" + _tail(done)
    assert run.returncode == 0, "configs/ci.yaml on SLURM failed\n" + _tail(run)
    text = run.stdout + run.stderr
    submitted = re.findall(r"has been submitted with SLURM jobid (\d+)", text)
    stats = job_stats(text)
    n_jobs = stats["total"] - stats.get("all", 0)  # `all` has no action: it runs locally
    assert submitted and len(set(submitted)) == n_jobs, (
        f"{len(submitted)} SLURM jobs for {stats}\n{text[-3000:]}"
    )
    assert (local / "results").is_dir(), "the ci scene produced nothing"
    diffs = _compare_trees(local / "results", remote / "results")
    assert not diffs, "SLURM and local outputs differ:\n" + "\n".join(diffs[:40])


def _check_cancel_and_resume(tmp_path: Path, env: dict) -> None:
    """scancel a ladder job mid-series, rerun: finished steps are kept, result unchanged."""
    scene = yaml.safe_load((REPO / "configs/ci.yaml").read_text())
    scene = copy.deepcopy(scene)
    scene["seeds"] = [0]
    scene["systems"] = [{"d": 3, "N": 32}]
    # Many small steps, so that the job is still running when a few are checkpointed.
    scene["packing"]["n_per_decade"] = 200
    config = tmp_path / "fault.yaml"
    config.write_text(yaml.safe_dump(scene))
    target = "results/packings/d3/N32/seed0.h5"
    reference, remote = tmp_path / "fault_local", tmp_path / "fault_slurm"
    reference.mkdir()
    remote.mkdir()
    run = _snakemake(reference, env, config, target, slurm=False)
    assert run.returncode == 0, "uninterrupted local ladder failed\n" + _tail(run)

    partial = remote / (target + ".partial")
    cmd = [
        "timeout",
        "-s",
        "INT",
        "-k",
        "30",
        str(RUN_TIMEOUT),
        str(SNAKEMAKE),
        "-s",
        str(REPO / "Snakefile"),
        "--configfile",
        str(config),
        "--workflow-profile",
        str(REPO / "profiles/slurm"),
        "--jobs",
        "1",
        "--retries",
        "0",
        *FAST_POLLING,
        target,
    ]
    first = subprocess.Popen(
        cmd, cwd=remote, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    try:
        deadline = time.monotonic() + RUN_TIMEOUT
        while len(list(partial.glob("k*.h5"))) < 5:
            assert first.poll() is None, (
                "the ladder job ended before it could be cancelled:\n" + first.stdout.read()
            )
            assert time.monotonic() < deadline, "no ladder checkpoint appeared"
            time.sleep(0.1)
        running = [j for j in _slurm_jobs(env) if "rule_packings" in j[2] and j[1] == "RUNNING"]
        assert len(running) == 1, running
        cancel = _run(["scancel", running[0][0]], cwd=remote, env=env, timeout=30)
        assert cancel.returncode == 0, _tail(cancel)
        out, _ = first.communicate(timeout=RUN_TIMEOUT)
    finally:
        if first.poll() is None:
            first.send_signal(2)
            first.wait(timeout=60)
    assert first.returncode != 0, "snakemake did not notice the cancelled job:\n" + out[-3000:]
    assert "CANCELLED" in out, out[-3000:]
    assert not (remote / target).exists()
    kept = _checkpoint_steps(partial)
    assert len(kept) >= 5

    run = _snakemake(remote, env, config, target, slurm=True)
    assert run.returncode == 0, "rerun after scancel failed\n" + _tail(run)
    log = (remote / "logs/packings/d3/N32/seed0.log").read_text()
    assert f"resuming from {len(kept)} checkpointed steps" in log, log[:2000]
    assert not partial.exists(), "the checkpoint should be removed once the series is written"
    # Kept, not recomputed: a recomputed step would carry its own, new wall time.
    with h5py.File(remote / target) as f:
        for name, (seconds, positions) in kept.items():
            assert f[f"steps/{name}"].attrs["seconds"] == seconds, name
            np.testing.assert_array_equal(f[f"steps/{name}/positions"][()], positions)
        n_steps = len(f["steps"])
    assert n_steps > len(kept)
    diffs = _file_differences(reference / target, remote / target)
    assert not diffs, "resumed ladder differs from the uninterrupted one:\n" + "\n".join(diffs[:40])


# --- the slowest job through its checkpoints, on a real cluster ------------------------


@pytest.mark.cluster
@pytest.mark.workflow
@pytest.mark.slow
@pytest.mark.xdist_group("slurm")
def test_a_ladder_longer_than_its_walltime_ends_through_its_checkpoints(tmp_path, slurm_cluster):
    """The 24 h limit scaled down to SLURM's smallest, one minute: a ladder job that needs
    more is killed at its limit (TIMEOUT), resubmitted by the profile's retries, resumes
    from its step store each time, and ends with the series of an uninterrupted run."""
    _check_walltime_resume(tmp_path, _job_env(slurm_cluster, tmp_path))


# the walltime ladder takes ~90 s of steps alone, more beside its local reference, and
# each one-minute attempt keeps at least ~20 s of them
RETRIES_PAST_THE_WALLTIME = 12


def _check_walltime_resume(tmp_path: Path, env: dict) -> None:
    scene = yaml.safe_load((REPO / "configs/ci.yaml").read_text())
    scene["seeds"] = [0]
    scene["systems"] = [{"d": 3, "N": 512}]
    # ~1,750 steps of ~0.1 s: over a minute. Not more steps of a smaller N: an attempt
    # loads the whole step store and the last one writes the series, and at 17,000 steps
    # of N = 32 that alone took longer than the one-minute limit (every retry was killed
    # while resuming), a ratio of steps to limit no real job meets (~1,000 steps in 24 h).
    scene["packing"]["n_per_decade"] = 500
    config = tmp_path / "walltime.yaml"
    config.write_text(yaml.safe_dump(scene))
    target = "results/packings/d3/N512/seed0.h5"
    reference, remote = tmp_path / "walltime_local", tmp_path / "walltime_slurm"
    reference.mkdir()
    remote.mkdir()
    local = _Background(reference, env, config, target, timeout=2 * RUN_TIMEOUT)
    earlier = {j[0] for j in _slurm_jobs(env)}  # the cluster may have run another test's jobs
    run = _snakemake(
        remote,
        env,
        config,
        target,
        "--set-resources",
        "packings:runtime=1",
        "--retries",
        str(RETRIES_PAST_THE_WALLTIME),
        slurm=True,
        timeout=4 * RUN_TIMEOUT,
    )
    text = run.stdout + run.stderr
    done = local.result()
    assert done.returncode == 0, "uninterrupted local ladder failed\n" + _tail(done)
    with h5py.File(reference / target) as f:
        wall = float(np.sum(f["table"]["seconds"]))  # SLURM limits wall time
    assert wall > 60, f"the ladder took {wall:.0f} s: too short to outlast a 1-minute limit"
    assert run.returncode == 0, "the ladder did not end through its retries\n" + _tail(run)
    states = [j[1] for j in _slurm_jobs(env) if "rule_packings" in j[2] and j[0] not in earlier]
    assert states.count("TIMEOUT") >= 1 and len(states) >= 2, (states, text[-3000:])
    log = (remote / "logs/packings/d3/N512/seed0.log").read_text()
    assert re.search(r"resuming from \d+ checkpointed steps", log), log[:2000]
    diffs = _file_differences(reference / target, remote / target)
    assert not diffs, "the resumed ladder differs from the uninterrupted one:\n" + "\n".join(
        diffs[:40]
    )
