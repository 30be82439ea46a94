"""Scene configuration: schema validation with defaults, and the cross-key checks.

The Snakefile calls :func:`load_scene` semantics through snakemake's own ``validate``
(defaults filled in from ``workflow/schemas/config.schema.yaml``) and then
:func:`check_scene`; the CLI and tests call :func:`validate_scene`, which does both.
A bad value stops everything before any job starts, with a message that names the key,
the value and what was allowed.

Three layers, so that nothing a job would refuse later passes here: the schema (types,
bounds; every number finite and of its exact type), the cross-key checks of
:func:`check_scene`, and the stages' own settings classes, built from the scene
(:func:`check_stage_settings`: whatever bound a class enforces when a job makes it is
enforced here too, by the same code, with the config section named). Last, the memory a
job of the scene needs at least (:mod:`jamming.cluster`) must fit in what this machine
offers.

This module must not run any stage.
"""

from __future__ import annotations

import copy
import functools
import math
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from jamming.constants import (
    base_box_length,
    box_is_wide_enough,
    diameter_growth,
    largest_diameter,
    smallest_n,
)

SCHEMA_PATH = Path(__file__).resolve().parents[2] / "workflow" / "schemas" / "config.schema.yaml"


class ConfigError(ValueError):
    """A scene configuration value is missing, of the wrong type or out of range."""


@functools.lru_cache(maxsize=1)
def _schema() -> dict:
    return yaml.safe_load(SCHEMA_PATH.read_text())


def default(key: str) -> Any:
    """The schema's default of a dotted config key, e.g. ``default("packing.P_max")``.

    The schema is the only place defaults live: the command line and the settings
    classes take theirs from here.
    """
    node: dict = _schema()
    for part in key.split("."):
        try:
            node = node["properties"][part]
        except KeyError:
            raise KeyError(f"config key {key!r} is not in {SCHEMA_PATH.name}") from None
    if "default" not in node:
        raise KeyError(f"config key {key!r} has no default in {SCHEMA_PATH.name}")
    return copy.deepcopy(node["default"])


def section_defaults(section: str) -> dict:
    """Every default of one config section, e.g. ``section_defaults("forcevolume")``."""
    props = _schema()["properties"][section]["properties"]
    return {key: copy.deepcopy(sub["default"]) for key, sub in props.items() if "default" in sub}


def _path(error) -> str:
    parts = [str(p) for p in error.absolute_path]
    return ".".join(parts) if parts else "(top level)"


def _types(sub: Mapping[str, Any]) -> set[str]:
    kind = sub.get("type", [])
    return {kind} if isinstance(kind, str) else set(kind)


def _walk(config: Any, schema: Mapping[str, Any], path: str = ""):
    """Yield (parent, key, value, sub-schema, dotted path) of every value the schema types."""
    if isinstance(config, dict):
        props = schema.get("properties", {})
        for key, value in config.items():
            if key in props:
                sub = props[key]
                where = f"{path}.{key}" if path else key
                yield config, key, value, sub, where
                yield from _walk(value, sub, where)
    elif isinstance(config, list) and isinstance(schema.get("items"), dict):
        for index, value in enumerate(config):
            where = f"{path}.{index}"
            yield config, index, value, schema["items"], where
            yield from _walk(value, schema["items"], where)


def _coerce_numbers(config: dict, schema: Mapping[str, Any]) -> None:
    """Numbers that YAML read as strings (PyYAML reads ``1e-2`` as a string) become floats.

    YAML 1.1 wants a decimal point in a float (``1.0e-2``); people write ``1e-2``. A string
    that parses as a float where the schema wants a number is that number; one that does
    not parse is left for the schema to refuse.
    """
    for parent, key, value, sub, _ in list(_walk(config, schema)):
        if isinstance(value, str) and "number" in _types(sub):
            try:
                parent[key] = float(value)
            except ValueError:
                pass


