"""Scenario files: one TOML file describes a whole run, validated before anything starts.

A scenario is composed of the typed models of the layers that consume it:
``tetherkite.sim.params.WorldParams`` for the world, ``tetherkite.autopilot.params.AutopilotParams``
for the firmware and ``tetherkite.mission.config.MissionConfig`` for the ground client (read by
``tetherkite.mission.scenario_reader``, the same reading ``tetherkite mission`` makes on its own),
plus two tables of the application's: ``[faults]`` (what goes wrong on purpose) and ``[expect]``
(the pass criteria that ``tetherkite.app.run.criteria`` checks). Unknown keys are errors at every
level, because a misspelt gain silently replaced by its default is the worst kind of wrong result.

Every validation error becomes one ``ScenarioError`` whose message is
``"<file>: <dotted.field>: <what was expected>, got <value>"``
(``tetherkite.common.config_errors``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from tetherkite.autopilot.params import AutopilotParams
from tetherkite.common.config_errors import WIND_KINDS, FieldError, ScenarioError, validate
from tetherkite.common.geodesy import PX4_SITL_HOME, GeodeticOrigin
from tetherkite.common.scenario_files import (
    DEFAULT_SCENARIO,
    packaged_scenarios,
    read_toml,
    scenario_path,
)
from tetherkite.mission.config import MissionConfig
from tetherkite.mission.control_config import ControllerConfig
from tetherkite.mission.scenario_reader import mission_config_from
from tetherkite.sim.params import WorldParams
from tetherkite.sim.vehicles import drone_properties, rover_properties

__all__ = [
    "DEFAULT_SCENARIO",
    "Scenario",
    "ScenarioError",
    "attachment_heights",
    "load_scenario",
    "packaged_scenarios",
    "scenario_path",
]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class WorldSection(_Strict):
    """``[world]``: the physics step rate, gravity and air density (the rest of ``WorldParams``
    is in the vehicle, tether, load-cell and wind tables), and ``origin``: the latitude,
    longitude [deg] and altitude [m AMSL] of the world's (0, 0, 0), PX4 SITL's home by default,
    about which both vehicles report global positions (PX4's MapProjection,
    tetherkite.common.geodesy)."""

    physics_hz: float = Field(
        240.0,
        gt=0,
        description="Physics step rate of the world [Hz]; the paper's PyBullet default 240",
    )
    gravity: float = Field(
        9.81,
        gt=0,
        description="Gravitational acceleration g, for the world and for Eq. 6-8 [m/s^2]",
    )
    air_density: float = Field(
        1.225, gt=0, description="Air density rho of the wind drag model [kg/m^3]"
    )
    origin: tuple[float, float, float] = Field(
        PX4_SITL_HOME,
        description=(
            "Latitude, longitude, altitude of the world's (0, 0, 0) [deg, deg, m AMSL]; PX4 "
            "SITL's home by default"
        ),
    )

    @model_validator(mode="after")
    def _origin_on_earth(self) -> WorldSection:
        lat, lon, alt = self.origin
        if not (-90.0 < lat < 90.0 and -180.0 <= lon <= 180.0 and math.isfinite(alt)):
            raise FieldError(
                "origin", "must be [lat, lon, alt]: |lat| < 90, |lon| <= 180 deg", list(self.origin)
            )
        return self


class Rates(_Strict):
    """``[rates]``: the control rate R of the lockstep protocol (tick k at t_k = k / R), and
    ``client_latency_ticks``: 0, tick k's setpoint acts from t_k (the simulator waits for it);
    1, from t_k+1, as over a real offboard link: the simulator steps [t_k, t_k+1] while the
    client computes tick k (docs/interfaces.md, "Lockstep protocol")."""

    control_hz: float = Field(
        50.0, gt=0, le=1000, description="Control rate R: tick k is at t_k = k / R [Hz]"
    )
    client_latency_ticks: int = Field(
        0,
        ge=0,
        le=1,
        strict=True,
        description=(
            "Ticks between a setpoint's tick and the physics it acts on [-]: 0, from t_k (the "
            "simulator waits for it); 1, from t_k+1 (the pipelined lockstep, as over a real "
            "offboard link)"
        ),
    )


class Faults(_Strict):
    """``[faults]``: failures injected on purpose.

    ``mission_stop_at``: sim time [s] at which the ground client stops sending, as a dead client
    would; the vehicles' offboard-loss failsafe (PX4 COM_OF_LOSS_T) must then act.
    """

    mission_stop_at: float | None = Field(
        None,
        gt=0,
        description=(
            "Sim time at which the ground client stops sending, as a dead client would [s]; "
            "unset: never"
        ),
    )


Band = tuple[float, float]


class Expect(_Strict):
    """``[expect]``: pass criteria, each optional; ``tetherkite.app.run.criteria`` evaluates them.

    Time windows: "settled" means from ``settle_time`` [s] if given, otherwise from
    ``settle_margin`` seconds after the rover last moved faster than 0.05 m/s. "Flight" means
    the whole run, or up to ``faults.mission_stop_at`` when the client is made to stop.
    """

    settle_time: float | None = Field(
        None,
        ge=0,
        description=(
            "Start of the settled window [s]; unset: settle_margin after the rover last moved "
            "faster than 0.05 m/s"
        ),
    )
    settle_margin: float = Field(
        2.0, ge=0, description="Time after the rover stops before the settled window starts [s]"
    )
    rover_goal_error_max: float | None = Field(
        None, gt=0, description="Largest distance of the rover from path.goal at the end [m]"
    )
    # relative errors of the drone's offset from the rover against the equilibrium geometry
    # (Eq. 4-6 with the elastic stretch T_eq / K): horizontal (l + T/K) cos(alpha), vertical sin.
    drone_distance_rel_error_max: float | None = Field(
        None,
        gt=0,
        description=(
            "Largest relative error of the drone's horizontal offset from the rover against (l "
            "+ T_eq / K) cos(alpha_eq), settled [-]"
        ),
    )
    drone_height_rel_error_max: float | None = Field(
        None,
        gt=0,
        description=(
            "Largest relative error of the drone's height above the rover's anchor against (l "
            "+ T_eq / K) sin(alpha_eq), settled [-]"
        ),
    )
    tension_band: Band | None = Field(
        None, description="Band [low, high] the tether tension |T| stays in while settled [N]"
    )
    tether_angle_band_deg: Band | None = Field(
        None, description="Band [low, high] the tether angle alpha stays in while settled [deg]"
    )
    tension_max: float | None = Field(
        None, gt=0, description="Worst tether tension |T| over the whole run [N]"
    )
    drone_min_height: float | None = Field(
        None, description="Lowest height of the drone during the flight [m]"
    )
    no_ground_contact: bool | None = Field(
        None, description="true: the drone never touches the ground during the flight"
    )
    follow_distance_max: float | None = Field(
        None, gt=0, description="Largest horizontal drone-rover distance while settled [m]"
    )
    wind_estimate_error_max: float | None = Field(
        None,
        gt=0,
        description=(
            "Largest error |F_w_hat - F_w| of the wind-force estimate in x and y within "
            "wind_estimate_window [N]"
        ),
    )
    wind_estimate_window: Band | None = Field(
        None, description="Window [from, to] in which the wind estimate is judged [s]"
    )
    failsafe_within: float | None = Field(
        None,
        gt=0,
        description="Longest time from faults.mission_stop_at until the drone leaves OFFBOARD [s]",
    )
    touchdown_speed_max: float | None = Field(
        None, gt=0, description="Largest vertical speed of the drone at touchdown [m/s]"
    )
    tether_breaks: bool | None = Field(
        None, description="true: the tether must part (tether.breaking_load); false: it must hold"
    )

    @model_validator(mode="after")
    def _bands_ordered(self) -> Expect:
        for name in ("tension_band", "tether_angle_band_deg", "wind_estimate_window"):
            band = getattr(self, name)
            if band is not None and not band[0] < band[1]:
                raise FieldError(name, "must be [low, high] with low < high", list(band))
        if self.wind_estimate_error_max is not None and self.wind_estimate_window is None:
            raise FieldError(
                "wind_estimate_window", "must be given with wind_estimate_error_max", None
            )
        return self

    def given(self) -> dict[str, Any]:
        """The criteria actually asked for (window settings excluded)."""
        skip = {"settle_time", "settle_margin", "wind_estimate_window"}
        return {k: v for k, v in self.model_dump().items() if v is not None and k not in skip}


#: s, the longest scenario: a week, for soaks of a simulator left running (issue 16); the bound
#: still catches a duration typed in the wrong unit (ms)
MAX_DURATION_S = 7 * 24 * 3600.0


class _File(_Strict):
    """The top level of a scenario file. Tables owned by other layers are kept raw here and
    validated by their own models in ``load_scenario``."""

    name: str | None = Field(
        None,
        min_length=1,
        pattern=r"^[A-Za-z0-9_.\-]+$",
        description=(
            "Name of the scenario, used in run folders and reports; default: the file's stem"
        ),
    )
    description: str = Field(
        "", description="One line on what the scenario shows (tetherkite scenarios lists it)"
    )
    duration: float = Field(
        gt=0, le=MAX_DURATION_S, description="Sim time the run lasts [s]; at most a week"
    )
    seed: int = Field(
        0, ge=0, lt=2**32, description="Seed of every random thing: turbulence, sensor noise [-]"
    )
    world: WorldSection = WorldSection()
    rover: dict[str, Any] = {}
    drone: dict[str, Any] = {}
    tether: dict[str, Any] = {}
    winch: dict[str, Any] | None = None
    loadcell: dict[str, Any] = {}
    wind: list[dict[str, Any]] = []
    autopilot: dict[str, Any] = {}
    rates: Rates = Rates()
    path: dict[str, Any] = {}
    controller: dict[str, Any] = {}
    faults: Faults = Faults()
    expect: Expect = Expect()


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Build with ``load_scenario``."""

    file: Path
    raw: dict[str, Any]
    top: _File
    world: WorldParams
    autopilot: AutopilotParams
    mission: MissionConfig

    @property
    def name(self) -> str:
        return self.top.name or self.file.stem

    @property
    def description(self) -> str:
        return self.top.description

    @property
    def duration(self) -> float:
        return self.top.duration

    @property
    def origin(self) -> GeodeticOrigin:
        """The geodetic point of the world's (0, 0, 0): ``[world] origin``."""
        return GeodeticOrigin(*self.top.world.origin)

    @property
    def seed(self) -> int:
        return self.top.seed

    @property
    def rates(self) -> Rates:
        return self.top.rates

    @property
    def faults(self) -> Faults:
        return self.top.faults

    @property
    def expect(self) -> Expect:
        return self.top.expect

    @cached_property
    def text(self) -> str:
        """The file exactly as it was read (written into the run folder as ``scenario.toml``)."""
        return self.file.read_text(encoding="utf-8")


