"""Rule packings as Snakemake runs it: every packing key of the scene on the command
line, and the Figure 1 series (and only it) stopped at figure1.stop_delta_z."""

from __future__ import annotations

import re
import subprocess

import pytest
import yaml

from jamming.config import section_defaults


def _commands(snakemake_bin, repo, cwd, scene):
    run = subprocess.run(
        [
            str(snakemake_bin),
            "-s",
            str(repo / "Snakefile"),
            "-n",
            "-p",
            "--configfile",
            str(repo / scene),
        ],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    return re.findall(r"jamming packings (.*?) --config-hash", run.stdout + run.stderr)


@pytest.mark.parametrize("scene", ["config.yaml", "configs/ci.yaml"])
def test_rule_passes_every_packing_key_and_stops_only_the_figure1_series(
    tmp_path, repo, snakemake_bin, scene
):
    config = yaml.safe_load((repo / scene).read_text())
    figure1 = {**section_defaults("figure1"), **config.get("figure1", {})}
    commands = _commands(snakemake_bin, repo, tmp_path, scene)
    assert commands
    packing = {**section_defaults("packing"), **config["packing"]}
    fig1 = f"--d {figure1['d']} --N {figure1['N']} --seed {figure1['seed']} "
    stopped = [c for c in commands if "--stop-delta-z" in c]
    assert len(stopped) == 1 and stopped[0].startswith(fig1)
    assert f"--stop-delta-z {figure1['stop_delta_z']}" in stopped[0]
    for command in commands:
        assert f"--P-min {packing['P_min']}" in command
        assert f"--P-max {packing['P_max']}" in command
        assert f"--protocol {packing['protocol']}" in command
        assert f"--isostatic-decades {packing['isostatic_decades']}" in command
