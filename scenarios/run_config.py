"""The run configuration as data: frozen, validated dataclasses with units in the key names, its
identity (digest, run id) and its TOML form. It knows no scenario family: a family declares its own
tables (ScenarioFamily.tables, e.g. [density]) and a RunConfig holds them in `family_tables`.

The core tables: [run], [scene], [road], [sensor], [v2v], [braking], [ttc]. Loading from TOML or
dicts, where the registry of families is needed, is scenarios.config's (it sits above the families;
this module sits below them, so no import goes round in a circle).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import types
import typing
from dataclasses import dataclass, field
from typing import Any

from sumo_net.spec import RoadSpec
from v2v_controller import units
from v2v_controller.braking import BrakingConfig
from v2v_controller.channel import ChannelConfig
from v2v_controller.controller import TTCConfig
from v2v_controller.sensor import SensorConfig
from v2v_controller.strategy import STRATEGIES
from v2v_controller.ttc import AV_RADIUS_M
from v2v_controller.validation import (
    SEED_MAX,
    ConfigError,
    require_choice,
    require_finite,
    require_int,
    require_non_negative,
    require_positive,
    unknown,
)

MPH_TO_MPS = units.MPH_TO_MPS  # re-exported: scenarios.config.MPH_TO_MPS

SCENE_VARIANTS: tuple[str, ...] = ("waiting", "walking")
"""The paper scene's variants (scene.variant; scenarios.paper.timeline says what each is)."""

LEGACY_SCENARIO = "paper"
"""The scenario of every run before scenario families existed: while run.scenario holds it, the run
id has no family prefix and the digest leaves the key out, so the paper scene's published run ids
stay valid."""


@dataclass(frozen=True)
class SceneConfig:
    """The paper's case study. Defaults and their sources:

    - av_speed_mph = 45: the speed of the paper's Figure 7; sweeps set 10-70 mph.
    - av_start_distance_m = 500: the AV's front bumper this far before the crossing's centreline at
      t = 0 (the paper's AV travels ~170-280 m before it meets the pedestrian; 500 m leaves room for
      the transmitter's placement at 70 mph).
    - AV = Mazda RX8: length 4.45 m (twice the paper's 7.3 ft sphere radius), width 1.77 m.
    - Transmitter = Audi A8 (D4): 5.14 m x 1.95 m; drives at transmitter_speed_factor x the AV's speed
      (1: both lanes flow alike) and brakes, by SUMO's own model, at up to transmitter_decel_mps2
      (4.5 m/s^2, SUMO's default car decel).
    - Pedestrian: 4 ft/s = 1.2192 m/s (paper); body 0.215 m x 0.478 m (SUMO's person defaults).
    - ped_wait_inset_m = 0.05: the pedestrian waits in the outside lane inside the line of the
      transmitter's right side, its centre this far plus half its width (ped_width_m / 2) in (facing
      north, its 0.215 m deep body's edge is then 0.18 m in), i.e. in front of where the
      transmitter stops.
      There SUMO's cars yield to it (measured: they ignore a pedestrian standing on the kerb line), and
      the stopped transmitter hides it from the lane behind at any distance. Waiting nearer the kerb,
      it would be seen along the transmitter's right side from far behind (from 83 m and more in this
      geometry), which is not the paper's fully occluded case.
    - strike_lateral_m = 0: where the pedestrian's centre is, measured from the AV's right side towards
      its left, when an unbraked AV's front bumper reaches the crossing's centreline. 0 puts half the
      pedestrian's body in the AV's path: a placement that gives a strike, not the result of a search
      for the worst one (other valid placements make the AV's own warning shorter).
    - transmitter_settle_s = 1: the transmitter is at rest this long before the pedestrian walks
      (waiting), or steps off the kerb into the road (walking).
    - ped_notice_s = 1: the pedestrian stands at the kerb this long before the transmitter has to
      start braking for it.
    - variant = "waiting": where the pedestrian is before it walks (scenarios.paper.timeline).
      "waiting": in the outside lane in front of the stopped transmitter, which SUMO's junction
      model stopped for it (the first reproduction's scene). "walking": on the sidewalk,
      `ped_start_back_m` behind the kerb, walking continuously across from the time that makes an
      unbraked AV strike it; the transmitter yields to it by its own sensor
      (v2v_controller.yielding), as the paper's "vehicle 1 ... slows down for the pedestrian".
    - ped_start_back_m = 1: walking: the pedestrian starts this far behind the kerb (the middle of
      the 2 m sidewalk).
    - yield_decel_mps2 = 3.4: walking: the transmitter's comfortable deceleration (AASHTO's rate
      for stopping sight distance, 11.2 ft/s^2); the scene places it so that it needs no more.
    """

    av_speed_mph: float = 45.0
    av_start_distance_m: float = 500.0
    av_length_m: float = 2.0 * AV_RADIUS_M
    av_width_m: float = 1.77
    transmitter_length_m: float = 5.14
    transmitter_width_m: float = 1.95
    transmitter_speed_factor: float = 1.0
    transmitter_decel_mps2: float = 4.5
    ped_speed_mps: float = units.PED_SPEED_MPS
    ped_length_m: float = units.PED_LENGTH_M
    ped_width_m: float = units.PED_WIDTH_M
    ped_wait_inset_m: float = 0.05
    strike_lateral_m: float = 0.0
    transmitter_settle_s: float = 1.0
    ped_notice_s: float = 1.0
    variant: str = "waiting"
    ped_start_back_m: float = 1.0
    yield_decel_mps2: float = 3.4

    def __post_init__(self) -> None:
        require_positive("scene.av_speed_mph", self.av_speed_mph)
        require_choice("scene.variant", self.variant, SCENE_VARIANTS)
        require_non_negative("scene.ped_start_back_m", self.ped_start_back_m)
        require_positive("scene.yield_decel_mps2", self.yield_decel_mps2)
        for name in (
            "av_start_distance_m", "av_length_m", "av_width_m", "transmitter_length_m",
            "transmitter_width_m", "transmitter_speed_factor", "transmitter_decel_mps2", "ped_speed_mps",
            "ped_length_m", "ped_width_m",
        ):  # fmt: skip
            require_positive(f"scene.{name}", getattr(self, name))
        require_non_negative("scene.ped_wait_inset_m", self.ped_wait_inset_m)
        require_finite("scene.strike_lateral_m", self.strike_lateral_m)
        require_non_negative("scene.transmitter_settle_s", self.transmitter_settle_s)
        require_non_negative("scene.ped_notice_s", self.ped_notice_s)

    @property
    def av_speed_mps(self) -> float:
        """The AV's cruise speed in m/s."""
        return self.av_speed_mph * MPH_TO_MPS


