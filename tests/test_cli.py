"""The `jamming` console script: help, version, and one-line errors for bad input."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from jamming import __version__

JAMMING = Path(sys.executable).parent / "jamming"


def test_version():
    run = subprocess.run([str(JAMMING), "--version"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0
    assert run.stdout.strip() == f"jamming {__version__}"


def test_help_lists_every_stage_command():
    from jamming.cli import build_parser

    commands = build_parser()._subparsers._group_actions[0].choices
    stages = {
        "packings",
        "rigidity",
        "forcevolume",
        "localpressure",
        "angoricity",
        "scaling",
        "figure",
    }
    assert stages | {"work-precision", "cluster-estimate"} <= set(commands)
    assert "ladder" not in commands  # the stage has one name: packings
    run = subprocess.run([str(JAMMING), "--help"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0
    for name in commands:
        assert name in run.stdout
        sub = subprocess.run(
            [str(JAMMING), name, "--help"], capture_output=True, text=True, timeout=60
        )
        assert sub.returncode == 0 and "usage" in sub.stdout


def test_unknown_command_fails():
    run = subprocess.run(
        [str(JAMMING), "no-such-command"], capture_output=True, text=True, timeout=60
    )
    assert run.returncode == 2


def test_numba_cache_directory_follows_the_sources(tmp_path):
    """Each version of the package's sources compiles into its own Numba cache, so a
    cached kernel never links against a stale kernel of another module."""
    import jamming

    package = Path(jamming.__file__).resolve().parent
    copy = tmp_path / "src" / "jamming"
    shutil.copytree(package, copy, ignore=shutil.ignore_patterns("__pycache__"))
    probe = "import os, jamming; print(os.environ['NUMBA_CACHE_DIR'])"

    def cache_dir(**env):
        run_env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
        run_env.update(PYTHONPATH=str(copy.parent), **env)
        out = subprocess.run(
            [sys.executable, "-c", probe], env=run_env, capture_output=True, text=True, check=True
        )
        return Path(out.stdout.strip())

    first = cache_dir(NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    assert first.parent == tmp_path / "cache" and first.name.startswith("jamming-")
    # a child process inherits the tagged directory and keeps it (no nesting)
    assert cache_dir(NUMBA_CACHE_DIR=str(first)) == first
    (copy / "packings" / "neighbors.py").write_text(
        (copy / "packings" / "neighbors.py").read_text() + "\n# edited\n"
    )
    second = cache_dir(NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    assert second.parent == first.parent and second != first
    # without NUMBA_CACHE_DIR the package's own __pycache__ holds the tagged directory
    assert cache_dir().parent == copy / "__pycache__"


def test_work_precision_command_places_table_and_charts(tmp_path, monkeypatch, goodrich_dir):
    """`jamming work-precision <stage>` calls the stage's work_precision and puts the table in
    --out and the charts in --figures (stand-ins for the benchmarks themselves)."""
    import jamming.angoricity.workprecision as ang
    import jamming.forcevolume.workprecision as fv
    from jamming.cli import main

    calls = {}

    def stand_in(stage):
        def work_precision(out_dir, *args):
            calls[stage] = args
            (out_dir / f"{stage}.csv").write_text("x\n")
            for fmt in ("pdf", "png"):
                (out_dir / f"work_precision_{stage}.{fmt}").write_text(fmt)

        return work_precision

    monkeypatch.setattr(fv, "work_precision", stand_in("forcevolume"))
    monkeypatch.setattr(ang, "work_precision", stand_in("angoricity"))
    bench, figures = tmp_path / "benchmarks", tmp_path / "figures"
    assert (
        main(
            [
                "work-precision",
                "forcevolume",
                "--quick",
                "--out",
                str(bench),
                "--figures",
                str(figures),
                "--references",
                str(goodrich_dir),
                "--config-hash",
                "cafe",
            ]
        )
        == 0
    )
    references, quick, record = calls["forcevolume"]
    assert references == goodrich_dir and quick is True and record["config_hash"] == "cafe"
    assert (
        main(["work-precision", "angoricity", "--out", str(bench), "--figures", str(figures)]) == 0
    )
    assert calls["angoricity"][0] is False
    assert sorted(p.name for p in bench.iterdir()) == ["angoricity.csv", "forcevolume.csv"]
    assert sorted(p.name for p in figures.iterdir()) == [
        f"work_precision_{s}.{f}" for s in ("angoricity", "forcevolume") for f in ("pdf", "png")
    ]
    assert (
        main(
            [
                "work-precision",
                "forcevolume",
                "--out",
                str(bench),
                "--references",
                str(tmp_path / "none"),
            ]
        )
        == 2
    )