def _check_exact_types(config: dict, schema: Mapping[str, Any]) -> None:
    """Every number finite, every integer an integer: JSON Schema lets 1.0 pass as an
    integer and NaN or infinity pass every bound, and both break a job much later."""
    for _, _, value, sub, where in _walk(config, schema):
        types = _types(sub)
        if isinstance(value, bool) or value is None:
            continue
        if types == {"integer"} or types == {"integer", "null"}:
            if not isinstance(value, int):
                raise ConfigError(
                    f"config key '{where}': {value!r} is not an integer (expected an integer"
                    f" such as {int(value) if isinstance(value, float) and math.isfinite(value) else 1},"
                    " without a decimal point)"
                )
        if "number" in types and isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"config key '{where}': {value!r} is not a finite number")


def apply_schema(config: Mapping[str, Any]) -> dict:
    """Validate against the JSON schema and fill in defaults (like snakemake's validate)."""
    import jsonschema

    config = copy.deepcopy(dict(config))
    schema = _schema()
    _coerce_numbers(config, schema)
    validator_cls = jsonschema.validators.validator_for(schema)

    def fill_defaults(validator, properties, instance, schema_):
        if isinstance(instance, dict):
            for key, sub in properties.items():
                if "default" in sub and key not in instance:
                    instance[key] = copy.deepcopy(sub["default"])
        yield from validator_cls.VALIDATORS["properties"](validator, properties, instance, schema_)

    filling = jsonschema.validators.extend(validator_cls, {"properties": fill_defaults})
    _check_exact_types(config, schema)
    errors = sorted(filling(schema).iter_errors(config), key=lambda e: list(e.absolute_path))
    if errors:
        first = errors[0]
        message = first.message
        if "is not of type 'number'" in message:
            message += " (write numbers as 0.01, 1.0e-2 or 1e-2)"
        raise ConfigError(f"config key '{_path(first)}': {message}")
    return config


def system_packing(config: Mapping[str, Any], d: int, n: int) -> dict[str, Any]:
    """The ``packing`` section of a validated scene as system (d, n) runs it: with the
    system's own ``P_max`` where it lists one (a box that limits the top of its ladder)."""
    packing = dict(config["packing"])
    for system in config["systems"]:
        if int(system["d"]) == int(d) and int(system["N"]) == int(n) and "P_max" in system:
            packing["P_max"] = system["P_max"]
    return packing


def _check_box(d: int, n: int, key: str, P_max: float) -> None:
    if not box_is_wide_enough(d, n, P_max):
        raise ConfigError(
            f"config key '{key}': N={n} gives a box of side {base_box_length(d, n):.2f} in d={d},"
            f" too small for particles of diameter up to"
            f" {largest_diameter(d) * diameter_growth(d, P_max):.3f} at P={P_max:g} (a particle"
            f" would overlap two images of one partner; use N >= {smallest_n(d, P_max)})"
        )