@dataclass(frozen=True)
class RunSettings:
    """[run]: scenario family, strategy, seed and the simulation step (the paper's 0.02 s).
    `scenario` names an entry of scenarios.families.FAMILIES; the loader (scenarios.config) and every
    entry point check it there."""

    strategy: str = "v2v"
    seed: int = 0
    step_length_s: float = 0.02
    max_duration_s: float = 300.0
    scenario: str = LEGACY_SCENARIO

    def __post_init__(self) -> None:
        if not isinstance(self.scenario, str) or not self.scenario:
            raise ConfigError("run.scenario", self.scenario, "must name a scenario family")
        require_choice("run.strategy", self.strategy, STRATEGIES)
        require_int("run.seed", self.seed, 0, SEED_MAX)
        require_positive("run.step_length_s", self.step_length_s)
        require_positive("run.max_duration_s", self.max_duration_s)


@dataclass(frozen=True)
class RunConfig:
    """Everything one run depends on: the core tables and the family's own (`family_tables`:
    (name, table) pairs in the order the family declares them; scenarios.config fills them with
    the family's defaults where a file leaves them out)."""

    run: RunSettings = field(default_factory=RunSettings)
    scene: SceneConfig = field(default_factory=SceneConfig)
    road: RoadSpec = field(default_factory=RoadSpec)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    v2v: ChannelConfig = field(default_factory=ChannelConfig)
    braking: BrakingConfig = field(default_factory=BrakingConfig)
    ttc: TTCConfig = field(default_factory=TTCConfig)
    family_tables: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        # Every value as its field's type, whatever the entry point (TOML, CLI, Python): 60 and 60.0
        # are one speed, one digest, one run id.
        for table in TABLES:
            object.__setattr__(self, table, normalised(getattr(self, table), table))
        names = [name for name, _ in self.family_tables]
        if len(set(names)) != len(names) or set(names) & set(TABLES):
            raise ConfigError("family_tables", names, "must name each table once, none of the core tables")
        held = tuple((name, normalised(table, name)) for name, table in self.family_tables)
        object.__setattr__(self, "family_tables", held)

    def table(self, name: str) -> Any:
        """The family table `name` ([density] of a density run); ConfigError if this configuration
        holds none of that name."""
        for held, table in self.family_tables:
            if held == name:
                return table
        raise ConfigError(name, self.run.scenario, f"is not a table of run.scenario = {self.run.scenario!r}")

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain nested dict (TOML tables) of every value: the core tables, then the family's."""
        tables = {name: dataclasses.asdict(getattr(self, name)) for name in TABLES}
        tables.update((name, dataclasses.asdict(table)) for name, table in self.family_tables)
        return tables

    def inert_keys(self) -> dict[tuple[str, str], Any]:
        """Keys added after results were published, with the value that behaves as before they
        existed: the core tables' (_ADDED_KEYS) and each family table's own (its ADDED_KEYS)."""
        inert = dict(_ADDED_KEYS)
        for name, table in self.family_tables:
            inert.update(((name, key), value) for key, value in getattr(table, "ADDED_KEYS", {}).items())
        return inert

    def digest(self) -> str:
        """A stable hash of the fully resolved configuration. Keys added after results were published
        are left out while they hold the value that reproduces the earlier behaviour, so earlier run
        ids stay valid (see inert_keys; run.scenario = "paper" is one: LEGACY_SCENARIO).
        """
        content = self.to_dict()
        for name, table in self.family_tables:
            # A family table may hash another form of itself (sumocfg: its files by content).
            form = getattr(table, "digest_form", None)
            if form is not None:
                content[name] = form()
        for (table, key), inert in self.inert_keys().items():
            if table in content and content[table].get(key) == inert:
                del content[table][key]
        canonical = json.dumps(content, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()[:12]

    def to_toml(self) -> str:
        """Every value as TOML that scenarios.config.from_toml (and `--config`) reads back to an
        equal configuration (the same run id). A None (an optional value left unset) is left out."""
        return to_toml(self)

    def run_id(self) -> str:
        """A readable, unique name: the scenario (none for the paper scene, LEGACY_SCENARIO), speed,
        strategy and the configuration's digest."""
        scenario = self.run.scenario
        prefix = "" if scenario == LEGACY_SCENARIO else f"{scenario}_"
        return f"{prefix}{self.scene.av_speed_mph:g}mph_{self.run.strategy}_{self.digest()[:8]}"


# Keys of the core tables added after the first published results, with the value that behaves as
# before they existed (a family table lists its own in its ADDED_KEYS).
_ADDED_KEYS: dict[tuple[str, str], Any] = {
    ("run", "scenario"): LEGACY_SCENARIO,
    ("v2v", "model"): "abstract",
    # The its_g5 model's keys (issue 24): inert under the abstract link.
    ("v2v", "tx_power_dbm"): 23.0,
    ("v2v", "data_rate_mbps"): 6.0,
    ("v2v", "messages"): "cpm+cam",
    ("v2v", "dcc"): "reactive",
    ("v2v", "cpm_sensor_range_m"): 150.0,
    ("v2v", "cpm_sensor_fov_deg"): 90.0,
    ("scene", "variant"): "waiting",
    ("scene", "ped_start_back_m"): 1.0,
    ("scene", "yield_decel_mps2"): 3.4,
    ("road", "extra_crossings_x_m"): (),
    ("sensor", "mount_height_m"): None,
    ("sensor", "position_sigma_m"): 0.0,
    ("sensor", "velocity_sigma_mps"): 0.0,
    ("sensor", "detection_probability"): 1.0,
    # Not inert at its default (0.1 s: the tracker settles velocities), so run ids change; 0 is the
    # behaviour before it existed.
    ("sensor", "velocity_settle_s"): 0.0,
    ("ttc", "av_radius_rule"): "fixed",
    ("sensor", "mount_side"): "centre",
    ("sensor", "yaw_deg"): 0.0,
    # Not inert: its default (the near-field units) changes what a run sees, so run ids change.
    ("sensor", "extra_units"): (),
}

TABLES: dict[str, type] = {
    "run": RunSettings,
    "scene": SceneConfig,
    "road": RoadSpec,
    "sensor": SensorConfig,
    "v2v": ChannelConfig,
    "braking": BrakingConfig,
    "ttc": TTCConfig,
}
"""The core tables: every run has them, whatever its family."""


def same_configuration(recorded: dict[str, Any], config: RunConfig) -> bool:
    """Whether a stored configuration (a record's, as JSON gave it back) is `config`: equal, except
    that a key added since it was written may be absent from it while `config` holds the key's
    inert value (the value that behaves as before the key existed; see RunConfig.inert_keys); and
    a record written while RunConfig held every family's tables carries tables its run never read
    (a paper run's [density]), which do not count."""
    current = json.loads(json.dumps(config.to_dict()))
    for (table, key), inert in config.inert_keys().items():
        held = current.get(table, {})
        if key in held and key not in recorded.get(table, {}) and held[key] == json.loads(json.dumps(inert)):
            del held[key]
    read = {table: values for table, values in recorded.items() if table in current}
    return bool(read == current)


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def normalised(table: Any, name: str) -> Any:
    """A configuration table with every value as its field's declared type (ints where floats are
    declared become floats, lists become tuples); ConfigError naming the field for a value of the
    wrong kind (a string where a number belongs, a list where one value belongs).
    """
    hints = _hints(type(table))
    changes = {}
    for item in dataclasses.fields(table):
        if not item.init:
            continue
        value = getattr(table, item.name)
        typed = _typed(value, hints.get(item.name), f"{name}.{item.name}")
        if repr(typed) != repr(value):
            changes[item.name] = typed
    return dataclasses.replace(table, **changes) if changes else table


def _typed(value: Any, annotation: Any, field: str) -> Any:
    """`value` as `annotation` (float, int, bool, str, tuple[...], Optional, a table), checked before
    it is converted, so a wrong kind of value is a ConfigError and never a raw TypeError.
    """
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        if value is None:
            return None
        options = [a for a in typing.get_args(annotation) if a is not type(None)]
        return _typed(value, options[0], field) if len(options) == 1 else value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(field, value, "must be a number")
        return float(value)
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(field, value, "must be an integer")
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(field, value, "must be true or false")
        return value
    if annotation is str or origin is typing.Literal:
        if not isinstance(value, str):
            raise ConfigError(field, value, "must be a string")
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(field, value, "must be a list")
        (item, *_) = typing.get_args(annotation)
        return tuple(_typed(v, item, f"{field}[{i}]") for i, v in enumerate(value))
    if dataclasses.is_dataclass(annotation) and isinstance(annotation, type):
        if isinstance(value, annotation):
            return normalised(value, field)
        # A table inside a table (an array of tables in TOML): e.g. [[sensor.extra_units]].
        if not isinstance(value, dict):
            raise ConfigError(field, value, "each entry must be a table")
        hints = _hints(annotation)
        names = {f.name for f in dataclasses.fields(annotation) if f.init}
        for key in value:
            if key not in names:
                raise ConfigError(f"{field}.{key}", value[key], unknown("key", key, names))
        try:
            return annotation(
                **{key: _typed(v, hints.get(key), f"{field}.{key}") for key, v in value.items()}
            )
        except TypeError as error:  # a required key missing
            raise ConfigError(field, value, str(error)) from None
    return value


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return {"inf": "inf", "-inf": "-inf", "nan": "nan"}.get(repr(value), repr(value))
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string: JSON's escapes are TOML's
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML form for {value!r}")


def is_tables(value: Any) -> bool:
    """Whether a value of to_dict() is a list of tables (an array of tables in TOML)."""
    return isinstance(value, list | tuple) and bool(value) and all(isinstance(v, dict) for v in value)


def table_entry_toml(table: str, key: str, entry: dict[str, Any]) -> list[str]:
    """One entry of an array of tables as TOML lines: its header, then its set keys."""
    return [f"[[{table}.{key}]]"] + [f"{k} = {_toml_value(v)}" for k, v in entry.items() if v is not None]


def to_toml(config: RunConfig) -> str:
    """The configuration as TOML tables in field order; tables of tables (sensor.extra_units) as
    arrays of tables after their table's own keys."""
    lines: list[str] = []
    for table, values in config.to_dict().items():
        lines.append(f"[{table}]")
        nested: list[tuple[str, list[dict[str, Any]]]] = []
        for key, value in values.items():
            if value is None:
                continue
            if is_tables(value):
                nested.append((key, list(value)))
                continue
            lines.append(f"{key} = {_toml_value(value)}")
        for key, entries in nested:
            for entry in entries:
                lines += ["", *table_entry_toml(table, key, entry)]
        lines.append("")
    return "\n".join(lines)


def blame(config: RunConfig, fields: tuple[str, ...], reason: str) -> ConfigError:
    """A ConfigError for a rule that several fields decide together, naming the one the user set.

    `fields` are dotted keys, most likely culprit first; the error names the first of them that
    differs from its default (or the first, if all hold their defaults) with its value, and the
    others the user set, so the message points at what was typed, never at a field left alone.
    """

    def value(obj: RunConfig | None, key: str) -> Any:
        table, name = key.split(".", 1)
        if table in TABLES:
            return getattr(getattr(obj or RunConfig(), table), name)
        held = config.table(table)
        return getattr(held if obj is not None else type(held)(), name)  # a family table's default

    chosen = [key for key in fields if value(config, key) != value(None, key)] or [fields[0]]
    head, *others = chosen
    also = "".join(f"; with {key} = {value(config, key)!r}" for key in others)
    return ConfigError(head, value(config, head), reason + also)


def check_speeds(config: RunConfig, factor: float = 1.0) -> None:
    """ConfigError unless every car's speed (the fastest drives at `factor` x the AV's) is within
    the road's limit (SUMO refuses a departure above it). Part of every family's check.
    """
    scene, limit = config.scene, config.road.speed_limit_mps
    fastest = scene.av_speed_mps * factor
    if fastest > limit + 1e-9:
        who = "the AV" if factor == 1.0 else "the transmitter (transmitter_speed_factor x the AV's speed)"
        raise blame(
            config,
            ("scene.av_speed_mph", "scene.transmitter_speed_factor", "road.speed_limit_mps"),
            f"{who} would drive at {fastest:.2f} m/s, above road.speed_limit_mps = {limit:g}; SUMO refuses",
        )
