"""Loading a run configuration: TOML files and nested dicts into a scenarios.run_config.RunConfig,
its family's own tables included.

This module sits above the scenario families (it asks the registry, scenarios.families, which
tables run.scenario's family declares); the configuration itself (scenarios.run_config) sits below
them. Tables: the core ones ([run], [scene], [road], [sensor], [v2v], [braking], [ttc]) and each
family's ([density] when run.scenario = "density"; a table of another family is checked and then
left out, since the run does not read it). Any key left out keeps its default; an unknown table or
key, a wrong type or an out-of-range value raises ConfigError naming the dotted key and the value.
"""

from __future__ import annotations

import dataclasses
import os
import stat
import tomllib
from pathlib import Path
from typing import Any

from scenarios.families import FAMILIES, family_of
from scenarios.run_config import (
    MPH_TO_MPS,
    TABLES,
    RunConfig,
    RunSettings,
    SceneConfig,
    _hints,
    _typed,
    blame,
    check_speeds,
    same_configuration,
    to_toml,
)
from v2v_controller.channels import check_model
from v2v_controller.validation import ConfigError, unknown

__all__ = [
    "MAX_TOML_BYTES", "MPH_TO_MPS", "TABLES", "RunConfig", "RunSettings", "SceneConfig",
    "apply_overrides", "blame", "check_speeds", "from_dict", "from_toml", "known_tables",
    "load_config", "read_toml", "resolve", "same_configuration", "to_toml",
]  # fmt: skip

MAX_TOML_BYTES = 1_000_000
"""A configuration or sweep file larger than this is refused (the shipped ones are under 2 kB)."""


def known_tables() -> dict[str, type]:
    """Every table a configuration file may hold: the core tables, then each registered family's."""
    tables = dict(TABLES)
    for family in FAMILIES.values():
        tables.update(family.tables)
    return tables


def apply_overrides(
    base: RunConfig, data: dict[str, Any], source: str = "config", folder: Path | None = None
) -> RunConfig:
    """A copy of `base` with the tables of `data` applied, holding exactly the family tables of its
    run.scenario (a table left out keeps `base`'s, or the family's defaults). A family table with
    paths (`resolve_paths`) has them read from `folder` (the TOML file's; the working folder if
    None). ConfigError on an unknown table, key or scenario, or an invalid value."""
    if not isinstance(data, dict):
        raise ConfigError(source, data, "must be a table")
    tables = known_tables()
    updates: dict[str, Any] = {}
    for table, values in data.items():
        if table not in tables:
            raise ConfigError(table, values, unknown("table", table, tables))
        if not isinstance(values, dict):
            raise ConfigError(table, values, "must be a table")
        cls = tables[table]
        hints = _hints(cls)
        names = {f.name for f in dataclasses.fields(cls) if f.init}
        current = getattr(base, table) if table in TABLES else dict(base.family_tables).get(table, cls())
        changes = {}
        for key, value in values.items():
            if key not in names:
                raise ConfigError(f"{table}.{key}", value, unknown("key", key, names))
            changes[key] = _typed(value, hints.get(key), f"{table}.{key}")
        updated = dataclasses.replace(current, **changes)  # checked even if not read
        resolve = getattr(updated, "resolve_paths", None)
        if resolve is not None and table not in TABLES:
            updated = resolve(folder if folder is not None else Path.cwd())
        updates[table] = updated
    core = {table: value for table, value in updates.items() if table in TABLES}
    config = dataclasses.replace(base, **core)
    family = family_of(config.run.scenario)
    check_model(config.v2v.model)
    held = dict(base.family_tables)
    own = tuple((name, updates.get(name, held.get(name) or cls())) for name, cls in family.tables.items())
    return dataclasses.replace(config, family_tables=own)


def resolve(config: RunConfig) -> RunConfig:
    """`config` with exactly its family's tables (its defaults for any it lacks) and their paths
    resolved from the working folder (an absolute one stays as it is): what a RunConfig built by
    hand runs as. ConfigError for an unknown run.scenario or a path that does not check."""
    held = apply_overrides(config, {}, "config")
    tables = tuple(
        (name, table.resolve_paths(Path.cwd()) if hasattr(table, "resolve_paths") else table)
        for name, table in held.family_tables
    )
    return dataclasses.replace(held, family_tables=tables)


def from_dict(data: dict[str, Any]) -> RunConfig:
    """A configuration from nested tables ({"scene": {"av_speed_mph": 60}, ...}) over the defaults;
    ConfigError naming the key for anything invalid."""
    return apply_overrides(RunConfig(), data, "dict")


def from_toml(path: Path) -> RunConfig:
    """A configuration from a TOML file (as `--config` reads it)."""
    return load_config(path)


def read_toml(path: Path, field: str) -> dict[str, Any]:
    """A TOML file's tables; ConfigError naming `field` and the path if it is missing, not a regular
    file (a FIFO or a device would block or never end), too large, not UTF-8 text, or malformed.
    """
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; only a regular file is then read.
        handle = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise ConfigError(field, str(path), "file not found") from None
    except OSError as error:
        raise ConfigError(field, str(path), error.strerror or "cannot be read") from None
    info = os.fstat(handle)
    if not stat.S_ISREG(info.st_mode):
        os.close(handle)
        raise ConfigError(
            field, str(path), "a folder, not a file" if stat.S_ISDIR(info.st_mode) else "not a regular file"
        )
    with os.fdopen(handle, "rb") as file:
        if info.st_size > MAX_TOML_BYTES:
            raise ConfigError(field, str(path), f"larger than {MAX_TOML_BYTES:,} bytes")
        try:
            data = file.read(MAX_TOML_BYTES + 1)
        except OSError as error:
            raise ConfigError(field, str(path), error.strerror or "cannot be read") from None
    if b"\0" in data:
        raise ConfigError(field, str(path), "a binary file, not TOML text")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ConfigError(field, str(path), f"not UTF-8 text (byte {error.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(field, str(path), f"malformed TOML: {error}") from None


def load_config(path: Path, base: RunConfig | None = None) -> RunConfig:
    """Read a TOML file into a RunConfig (on top of `base`, defaults if None); paths in it are read
    from its folder."""
    return apply_overrides(base or RunConfig(), read_toml(path, "--config"), str(path), path.parent)
