"""Sweep definitions: a base configuration, a grid and replications, read from TOML.

    name = "latency"
    description = "collision against V2V latency"
    replications = 3            # each grid point run this many times, with derived seeds

    [base.run]                  # any tables of a run configuration (as in --config files)
    seed = 0

    [grid.scene]                # the product of every listed value, dimensions in file order
    av_speed_mph = [30, 50, 70]
    [grid.v2v]
    latency_s = [0.1, 0.5, 1.0]
    [grid.run]
    strategy = ["v2v", "no_v2v"]

Runs are ordered by grid point (the last dimension varies fastest), then replication. Replication 0
keeps the configured seed (so a one-replication sweep has the run ids of single runs); replication
k >= 1 uses a seed derived from it with numpy's SeedSequence, so replications are independent
streams and the same definition always gives the same seeds.
"""

from __future__ import annotations

import itertools
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from scenarios.config import TABLES, RunConfig, apply_overrides, read_toml
from v2v_controller.validation import ConfigError

_TOP_KEYS = {"name", "description", "replications", "base", "grid"}


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: `base` configuration, `grid` ((dotted key, values), ...) and replications."""

    name: str
    description: str
    base: RunConfig
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    replications: int = 1

    @property
    def size(self) -> int:
        """Number of runs."""
        count = self.replications
        for _, values in self.grid:
            count *= len(values)
        return count

    def with_base(self, base: RunConfig) -> SweepSpec:
        """The same grid on another base configuration (command-line overrides)."""
        return SweepSpec(self.name, self.description, base, self.grid, self.replications)

    def with_values(self, key: str, values: tuple[Any, ...]) -> SweepSpec:
        """The grid with `key`'s values replaced (or the dimension added last)."""
        keys = [k for k, _ in self.grid]
        grid = list(self.grid)
        if key in keys:
            grid[keys.index(key)] = (key, values)
        else:
            grid.append((key, values))
        return SweepSpec(self.name, self.description, self.base, tuple(grid), self.replications)

    def points(self) -> list[dict[str, Any]]:
        """Every run's grid values and replication, in run order."""
        keys = [key for key, _ in self.grid]
        points = []
        for combo in itertools.product(*(values for _, values in self.grid)):
            for replication in range(self.replications):
                points.append({**dict(zip(keys, combo, strict=True)), "replication": replication})
        return points

    def configs(self) -> list[RunConfig]:
        """Every run's configuration, in run order. Raises ConfigError for a value a table rejects."""
        configs = []
        for point in self.points():
            overrides: dict[str, dict[str, Any]] = {}
            for key, value in point.items():
                if key == "replication":
                    continue
                table, field = key.split(".", 1)
                overrides.setdefault(table, {})[field] = value
            config = apply_overrides(self.base, overrides, f"sweep {self.name}")
            if point["replication"]:
                seed = replication_seed(config.run.seed, point["replication"])
                config = apply_overrides(config, {"run": {"seed": seed}}, f"sweep {self.name}")
            configs.append(config)
        return configs


def replication_seed(seed: int, replication: int) -> int:
    """The seed of replication `replication` (>= 1) of a run configured with `seed`."""
    child = np.random.SeedSequence(seed).spawn(replication)[replication - 1]
    return int(child.generate_state(1, dtype=np.uint32)[0])


def parse_sweep(data: dict[str, Any], source: str) -> SweepSpec:
    """A SweepSpec from parsed TOML; ConfigError (naming the key) for anything malformed."""
    unknown = set(data) - _TOP_KEYS
    if unknown:
        key = sorted(unknown)[0]
        raise ConfigError(
            key, data[key], f"unknown key in {source}; expected " + ", ".join(sorted(_TOP_KEYS))
        )
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise ConfigError("name", name, "must be a non-empty string")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError("description", description, "must be a string")
    replications = data.get("replications", 1)
    if isinstance(replications, bool) or not isinstance(replications, int) or replications < 1:
        raise ConfigError("replications", replications, "must be an integer >= 1")
    base = apply_overrides(RunConfig(), data.get("base", {}), f"{source} [base]")
    grid_tables = data.get("grid", {})
    if not isinstance(grid_tables, dict):
        raise ConfigError(
            "grid", grid_tables, "must be tables of lists, e.g. [grid.scene] av_speed_mph = [...]"
        )
    grid = []
    for table, fields in grid_tables.items():
        if table not in TABLES:
            raise ConfigError(f"grid.{table}", fields, "unknown table; expected one of " + ", ".join(TABLES))
        if not isinstance(fields, dict):
            raise ConfigError(f"grid.{table}", fields, "must be a table of lists")
        for field, values in fields.items():
            if not isinstance(values, list) or not values:
                raise ConfigError(f"grid.{table}.{field}", values, "must be a non-empty list of values")
            # Compare the values as the configuration holds them (45 and 45.0 are the same speed).
            digests = [apply_overrides(base, {table: {field: value}}, source).digest() for value in values]
            if len(set(digests)) != len(digests):
                raise ConfigError(f"grid.{table}.{field}", values, "lists the same value twice")
            grid.append((f"{table}.{field}", tuple(values)))
    spec = SweepSpec(name, description, base, tuple(grid), replications)
    spec.configs()  # validate every value now, naming the key, before anything runs
    return spec


def load_sweep(path: Path) -> SweepSpec:
    """Read a sweep definition file."""
    return parse_sweep(read_toml(path, "sweep"), str(path))


def builtin_sweeps() -> dict[str, str]:
    """Name -> description of the sweep definitions shipped with the package."""
    found = {}
    for entry in sorted(
        resources.files("scenarios").joinpath("data", "sweeps").iterdir(), key=lambda e: e.name
    ):
        if entry.name.endswith(".toml"):
            spec = parse_sweep(tomllib.loads(entry.read_text()), entry.name)
            found[spec.name] = spec.description
    return found


def resolve_sweep(name_or_path: str) -> SweepSpec:
    """A shipped sweep by name ("paper"), or a definition file by path."""
    shipped = resources.files("scenarios").joinpath("data", "sweeps", f"{name_or_path}.toml")
    if "/" not in name_or_path and not name_or_path.endswith(".toml") and shipped.is_file():
        return parse_sweep(tomllib.loads(shipped.read_text()), f"{name_or_path}.toml")
    path = Path(name_or_path)
    if path.suffix != ".toml" and not path.is_file():
        raise ConfigError(
            "sweep",
            name_or_path,
            "neither a shipped sweep (" + ", ".join(builtin_sweeps()) + ") nor a .toml file",
        )
    return load_sweep(path)
