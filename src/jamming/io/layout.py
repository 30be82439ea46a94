"""The workflow's file layout, as a check that a file is where the workflow expects it.

What a file is about (d, N, seed) is read from its attributes, never from its path. The
workflow still puts every stage file at a path that names it:
``results/<stage>/d{d}/N{N}/seed{seed}.<ext>`` for a series and
``results/<stage>/d{d}/N{N}[_<what>].<ext>`` for a system. A file copied to another
system's path (a d = 3 series under ``d2/``) would be mixed into the wrong fit by a
reader that trusts its attributes alone, so every checked reader of :mod:`jamming.io`
refuses a file whose attributes disagree with the path it was found at
(``jamming.io.check_layout``, which raises ``LayoutError`` with the message of
:func:`layout_mismatch`). A path outside the layout (a test's ``series0.csv``) names
nothing and is not checked.

This module must not read files: it compares a path with attributes already read.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["layout_mismatch", "path_system"]

_SEED_NAME = re.compile(r"seed(\d+)\.[A-Za-z0-9]+")
_SYSTEM_NAME = re.compile(r"N(\d+)(?:_[A-Za-z][A-Za-z0-9]*)?\.[A-Za-z0-9]+")
_D_DIR = re.compile(r"d(\d+)")
_N_DIR = re.compile(r"N(\d+)")


def path_system(path: str | os.PathLike) -> dict[str, int]:
    """What the workflow layout says about the file at ``path``: {d, N, seed}, {d, N} or {}."""
    path = Path(path)
    parts = path.parts
    name = path.name
    seed = _SEED_NAME.fullmatch(name)
    if seed and len(parts) >= 3:
        n_dir, d_dir = _N_DIR.fullmatch(parts[-2]), _D_DIR.fullmatch(parts[-3])
        if n_dir and d_dir:
            return {"d": int(d_dir[1]), "N": int(n_dir[1]), "seed": int(seed[1])}
        return {}
    system = _SYSTEM_NAME.fullmatch(name)
    if system and len(parts) >= 2:
        d_dir = _D_DIR.fullmatch(parts[-2])
        if d_dir:
            return {"d": int(d_dir[1]), "N": int(system[1])}
    return {}


def _as_int(value: Any) -> int | None:
    if isinstance(value, bytes):
        value = value.decode()
    if isinstance(value, bool):
        return None
    try:
        number = int(str(value).strip()) if isinstance(value, str) else int(value)
    except (TypeError, ValueError, OverflowError):
        return None
    return number


def layout_mismatch(path: str | os.PathLike, attrs: Mapping[str, Any]) -> str | None:
    """Why ``attrs`` (a d, N or seed) contradict the workflow ``path``, or None if they do not.

    Only the keys that both the path names and the attributes record (as integers) are
    compared.
    """
    expected = path_system(path)
    wrong = []
    for key, want in expected.items():
        if key not in attrs:
            continue
        got = _as_int(attrs[key])
        if got is not None and got != want:
            wrong.append((key, got, want))
    if not wrong:
        return None
    recorded = ", ".join(f"{k}={g}" for k, g, _ in wrong)
    where = ", ".join(f"{k}={w}" for k, _, w in wrong)
    return (
        f"{path}: the file records {recorded}, but the workflow keeps it at the path of"
        f" {where} (a file copied or moved from another system or series?); put it at"
        " the path of what it records, or rerun the stage that writes it"
    )
