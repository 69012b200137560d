"""Scenario files: one TOML file describes a whole run, validated before anything starts.

A scenario composes the models of the parts that consume it (``sim.params`` for the world,
``autopilot.params`` for the firmware, ``mission.config`` for the ground client) plus two tables
of its own: ``[faults]`` (what goes wrong on purpose) and ``[expect]`` (the pass criteria that
``tetherkite.app.criteria`` checks). Unknown keys are errors at every level, because a misspelt gain
silently replaced by its default is the worst kind of wrong result.

Every validation error becomes one ``ScenarioError`` whose message is
``"<file>: <dotted.field>: <what was expected>, got <value>"``.

Those other modules are imported lazily so that importing this module is cheap and so that the
mission process, which must not load pybullet, can still load scenarios (``sim.params`` imports
no pybullet by contract).
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import tomllib
from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

PACKAGED_DIR = "scenarios"
DEFAULT_SCENARIO = "paper-fuzzy"

# The wind events' discriminator values: pydantic puts the tag into the error location, which the
# user never wrote, so it is dropped from the dotted field name.
_WIND_KINDS = {"constant", "step", "ramp", "one_minus_cosine", "dryden"}


class ScenarioError(ValueError):
    """A scenario file that cannot be run; the message names the file, the field and the fix."""

    def __init__(self, file: str | Path, field: str, expected: str, got: Any):
        self.file, self.field, self.expected, self.got = str(file), field, expected, got
        super().__init__(f"{self.file}: {field}: {expected}, got {_show(got)}")


def _show(value: Any) -> str:
    if isinstance(value, dict):
        return "a table" if value else "an empty table"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class WorldSection(_Strict):
    """``[world]``: the physics step rate and gravity (the rest of ``WorldParams`` lives in the
    vehicle, tether, load-cell and wind tables)."""

    physics_hz: float = Field(240.0, gt=0)
    gravity: float = Field(9.81, gt=0)


class Rates(_Strict):
    """``[rates]``: the control rate R of the lockstep protocol (tick k at t_k = k / R)."""

    control_hz: float = Field(50.0, gt=0, le=1000)


class Faults(_Strict):
    """``[faults]``: failures injected on purpose.

    ``mission_stop_at``: sim time [s] at which the ground client stops sending, as a dead client
    would; the vehicles' offboard-loss failsafe (PX4 COM_OF_LOSS_T) must then act.
    """

    mission_stop_at: float | None = Field(None, gt=0)


Band = tuple[float, float]


class Expect(_Strict):
    """``[expect]``: pass criteria, each optional; ``tetherkite.app.criteria`` evaluates them.

    Time windows: "settled" means from ``settle_time`` [s] if given, otherwise from
    ``settle_margin`` seconds after the rover last moved faster than 0.05 m/s. "Flight" means
    the whole run, or up to ``faults.mission_stop_at`` when the client is made to stop.
    """

    settle_time: float | None = Field(None, ge=0)
    settle_margin: float = Field(2.0, ge=0)
    rover_goal_error_max: float | None = Field(None, gt=0)  # m, at the end, to path.goal
    # relative errors of the drone's offset from the rover against the equilibrium geometry
    # (Eq. 4-6 with the elastic stretch T_eq / K): horizontal (l + T/K) cos(alpha), vertical sin.
    drone_distance_rel_error_max: float | None = Field(None, gt=0)
    drone_height_rel_error_max: float | None = Field(None, gt=0)
    tension_band: Band | None = None  # N, |T| while settled
    tether_angle_band_deg: Band | None = None  # deg, alpha while settled
    tension_max: float | None = Field(None, gt=0)  # N, worst |T| over the whole run
    drone_min_height: float | None = None  # m, lowest drone z during flight
    no_ground_contact: bool | None = None  # the drone never touches the ground during flight
    follow_distance_max: float | None = Field(None, gt=0)  # m, horizontal drone-rover, settled
    wind_estimate_error_max: float | None = Field(None, gt=0)  # N, |F_w_hat - F_w| (x, y)
    wind_estimate_window: Band | None = None  # s, [from, to] where the estimate is judged
    failsafe_within: float | None = Field(None, gt=0)  # s from mission_stop_at to leaving OFFBOARD
    touchdown_speed_max: float | None = Field(None, gt=0)  # m/s, vertical speed at touchdown

    @model_validator(mode="after")
    def _bands_ordered(self) -> Expect:
        for name in ("tension_band", "tether_angle_band_deg", "wind_estimate_window"):
            band = getattr(self, name)
            if band is not None and not band[0] < band[1]:
                raise _FieldError(name, "must be [low, high] with low < high", list(band))
        if self.wind_estimate_error_max is not None and self.wind_estimate_window is None:
            raise _FieldError(
                "wind_estimate_window", "must be given with wind_estimate_error_max", None
            )
        return self

    def given(self) -> dict[str, Any]:
        """The criteria actually asked for (window settings excluded)."""
        skip = {"settle_time", "settle_margin", "wind_estimate_window"}
        return {k: v for k, v in self.model_dump().items() if v is not None and k not in skip}


class _FieldError(ValueError):
    """Raised inside our own validators to name the exact field (pydantic would name the model)."""

    def __init__(self, field: str, expected: str, got: Any):
        self.field, self.expected, self.got = field, expected, got
        super().__init__(f"{field}: {expected}")


class _File(_Strict):
    """The top level of a scenario file. Tables owned by other parts are kept raw here and
    validated by their own models in ``load_scenario``."""

    name: str | None = Field(None, min_length=1, pattern=r"^[A-Za-z0-9_.\-]+$")
    description: str = ""
    duration: float = Field(gt=0, le=3600)
    seed: int = Field(0, ge=0, lt=2**32)
    world: WorldSection = WorldSection()
    rover: dict[str, Any] = {}
    drone: dict[str, Any] = {}
    tether: dict[str, Any] = {}
    loadcell: dict[str, Any] = {}
    wind: list[dict[str, Any]] = []
    autopilot: dict[str, Any] = {}
    rates: Rates = Rates()
    path: dict[str, Any] = {}
    controller: dict[str, Any] = {}
    faults: Faults = Faults()
    expect: Expect = Expect()


def _import(module: str, attr: str) -> Any:
    return getattr(importlib.import_module(module), attr)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Build with ``load_scenario``."""

    file: Path
    raw: dict[str, Any]
    _file: _File
    _world: Any  # sim.params.WorldParams
    autopilot: Any  # autopilot.params.AutopilotParams
    _mission: Any  # mission.config.MissionConfig

    @property
    def name(self) -> str:
        return self._file.name or self.file.stem

    @property
    def description(self) -> str:
        return self._file.description

    @property
    def duration(self) -> float:
        return self._file.duration

    @property
    def seed(self) -> int:
        return self._file.seed

    @property
    def rates(self) -> Rates:
        return self._file.rates

    @property
    def faults(self) -> Faults:
        return self._file.faults

    @property
    def expect(self) -> Expect:
        return self._file.expect

    def world_params(self) -> Any:
        """``sim.params.WorldParams`` for ``sim.world.World``."""
        return self._world

    def mission_config(self) -> Any:
        """``mission.config.MissionConfig`` for the ground client."""
        return self._mission

    @cached_property
    def text(self) -> str:
        """The file exactly as it was read (written into the run folder as ``scenario.toml``)."""
        return self.file.read_text(encoding="utf-8")


