"""``jamming cluster-estimate``: jobs and core-hours a scene needs on a cluster.

Reads and validates a scene file, prints the estimate of :func:`jamming.cluster.scene_estimate`
per stage. Argument checks only; the arithmetic is in ``jamming.cluster``.
"""

from __future__ import annotations

from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "cluster-estimate",
        help="jobs and core-hours of a scene on a cluster (profiles/slurm)",
        description=(
            "Per stage: number of jobs, expected core-hours (the cost model of jamming.cluster),"
            " and the core-hours of walltime the jobs request on their first attempt."
        ),
    )
    p.add_argument("scene", type=Path, help="scene file, e.g. configs/paper.yaml")
    p.set_defaults(func=run)


def run(args) -> int:
    from jamming.cluster import scene_estimate
    from jamming.config import load_scene

    if not args.scene.exists():
        raise ValueError(f"{args.scene}: no such scene file")
    estimate = scene_estimate(load_scene(args.scene))
    print(f"{'stage':<14}{'jobs':>7}{'core-hours':>13}{'requested':>12}")
    for stage, row in estimate.items():
        print(
            f"{stage:<14}{row['jobs']:>7.0f}{row['core_hours']:>13.1f}{row['requested_core_hours']:>12.1f}"
        )
    total = {
        key: sum(row[key] for row in estimate.values())
        for key in ("jobs", "core_hours", "requested_core_hours")
    }
    print(
        f"{'total':<14}{total['jobs']:>7.0f}{total['core_hours']:>13.1f}{total['requested_core_hours']:>12.1f}"
    )
    return 0
