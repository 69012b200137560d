"""Validated configuration of the ground-side mission (pydantic, unknown keys are errors).

Nothing here knows the simulator: a user flying a real PX4 vehicle fills the same models. The
scenario loader (tetherkite.app.scenario) builds a MissionConfig from a scenario file.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from tetherkite.mission.control_config import ControllerConfig

Vec2 = tuple[float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class PathConfig(_Strict):
    """The rover's path in the paper's frame W (ENU, metres), and the Eq. 20 gains.

    kind "goal": drive to `goal` (the paper's simulation, from the origin to (−5, 5)).
    kind "line": move along the straight line from `start` to `goal` at `speed` (experiment Case 1).
    kind "circle": go round `center` through `start` at `speed`, `laps` times or forever
    (experiment Case 2).
    """

    kind: Literal["goal", "line", "circle"] = Field(
        "goal",
        description=(
            "Path: goal (drive to goal, the paper's simulation), line (start to goal at speed, "
            "experiment Case 1) or circle (round center through start at speed, experiment "
            "Case 2)"
        ),
    )
    start: Vec2 = Field(
        (0.0, 0.0), description="Start point of a line or circle, world frame W [m]"
    )
    goal: Vec2 = Field((-5.0, 5.0), description="Goal of a goal or line path, world frame W [m]")
    center: Vec2 = Field((0.0, 1.0), description="Centre of a circle, world frame W [m]")
    speed: float = Field(0.2, gt=0, description="Speed along a line or circle [m/s]")
    laps: float | None = Field(None, gt=0, description="Laps of a circle [-]; unset: forever")
    k_g_p: Vec2 = Field((0.4, 0.4), description="Gains rho of Eq. 20 along X_W, Y_W [1/s]")
    k_g_d: Vec2 = Field(
        (1.0, 1.0),
        description="Gains k_g^d of Eq. 20 along X_W, Y_W: the weight of the path velocity [-]",
    )
    max_speed: float = Field(
        1.0, gt=0, description="Top speed of the rover's commanded velocity [m/s]"
    )
    start_delay: float = Field(
        0.0, ge=0, description="Time after OFFBOARD before the path starts [s]"
    )

    @model_validator(mode="after")
    def _circle_has_radius(self) -> PathConfig:
        if self.kind == "circle" and self.start == self.center:
            raise ValueError("circle: start must differ from center (the radius would be 0)")
        return self


class LinkConfig(_Strict):
    """How the client reaches the vehicles (PX4 SITL's defaults)."""

    drone: str = "udpin:127.0.0.1:14540"
    rover: str = "udpin:127.0.0.1:14541"
    source_system: int = Field(255, ge=1, le=255)
    source_component: int = Field(190, ge=0, le=255)  # MAV_COMP_ID_MISSIONPLANNER
    heartbeat_timeout: float = Field(30.0, gt=0, description="wall s to wait for both vehicles")
    telemetry_timeout: float = Field(
        0.5, gt=0, description="wall s without telemetry before the loop holds its last command"
    )
    silence_timeout: float = Field(
        5.0, gt=0, description="wall s without telemetry before the client gives the vehicle up"
    )
    signing_key: str | None = Field(None, description="64 hex chars: MAVLink 2 signing secret")


class MissionConfig(_Strict):
    """Everything the offboard client needs to fly a scenario."""

    controller: ControllerConfig = ControllerConfig()
    path: PathConfig = PathConfig()
    link: LinkConfig = LinkConfig()
    control_hz: float = Field(50.0, gt=0, le=500)
    duration: float = Field(40.0, gt=0, description="s of sim time, then the client exits")
    drone_mass: float = Field(1.0, gt=0, description="kg, for Eq. 6-8")
    gravity: float = Field(9.81, gt=0)
    prestream: float = Field(1.2, gt=1.0, description="s of setpoints before asking OFFBOARD")
    mission_stop_at: float | None = Field(
        None, gt=0, description="s: the client stops sending, as a dead client would"
    )
    # the client's model of the tether, for the equilibrium geometry (Eq. 4-8 with K = EA / l)
    tether_length: float = Field(5.0, gt=0, description="m, l_ref: the length K is given at")
    tether_stiffness: float = Field(20.0, gt=0, description="N/m, K_ref at tether_length")
    winch_initial_length: float | None = Field(
        None, gt=0, description="m, the length out at the start when the rover has a winch"
    )

    @property
    def initial_tether_length(self) -> float:
        """The length out before the first WINCH_STATUS: the winch's start, else l_ref."""
        return self.winch_initial_length or self.tether_length