def check_scene(config: Mapping[str, Any]) -> None:
    """Checks that relate several keys; raises ConfigError naming the key and the value."""
    m = config["localpressure"]["m"]
    seen = set()
    for index, system in enumerate(config["systems"]):
        d, n = system["d"], system["N"]
        key = f"systems[{index}]"
        if (d, n) in seen:
            raise ConfigError(f"config key '{key}': (d={d}, N={n}) is listed twice")
        seen.add((d, n))
        if n < d + 2:
            raise ConfigError(
                f"config key '{key}.N': N={n} is too small for d={d} (expected N >= d + 2)"
            )
        if m >= n:
            raise ConfigError(
                f"config key 'localpressure.m': m={m} must be smaller than N={n} of {key}"
                f" (a cluster is a particle and its m nearest neighbours; expected m <= N - 1)"
            )
        P_max = system_packing(config, d, n)["P_max"]
        if "P_max" in system and not (
            config["packing"]["P_start"] < P_max <= config["packing"]["P_max"]
        ):
            raise ConfigError(
                f"config key '{key}.P_max': P_max={P_max:g} must lie above packing.P_start="
                f"{config['packing']['P_start']:g} and at most packing.P_max="
                f"{config['packing']['P_max']:g}"
            )
        _check_box(d, n, f"{key}.N", P_max)
    fig1 = config["figure1"]
    # the Figure 1 series only goes down from P_start
    _check_box(fig1["d"], fig1["N"], "figure1.N", config["packing"]["P_start"])
    pk = config["packing"]
    if not pk["P_floor"] < pk["P_start"] < pk["P_max"]:
        raise ConfigError(
            "config keys 'packing.P_floor', 'packing.P_start', 'packing.P_max': expected"
            f" P_floor < P_start < P_max, got {pk['P_floor']:g}, {pk['P_start']:g}, {pk['P_max']:g}"
        )
    ang = config["angoricity"]
    if ang["main_estimator"] not in ang["estimators"]:
        raise ConfigError(
            f"config key 'angoricity.main_estimator': {ang['main_estimator']!r} is not one of"
            f" angoricity.estimators {ang['estimators']}"
        )
    if (
        ang["fit_P_min"] is not None
        and ang.get("fit_P_max") is not None
        and not ang["fit_P_min"] < ang["fit_P_max"]
    ):
        raise ConfigError(
            "config keys 'angoricity.fit_P_min', 'angoricity.fit_P_max': expected fit_P_min <"
            f" fit_P_max, got {ang['fit_P_min']:g} and {ang['fit_P_max']:g}"
        )
    fv = config["forcevolume"]
    if fv["exact_max_delta_z"] > fv["max_delta_z"]:
        raise ConfigError(
            "config key 'forcevolume.exact_max_delta_z': expected at most forcevolume.max_delta_z"
            f"={fv['max_delta_z']}, got {fv['exact_max_delta_z']}"
        )
    if config["rigidity"]["sss_max_delta_z"] < fv["max_delta_z"]:
        raise ConfigError(
            "config key 'rigidity.sss_max_delta_z': the force volume needs the SSS basis up to"
            f" forcevolume.max_delta_z={fv['max_delta_z']}, got {config['rigidity']['sss_max_delta_z']}"
        )
    from jamming.rigidity.series import basis_covers

    rigidity_cap = config["rigidity"]["sss_max_per_delta_z"]
    fv_cap = fv["max_per_delta_z"] or 0  # null = no cap, as 0
    if not basis_covers(rigidity_cap, fv_cap):
        if fv_cap == 0:
            picks = (
                f"every step with Delta Z <= {fv['max_delta_z']}"
                f" (forcevolume.max_per_delta_z={fv['max_per_delta_z']}: no cap)"
            )
            expected, where = "0", "only at some of them"
        else:
            picks = (
                f"forcevolume.max_per_delta_z={fv_cap} steps of each Delta Z, chosen by that cap"
            )
            expected = f"0 (every step) or {fv_cap} (the same steps)"
            where = "at other steps"
        raise ConfigError(
            "config key 'rigidity.sss_max_per_delta_z': the force volume needs the SSS basis"
            f" at {picks}, and a cap of {rigidity_cap} stores it {where}; expected"
            f" {expected}, got {rigidity_cap}"
        )
    main = config["figures"].get("main_system")
    if main is not None and (main["d"], main["N"]) not in seen:
        raise ConfigError(
            f"config key 'figures.main_system': (d={main['d']}, N={main['N']}) is not one of the"
            f" scene's systems {sorted(seen)}"
        )
    check_stage_settings(config)
    check_memory(config)