def load_scenario(path: str | Path | None) -> Scenario:
    """Read and validate a scenario (a path or a packaged name); raise ``ScenarioError``."""
    file = scenario_path(path)
    raw = read_toml(file)
    top = validate(file, _File, raw)
    world = validate(file, WorldParams, _world_dict(top), _world_loc)
    # A scenario's drone starts in the air on its tether: unless told otherwise its firmware
    # starts armed and holding there (tetherkite.autopilot.params: start_airborne).
    if "client_latency_ticks" in top.autopilot:
        raise ScenarioError(
            file,
            "autopilot.client_latency_ticks",
            "no such key here: set [rates] client_latency_ticks",
            top.autopilot["client_latency_ticks"],
        )
    # the lockstep clock's latency is the firmware side's to keep: [rates] sets it there
    latency = {"client_latency_ticks": top.rates.client_latency_ticks}
    autopilot = validate(
        file, AutopilotParams, {"start_airborne": True, **top.autopilot, **latency}, ("autopilot",)
    )
    mission = mission_config_from(file, raw, drone_mass=world.drone.resolved_mass())
    if "start" not in top.drone:
        start = _equilibrium_drone_start(world, mission.controller)
        world = world.model_copy(update={"drone_start": start})
    return Scenario(file=file, raw=raw, top=top, world=world, autopilot=autopilot, mission=mission)