def default_scenario_path() -> Path:
    """The packaged paper-fuzzy scenario (§6.1 of the paper), usable from any folder."""
    return scenario_path(DEFAULT_SCENARIO)


def packaged_scenarios() -> list[str]:
    """Names of the scenarios shipped inside the package, sorted."""
    folder = resources.files("tetherkite") / PACKAGED_DIR
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def scenario_path(name_or_path: str | Path | None) -> Path:
    """A packaged scenario's name (``paper-wind``) or a path to a TOML file -> its path.

    ``None`` means the default scenario. A name that is neither raises ``ScenarioError``.
    """
    if name_or_path is None:
        name_or_path = DEFAULT_SCENARIO
    candidate = Path(name_or_path)
    if candidate.suffix == ".toml" or candidate.exists():
        if not candidate.is_file():
            raise ScenarioError(candidate, "file", "must be an existing TOML file", str(candidate))
        return candidate
    packaged = Path(str(resources.files("tetherkite") / PACKAGED_DIR / f"{name_or_path}.toml"))
    if packaged.is_file():
        return packaged
    names = ", ".join(packaged_scenarios())
    raise ScenarioError(
        str(name_or_path), "scenario", f"must be a TOML file or one of: {names}", str(name_or_path)
    )


def load_scenario(path: str | Path | None) -> Scenario:
    """Read and validate a scenario (a path or a packaged name); raise ``ScenarioError``."""
    file = scenario_path(path)
    try:
        raw = tomllib.loads(file.read_text(encoding="utf-8"))
    except UnicodeDecodeError as err:
        raise ScenarioError(file, "file", "must be UTF-8 text", f"byte {err.start}") from None
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(file, "file", "must be valid TOML", str(err)) from None

    top = _validate(file, _File, raw, prefix=())
    world = _validate(file, _import("tetherkite.sim.params", "WorldParams"), _world_dict(top), _world_loc)
    # A scenario's drone starts in the air on its tether: unless told otherwise its firmware
    # starts armed and holding there (autopilot.params: start_airborne).
    autopilot = _validate(
        file,
        _import("tetherkite.autopilot.params", "AutopilotParams"),
        {"start_airborne": True, **top.autopilot},
        ("autopilot",),
    )
    mission = _validate(
        file,
        _import("tetherkite.mission.config", "MissionConfig"),
        _mission_dict(top, world),
        _mission_loc,
    )
    if "start" not in top.drone and "drone_start" in _world_fields():
        start = _equilibrium_drone_start(world, mission.controller)
        world = world.model_copy(update={"drone_start": start})
    return Scenario(
        file=file, raw=raw, _file=top, _world=world, autopilot=autopilot, _mission=mission
    )


