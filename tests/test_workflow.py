"""The workflow as a user runs it: dry runs of every scene, and the tiny scene end to end."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import h5py
import pytest
from conftest import GOODRICH_FILES

SCENES = ["config.yaml", "configs/ci.yaml", "configs/paper.yaml"]


def _snakemake(snakemake_bin, repo, cwd, *args, timeout=600):
    return subprocess.run(
        [str(snakemake_bin), "-s", str(repo / "Snakefile"), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.parametrize("scene", SCENES)
def test_dry_run_of_every_scene(tmp_path, repo, snakemake_bin, scene):
    run = _snakemake(snakemake_bin, repo, tmp_path, "-n", "--configfile", str(repo / scene))
    assert run.returncode == 0, run.stdout + run.stderr


def test_one_figure_rule_and_a_work_precision_rule_with_its_inputs(tmp_path, repo, snakemake_bin):
    """Six figures from one wildcard rule; the work-precision jobs read the reference
    packings and nothing in tests/ or benchmarks/."""
    run = _snakemake(
        snakemake_bin, repo, tmp_path, "-n", "-p", "--configfile", str(repo / "config.yaml")
    )
    assert run.returncode == 0, run.stdout + run.stderr
    text = run.stdout + run.stderr
    from jamming.figures import FIGURES

    figures = re.findall(r"jamming figure (\w+) ", text)
    assert sorted(figures) == sorted(FIGURES)
    assert re.search(r"^figure\s+6$", text, re.M), text[-2000:]
    blocks = [
        b
        for b in re.split(r"\n(?=(?:local)?rule \w+:)", text)
        if b.startswith("rule work_precision:")
    ]
    assert len(blocks) == 2
    for block in blocks:
        assert "jamming work-precision" in block
        assert "tests/" not in block and "benchmarks/" not in block.replace(
            "results/benchmarks/", ""
        )
    forcevolume = next(b for b in blocks if "work-precision forcevolume" in b)
    inputs = re.search(r"^\s+input: (.*)$", forcevolume, re.M).group(1).split(", ")
    assert sorted(Path(p).name for p in inputs) == sorted(GOODRICH_FILES)
    assert all(Path(p).parent == repo / "data" / "goodrich_packings" for p in inputs)


def test_plain_run_is_local_not_slurm(tmp_path, repo, snakemake_bin):
    run = _snakemake(
        snakemake_bin, repo, tmp_path, "-n", "--configfile", str(repo / "configs/ci.yaml")
    )
    assert run.returncode == 0
    assert "slurm" not in (run.stdout + run.stderr).lower()


@pytest.mark.workflow
@pytest.mark.slow
def test_ci_scene_end_to_end(tmp_path, repo, snakemake_bin):
    """Every target of the tiny scene is produced and carries provenance."""
    run = _snakemake(
        snakemake_bin,
        repo,
        tmp_path,
        "--cores",
        "2",
        "--configfile",
        str(repo / "configs/ci.yaml"),
        timeout=1200,
    )
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-4000:]
    report = _snakemake(
        snakemake_bin, repo, tmp_path, "--cores", "1", "--configfile",
        str(repo / "configs/ci.yaml"), "--report", "results/report.html", timeout=600,
    )  # fmt: skip
    text = report.stdout + report.stderr
    assert report.returncode == 0, text[-4000:]
    # docutils reports its problems in the log and carries on: any of them fails the test
    assert not re.search(r"\((INFO|WARNING|ERROR|SEVERE)/\d\)", text), text[-4000:]
    assert (tmp_path / "results/report.html").stat().st_size > 0
    results = tmp_path / "results"
    produced = [p for p in results.rglob("*") if p.is_file()]
    assert produced, "the ci scene produced no files"
    for path in produced:
        if path.suffix == ".h5":
            with h5py.File(path) as f:
                assert f.attrs["provenance_git_commit"], path
                assert f.attrs["provenance_config_hash"], path
        elif path.suffix == ".csv":
            head = path.read_text().splitlines()[:12]
            assert any(line.startswith("# config_hash:") for line in head), path
    shutil.rmtree(results)


# ------------------------------------------------------------------ the report's captions


def _captions(repo, scene):
    """(name, reStructuredText) of every caption the report renders, as snakemake renders it."""
    from types import SimpleNamespace

    import jinja2
    import yaml

    from jamming.config import validate_scene

    config = validate_scene(yaml.safe_load((repo / scene).read_text()))
    env = jinja2.Environment(trim_blocks=True, lstrip_blocks=True)  # snakemake's settings
    report = repo / "workflow" / "report"
    figures = re.findall(
        r'^    "(\w+)": \{', (repo / "workflow/rules/figures.smk").read_text(), re.M
    )
    assert "fig1_method" in figures and "entropy_comparison" in figures
    jobs = [("workflow.rst", {}), ("summary.rst", {})]
    jobs += [("figure.rst", {"name": name}) for name in figures]
    jobs += [("work_precision.rst", {"stage": s}) for s in ("forcevolume", "angoricity")]
    for caption, wildcards in jobs:
        snakemake = SimpleNamespace(config=config, wildcards=SimpleNamespace(**wildcards))
        text = env.from_string((report / caption).read_text()).render(snakemake=snakemake)
        yield f"{caption} {wildcards}", text


def _publish(text):
    """docutils as snakemake calls it, but any message of level >= 1 (info) stops it."""
    import io

    from docutils.core import publish_parts

    stream = io.StringIO()
    overrides = {"halt_level": 1, "report_level": 1, "warning_stream": stream}
    publish_parts(text, writer="html", settings_overrides=overrides)
    return stream.getvalue()


@pytest.mark.parametrize("scene", SCENES)
def test_every_report_caption_is_clean_restructuredtext(repo, scene):
    """`Undefined substitution referenced: "f"` ended every report build (issue 19.1)."""
    from docutils.utils import SystemMessage

    for name, text in _captions(repo, scene):
        assert text.strip(), name
        try:
            assert _publish(text) == "", name
        except SystemMessage as exc:
            pytest.fail(f"{name}: {exc}")
    # the check sees the old mistake
    with pytest.raises(SystemMessage, match='Undefined substitution referenced: "f"'):
        _publish("line width proportional to |f|.")


def test_a_missing_scene_file_is_one_line_from_make(repo):
    """`snakemake --configfile missing.yaml` ends in a 26-line traceback (issue 19.6)."""
    for target in ("figures", "report", "docs"):
        run = subprocess.run(
            [
                "make",
                "--no-print-directory",
                "-C",
                str(repo),
                target,
                "SCENE=configs/no-such-scene.yaml",
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert run.returncode == 2, run.stdout + run.stderr
        lines = [line for line in run.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
        assert "scene file 'configs/no-such-scene.yaml' not found" in lines[0]
        assert run.stdout.strip() == ""  # nothing ran
