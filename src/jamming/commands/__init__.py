"""Command-line adapters, one module per stage: parse arguments, call the package, write files.

Each module exposes ``register(subparsers)``. No science lives here. Besides ``func``, a
command declares with ``set_defaults`` what :mod:`jamming.cli` checks before its work:

- ``outputs=("out", ...)``: the argument dests that name files it writes, and
  ``output_dirs=(...)`` those that name folders (must be writable);
- ``memory="<stage>"``: its memory need is the stage's lower bound of
  :func:`jamming.memory.memory_need_mb`, with the sizes taken from its arguments and
  input files by :func:`memory_need` (refused above :func:`jamming.memory.memory_limit`).
"""

from __future__ import annotations

import os
from pathlib import Path


def add_config_hash(parser) -> None:
    """The ``--config-hash`` option every stage command takes for its provenance."""
    parser.add_argument(
        "--config-hash",
        default=None,
        help="hash of the workflow config, recorded in the output's provenance",
    )


def _system(path, kind: str) -> tuple[int, int]:
    """(d, N) recorded in a stage file's root attributes."""
    from jamming.io import FileFormatError, open_hdf5

    with open_hdf5(path, kind) as f:
        try:
            return int(f.attrs["d"]), int(f.attrs["N"])
        except (KeyError, TypeError, ValueError):
            raise FileFormatError(f"{path}: does not record d and N among its attributes") from None


def memory_need(stage: str, args) -> tuple[float, str]:
    """(MB at least, what) of the job ``args`` of ``stage`` (see jamming.cluster)."""
    from jamming.memory import BASE_MEMORY_MB, MB, memory_need_mb

    if stage == "packings":
        need = memory_need_mb("packings", args.d, args.N)
        return need, f"a packings series of d={args.d}, N={args.N}"
    if stage == "localpressure":
        from jamming.packings.series import load_series

        series = load_series(args.input)
        d, N = int(series.attrs["d"]), int(series.attrs["N"])
        steps = len(series.table)
        config = {"localpressure": {"n_clusters": args.n_clusters, "m": args.m}}
        need = memory_need_mb("localpressure", d, N, config, steps=steps)
        return need, f"--n-clusters {args.n_clusters} on {steps} ladder steps of {args.input}"
    if stage == "forcevolume":
        d, N = _system(args.rigidity, "rigidity_series")
        config = {"forcevolume": {"n_particles": args.n_particles, "max_delta_z": args.max_delta_z}}
        need = memory_need_mb("forcevolume", d, N, config)
        return need, f"--n-particles {args.n_particles} on (d={d}, N={N})"
    if stage == "angoricity":
        # All the local pressures of all series are held at once: at least their size on disk.
        size = sum(os.path.getsize(p) for p in args.inputs if Path(p).is_file())
        return BASE_MEMORY_MB + size / MB, f"the {len(args.inputs)} local-pressure inputs"
    raise ValueError(f"no memory model for stage {stage!r}")