# ---------------------------------------------------------------------------------------------
# composing the other parts' models from the file's tables


def _world_fields() -> dict[str, Any]:
    return _import("tetherkite.sim.params", "WorldParams").model_fields


def _split_start(section: dict[str, Any], owner: str) -> tuple[dict[str, Any], Any]:
    """``[rover] start`` / ``[drone] start`` are WorldParams' ``rover_start`` / ``drone_start``
    unless the vehicle model holds the start itself."""
    if f"{owner}_start" not in _world_fields():
        return dict(section), None
    rest = {k: v for k, v in section.items() if k != "start"}
    return rest, section.get("start")


def _world_dict(top: _File) -> dict[str, Any]:
    rover, rover_start = _split_start(top.rover, "rover")
    drone, drone_start = _split_start(top.drone, "drone")
    data: dict[str, Any] = {
        "physics_hz": top.world.physics_hz,
        "gravity": top.world.gravity,
        "seed": top.seed,
        "rover": rover,
        "drone": drone,
        "tether": top.tether,
        "loadcell": top.loadcell,
        "wind": top.wind,
    }
    if rover_start is not None:
        data["rover_start"] = rover_start
    if drone_start is not None:
        data["drone_start"] = drone_start
    return data


def _equilibrium_drone_start(world: Any, controller: Any) -> tuple[float, float, float]:
    """The drone's equilibrium position (Eq. 4-6) relative to the rover, so a run does not begin
    with a fall: the tether stretched to carry T_eq (l + T_eq / K) at the angle alpha_eq, the
    drone ahead of the rover along +X_W (its thrust tilts towards +X_B at theta_eq > 0, so the
    tether pulls it back towards the rover)."""
    reach = world.tether.length + controller.T_eq / world.tether.stiffness
    x0, y0 = float(world.rover_start[0]), float(world.rover_start[1])
    rover_top, drone_below = _attachment_heights(str(world.drone.variant))
    return (
        x0 + reach * math.cos(controller.alpha_eq),
        y0,
        rover_top + reach * math.sin(controller.alpha_eq) + drone_below,
    )


_DRONE_URDF = {"paper": "quadrotor.urdf", "crazyflie": "crazyflie.urdf"}


def _urdf_properties(name: str) -> dict[str, str]:
    """The ``<properties>`` attributes of a URDF in ``sim/assets`` (read as XML: no pybullet)."""
    import xml.etree.ElementTree as ET

    spec = importlib.util.find_spec("tetherkite.sim")
    if spec is None or spec.origin is None:
        return {}
    file = Path(spec.origin).parent / "assets" / name
    if not file.is_file():
        return {}
    node = ET.parse(file).getroot().find("properties")
    return dict(node.attrib) if node is not None else {}


def _attachment_heights(variant: str = "paper") -> tuple[float, float]:
    """Height of the tether's anchor on the rover above the ground (the rover's base sits on its
    wheels' axle, wheel_radius up, and the anchor is anchor_z above it), and of the drone's base
    above its tether attachment (-tether_attach_z), from the sim's URDFs."""
    rover = _urdf_properties("rover.urdf")
    drone = _urdf_properties(_DRONE_URDF.get(variant, "quadrotor.urdf"))
    rover_top = float(rover.get("wheel_radius", 0.0)) + float(rover.get("anchor_z", 0.0))
    drone_below = -float(drone.get("tether_attach_z", 0.0))
    return rover_top, drone_below


def _world_loc(loc: tuple[Any, ...]) -> tuple[Any, ...]:
    head, rest = (loc[0], loc[1:]) if loc else ("", ())
    if head in ("physics_hz", "gravity"):
        return ("world", head, *rest)
    if head == "rover_start":
        return ("rover", "start", *rest)
    if head == "drone_start":
        return ("drone", "start", *rest)
    if head == "wind" and len(rest) >= 2 and rest[1] in _WIND_KINDS:
        return ("wind", rest[0], *rest[2:])
    return loc