# ---------------------------------------------------------------------------------------------
# composing the world's model from the file's tables


def _world_dict(top: _File) -> dict[str, Any]:
    """``[rover] start`` / ``[drone] start`` are WorldParams' ``rover_start`` / ``drone_start``."""
    rover = {k: v for k, v in top.rover.items() if k != "start"}
    drone = {k: v for k, v in top.drone.items() if k != "start"}
    data: dict[str, Any] = {
        "physics_hz": top.world.physics_hz,
        "gravity": top.world.gravity,
        "air_density": top.world.air_density,
        "seed": top.seed,
        "rover": rover,
        "drone": drone,
        "tether": top.tether,
        "winch": top.winch,
        "loadcell": top.loadcell,
        "wind": top.wind,
    }
    if "start" in top.rover:
        data["rover_start"] = top.rover["start"]
    if "start" in top.drone:
        data["drone_start"] = top.drone["start"]
    return data


def _equilibrium_drone_start(
    world: WorldParams, controller: ControllerConfig
) -> tuple[float, float, float]:
    """The drone's equilibrium position (Eq. 4-6) relative to the rover, so a run does not begin
    with a fall: the tether stretched to carry T_eq (l + T_eq / K) at the angle alpha_eq, the
    drone ahead of the rover along +X_W (its thrust tilts towards +X_B at theta_eq > 0, so the
    tether pulls it back towards the rover). With a ``[winch]`` l is its ``initial_length`` and K
    is K(l) (``tetherkite.sim.winch``: ``tether.length`` is then the reference length of K)."""
    length = world.initial_tether_length()
    reach = length + controller.T_eq / world.tether.stiffness_at(length)
    x0, y0 = float(world.rover_start[0]), float(world.rover_start[1])
    rover_top, drone_below = attachment_heights(world.drone.variant)
    return (
        x0 + reach * math.cos(controller.alpha_eq),
        y0,
        rover_top + reach * math.sin(controller.alpha_eq) + drone_below,
    )


def attachment_heights(variant: str = "paper") -> tuple[float, float]:
    """Height of the tether's anchor on the rover above the ground (the rover's base sits on its
    wheels' axle, wheel_radius up, and the anchor is anchor_z above it), and of the drone's base
    above its tether attachment (-tether_attach_z), from the sim's URDFs."""
    rover = rover_properties()
    rover_top = float(rover["wheel_radius"]) + float(rover["anchor_z"])
    return rover_top, -float(drone_properties(variant)["tether_attach_z"])


def _world_loc(loc: tuple[Any, ...]) -> tuple[Any, ...]:
    head, rest = (loc[0], loc[1:]) if loc else ("", ())
    if head in ("physics_hz", "gravity", "air_density"):
        return ("world", head, *rest)
    if head == "rover_start":
        return ("rover", "start", *rest)
    if head == "drone_start":
        return ("drone", "start", *rest)
    if head == "wind" and len(rest) >= 2 and rest[1] in WIND_KINDS:
        return ("wind", rest[0], *rest[2:])
    return loc
