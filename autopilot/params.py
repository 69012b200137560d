"""AutopilotParams: the firmware's settings, the scenario's ``[autopilot]`` table.

Pure pydantic (no pybullet), so the scenario loader can validate it in any process. Field names
that are PX4 parameters keep PX4's spelling (COM_OF_LOSS_T); the paper's gains keep its symbols.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

Vec3 = tuple[float, float, float]
Vec2 = tuple[float, float]


class AutopilotParams(BaseModel):
    """Settings of both vehicles' firmware.

    - ``k_eta_p``, ``k_eta_d``: PD gains of Eq. 30-32 (roll, pitch, yaw), output rad/s of rotor
      speed deviation per rad (per rad/s). Paper §6.1: [100, 100, 100] and [20, 20, 20].
    - ``COM_OF_LOSS_T``: seconds without an offboard setpoint before the failsafe (PX4's name).
    - ``failsafe``: action on offboard loss. ``"descend"`` levels the drone and sinks at
      ``land_speed`` (PX4 AUTO.LAND), ``"hold"`` levels and holds height (AUTO.LOITER),
      ``"disarm"`` stops the rotors.
    - ``land_speed``: descent rate of LAND and of the failsafe [m/s] (PX4 MPC_LAND_SPEED).
    - ``vz_kp``, ``vz_ki``: vertical-speed loop of the firmware's own modes [N per m/s, N per m].
    - ``rover_law``: ``"tracker"`` (the rover's own go-to-goal / velocity tracker) or
      ``"paper"`` (Eq. 20 with k_g^p, k_g^d).
    - ``k_g_p``, ``k_g_d``: gains of Eq. 20 along X_W, Y_W (paper: [0.4, 0.4], [1, 1]).
    - ``lockstep_timeout``: wall seconds the lockstep clock waits for a tick's setpoints.
    - ``start_airborne``: the drone starts armed in AUTO.LOITER, holding its start position, as a
      tethered drone already flying when the ground client connects (a scenario starts it in the
      air on its tether, and the scenario loader makes this the default there); ``False`` (the
      default here) starts it disarmed in STABILIZED, as PX4 boots. Disarmed in the air it would
      fall for as long as a real-time client takes to connect.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    k_eta_p: Vec3 = (100.0, 100.0, 100.0)
    k_eta_d: Vec3 = (20.0, 20.0, 20.0)
    COM_OF_LOSS_T: float = Field(1.0, gt=0.0, le=60.0)
    failsafe: Literal["descend", "hold", "disarm"] = "descend"
    land_speed: float = Field(0.5, gt=0.0, le=3.0)
    vz_kp: float = Field(4.0, ge=0.0)
    vz_ki: float = Field(2.0, ge=0.0)
    offboard_min_rate_hz: float = Field(2.0, gt=0.0)
    offboard_min_time: float = Field(1.0, ge=0.0)
    max_tilt: float = Field(0.6, gt=0.0, le=1.5)
    rover_law: Literal["tracker", "paper"] = "tracker"
    k_g_p: Vec2 = (0.4, 0.4)
    k_g_d: Vec2 = (1.0, 1.0)
    rover_max_speed: float = Field(1.0, gt=0.0)
    rover_heading_gain: float = Field(3.0, gt=0.0)
    rover_speed_gain: float = Field(1.0, gt=0.0)
    rover_accept_radius: float = Field(0.05, ge=0.0)
    lockstep_timeout: float = Field(2.0, gt=0.0)
    start_airborne: bool = False

    @field_validator("k_eta_p", "k_eta_d", "k_g_p", "k_g_d")
    @classmethod
    def _non_negative(cls, v):
        if any(not (x >= 0.0) for x in v):
            raise ValueError(f"expected non-negative gains, got {list(v)}")
        return v