def _drone_mass(world: Any) -> float | None:
    drone = world.drone
    for attr in ("mass", "effective_mass", "resolved_mass"):
        value = getattr(drone, attr, None)
        if callable(value):
            value = value()
        if value is not None:
            return float(value)
    return None


def _mission_dict(top: _File, world: Any) -> dict[str, Any]:
    fields = _import("tetherkite.mission.config", "MissionConfig").model_fields
    data: dict[str, Any] = {"path": top.path, "controller": top.controller}
    extra = {
        "control_hz": top.rates.control_hz,
        "duration": top.duration,
        "seed": top.seed,
        "drone_mass": _drone_mass(world),
        "mission_stop_at": top.faults.mission_stop_at,
        "gravity": top.world.gravity,
    }
    data.update({k: v for k, v in extra.items() if k in fields and v is not None})
    return data


def _mission_loc(loc: tuple[Any, ...]) -> tuple[Any, ...]:
    head = loc[0] if loc else ""
    where = {
        "control_hz": ("rates", "control_hz"),
        "duration": ("duration",),
        "seed": ("seed",),
        "drone_mass": ("drone", "mass"),
        "mission_stop_at": ("faults", "mission_stop_at"),
        "gravity": ("world", "gravity"),
    }
    return (*where[head], *loc[1:]) if head in where else loc


# ---------------------------------------------------------------------------------------------
# pydantic errors -> "<file>: <dotted.field>: <expected>, got <value>"


def _validate(file: Path, model: type[BaseModel], data: Any, prefix: Any) -> Any:
    relocate = prefix if callable(prefix) else (lambda loc: (*prefix, *loc))
    try:
        return model.model_validate(data)
    except ValidationError as err:
        first = err.errors(include_url=False)[0]
        cause = first.get("ctx", {}).get("error")
        if isinstance(cause, _FieldError):
            loc = (*first["loc"], cause.field)
            raise ScenarioError(file, _dotted(relocate(loc)), cause.expected, cause.got) from None
        loc = relocate(tuple(first["loc"]))
        if first["type"] == "missing" and loc and isinstance(loc[-1], int):
            # a short fixed-length array: pydantic reports the absent item, the user wrote the array
            raise ScenarioError(
                file,
                _dotted(loc[:-1]),
                f"must have more items (item [{loc[-1]}] is missing)",
                _lookup(data, first["loc"][:-1]),
            ) from None
        got = first.get("input", None)
        if first["type"] == "missing":
            got = _Nothing()
        elif first["type"] == "union_tag_invalid":
            got = first.get("ctx", {}).get("tag")
        raise ScenarioError(file, _dotted(loc), _expected(first), got) from None


class _Nothing:
    def __repr__(self) -> str:
        return "nothing"


def _lookup(data: Any, loc: tuple[Any, ...]) -> Any:
    for part in loc:
        try:
            data = data[part]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def _dotted(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def _expected(error: dict[str, Any]) -> str:
    kind, ctx = error["type"], error.get("ctx", {})
    bounds = {
        "greater_than": ("must be > {}", "gt"),
        "greater_than_equal": ("must be >= {}", "ge"),
        "less_than": ("must be < {}", "lt"),
        "less_than_equal": ("must be <= {}", "le"),
    }
    if kind in bounds:
        text, key = bounds[kind]
        return text.format(_num(ctx[key]))
    if kind == "extra_forbidden":
        return "unknown key (not part of the schema)"
    if kind == "missing":
        return "is required"
    if kind in ("float_type", "float_parsing", "int_type", "int_parsing", "int_from_float"):
        return "must be a number" if kind.startswith("float") else "must be an integer"
    if kind in ("bool_type", "bool_parsing"):
        return "must be true or false"
    if kind in ("string_type",):
        return "must be a string"
    if kind in ("list_type", "tuple_type"):
        return "must be an array"
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return "must be a table"
    if kind in ("too_short", "too_long"):
        want = ctx.get("min_length") if kind == "too_short" else ctx.get("max_length")
        return f"must have {'at least' if kind == 'too_short' else 'at most'} {want} items"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected')}"
    if kind == "union_tag_invalid":
        return f"kind must be one of {ctx.get('expected_tags')}"
    if kind == "union_tag_not_found":
        return f"needs a {ctx.get('discriminator')} key"
    if kind == "string_pattern_mismatch":
        return f"must match {ctx.get('pattern')}"
    if kind == "finite_number":
        return "must be a finite number"
    if kind == "value_error":
        return str(ctx.get("error", error["msg"]))
    msg = str(error["msg"])
    return msg[0].lower() + msg[1:] if msg else kind


def _num(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)