def _stage_settings(config: Mapping[str, Any]):
    """(where, builder) of every settings object a job of the scene makes from it."""
    from jamming.angoricity.settings import AngoricitySettings
    from jamming.forcevolume.series import SeriesSettings
    from jamming.packings.settings import LadderSettings
    from jamming.scaling.system import FitOptions

    seed = config["seeds"][0]
    packing = config["packing"]
    for index, system in enumerate(config["systems"]):
        d, n = system["d"], system["N"]
        yield (
            f"config section 'packing' (for systems[{index}]: d={d}, N={n})",
            lambda d=d, n=n: LadderSettings.from_config(d, n, seed, packing),
        )
    fig1 = config["figure1"]
    extra = {"stop_delta_z": fig1["stop_delta_z"]} if "stop_delta_z" in fig1 else {}
    yield (
        f"config sections 'figure1' and 'packing' (d={fig1['d']}, N={fig1['N']})",
        lambda: LadderSettings.from_config(fig1["d"], fig1["N"], fig1["seed"], packing, **extra),
    )
    yield (
        "config section 'forcevolume'",
        lambda: SeriesSettings.from_config(config["forcevolume"], seed=seed),
    )
    yield (
        "config section 'angoricity'",
        lambda: AngoricitySettings.from_config(config["angoricity"]),
    )
    yield ("config section 'scaling'", lambda: FitOptions.from_config(config))
    if "thinning" in config:
        from jamming.thinning.settings import check_config as check_thinning

        yield ("config section 'thinning'", lambda: check_thinning(config))


def check_stage_settings(config: Mapping[str, Any]) -> None:
    """Build every stage's settings from the scene, as its jobs will; ConfigError if one refuses.

    The settings classes check their own bounds when made (``__post_init__``); doing it
    here finds a value that passes the schema but would stop every job of a stage, before
    the first one starts.
    """
    for where, build in _stage_settings(config):
        try:
            build()
        except (ValueError, TypeError) as exc:
            raise ConfigError(f"{where}: {exc}") from None


def check_memory(config: Mapping[str, Any]) -> None:
    """Every job of the scene needs less memory than this machine offers (jamming.cluster)."""
    from jamming.memory import format_mb, memory_limit, scene_memory_problems

    problems = scene_memory_problems(config)
    if problems:
        key, what, need = max(problems, key=lambda p: p[2])
        limit, source = memory_limit()
        raise ConfigError(
            f"config key '{key}': {what} needs at least {format_mb(need)} of memory, more than"
            f" the {format_mb(limit)} available ({source}); use a smaller value, or set"
            " JAMMING_MAX_MEMORY_MB to the memory of the machines that run the jobs"
        )


def validate_scene(config: Mapping[str, Any]) -> dict:
    """Schema validation with defaults, then the cross-key checks; returns the full config."""
    full = apply_schema(config)
    if "main_system" not in full["figures"]:
        first = full["systems"][0]
        full["figures"]["main_system"] = {"d": first["d"], "N": first["N"]}
    check_scene(full)
    return full


def load_scene(path: str | Path) -> dict:
    """Read a scene YAML file and validate it."""
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: expected a YAML mapping at the top level")
    return validate_scene(raw)


def prepare_job_environment(workdir: str | Path = ".") -> None:
    """Environment that every workflow job inherits (called once by the Snakefile).

    - ``NUMBA_CACHE_DIR`` per run directory: Numba's on-disk cache can race between
      jobs of different checkouts.
    - The ``jamming`` command of the interpreter snakemake runs in comes first on PATH,
      also when that environment was not activated (with ``--sdm conda`` the rule's
      conda environment is put in front of it again).
    - One BLAS/OpenMP thread per job unless a rule sets more: jobs already run in
      parallel, and oversubscribed BLAS threads made small solves ten times slower.
    """
    os.environ.setdefault(
        "NUMBA_CACHE_DIR", str(Path(workdir).resolve() / ".snakemake" / "numba_cache")
    )
    bindir = os.path.dirname(sys.executable)
    path = os.environ.get("PATH", "")
    if path.split(os.pathsep)[0] != bindir:
        os.environ["PATH"] = bindir + os.pathsep + path
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
