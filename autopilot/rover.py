"""The rover's firmware: a MAVLink system of its own (sysid 2, MAV_TYPE_GROUND_ROVER).

It takes SET_POSITION_TARGET_LOCAL_NED (position and/or velocity, NED, ArduPilot-style masks)
in OFFBOARD, drives its wheels with :mod:`autopilot.rover_control`, brakes in any other mode or
when disarmed, and streams HEARTBEAT, LOCAL_POSITION_NED, ATTITUDE and the raw load-cell samples
as DEBUG_VECT "TETHER" (time_usec = the sample's sim time, the force the tether exerts on the
rover, newtons, NED) at the sensor's own sample times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot import frames
from tetherkite.autopilot.commander import OFFBOARD
from tetherkite.autopilot.paramtable import rover_entries
from tetherkite.autopilot.rover_control import (
    paper_velocity_xy,
    tracker_velocity_xy,
    unicycle_command,
    wheel_speeds,
)
from tetherkite.autopilot.setpoints import PositionSetpoint, parse_position_target
from tetherkite.autopilot.vehicle import MavlinkVehicle

SENSORS_PRESENT = (
    mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
)


@dataclass(frozen=True)
class RoverPhysics:
    """Drive geometry: wheel radius [m], track (wheel separation) [m], wheel limit [rad/s]."""

    wheel_radius: float
    track: float
    max_wheel_speed: float


class RoverFirmware(MavlinkVehicle):
    """sysid 2, MAV_TYPE_GROUND_ROVER."""

    kind = "rover"
    mav_type = mavlink2.MAV_TYPE_GROUND_ROVER
    stream_defaults_hz = {
        "HEARTBEAT": 1.0,
        "ATTITUDE": 50.0,
        "LOCAL_POSITION_NED": 50.0,
        "SYS_STATUS": 1.0,
        "SYSTEM_TIME": 1.0,
        "HOME_POSITION": 0.5,
    }

    def __init__(self, physics: RoverPhysics, ports=(14541, 14551), sysid: int = 2, **kw):
        self.physics = physics
        super().__init__(sysid, tuple(ports), **kw)
        self.setpoint: PositionSetpoint | None = None
        self.state = None
        self.home_ned = np.zeros(3)
        self.wheels = (0.0, 0.0)
        self.v_ref: tuple[float, float] = (0.0, 0.0)
        self._sp_cache: PositionSetpoint | None = None
        self._sp_world: tuple = (None, None)
        self.tether_samples_sent = 0
        self.applied_setpoint_ms: int | None = None

    def _param_entries(self):
        return rover_entries()

    def observe(self, state) -> None:
        if self.state is None:
            self.home_ned = frames.enu_to_ned(state.rover_pos)
        self.state = state
        sample = getattr(state, "loadcell", None)
        if sample is not None:
            self.send(self._tether_message(sample))

    def _tether_message(self, sample):
        x, y, z = frames.enu_to_ned_floats(sample.force)
        self.tether_samples_sent += 1
        return mavlink2.MAVLink_debug_vect_message(
            b"TETHER", int(round(float(sample.t) * 1e6)), x, y, z
        )

    def _on_setpoint_message(self, msg, now: float) -> bool:
        if msg.get_type() != "SET_POSITION_TARGET_LOCAL_NED":
            return False
        self.setpoint = parse_position_target(msg)
        self.last_setpoint_ms = self.setpoint.time_boot_ms
        self.commander.on_setpoint(now)
        return True

    def update(self, now: float) -> None:
        for text in self.commander.update(now):
            self.statustext(text, 2)

    def brake(self) -> bool:
        """True when the wheels should be held (disarmed or not driving)."""
        return not (self.commander.armed and self.commander.mode == OFFBOARD)

    def control(self, dt: float) -> tuple[float, float]:
        """Wheel speeds (left, right) [rad/s] (runs at the physics rate)."""
        s = self.state
        if s is None or self.brake() or self.setpoint is None:
            self.wheels = (0.0, 0.0)
            self.v_ref = (0.0, 0.0)
            return self.wheels
        sp = self.setpoint
        if sp is not self._sp_cache:
            # NED -> W (ENU): (n, e) -> (e, n), once per setpoint, not per physics step
            goal = None if sp.position is None else (sp.position[1], sp.position[0])
            vel = None if sp.velocity is None else (sp.velocity[1], sp.velocity[0])
            self._sp_cache, self._sp_world = sp, (goal, vel)
        goal, vel = self._sp_world
        p = self.params
        px, py, _ = s.rover_pos.tolist()
        if p.rover_law == "paper":
            v_ref = paper_velocity_xy(px, py, goal, vel, p.k_g_p, p.k_g_d)
        else:
            v_ref = tracker_velocity_xy(
                px, py, goal, vel, p.rover_speed_gain, p.rover_max_speed, p.rover_accept_radius
            )
        self.v_ref = v_ref
        yaw = frames.paper_yaw_of_quat_xyzw(s.rover_quat.tolist())
        v, w = unicycle_command(v_ref, yaw, p.rover_heading_gain)
        ph = self.physics
        self.wheels = wheel_speeds(v, w, ph.wheel_radius, ph.track, ph.max_wheel_speed)
        self.applied_setpoint_ms = sp.time_boot_ms
        return self.wheels

    # -- telemetry ----------------------------------------------------------------------
    def _msg_ATTITUDE(self):
        s = self.state
        if s is None:
            return None
        rot = frames.quat_xyzw_rows(s.rover_quat.tolist())
        roll, pitch, yaw = frames.zyx_euler_from_rows(frames.rows_enu_flu_to_ned_frd(rot))
        p, q, r = frames.body_rate_flu_rows(rot, s.rover_omega.tolist())
        return mavlink2.MAVLink_attitude_message(self.time_boot_ms, roll, pitch, yaw, p, -q, -r)

    def _msg_LOCAL_POSITION_NED(self):
        s = self.state
        if s is None:
            return None
        p = frames.enu_to_ned_floats(s.rover_pos.tolist())
        v = frames.enu_to_ned_floats(s.rover_vel.tolist())
        return mavlink2.MAVLink_local_position_ned_message(self.time_boot_ms, *p, *v)

    def _msg_SYS_STATUS(self):
        enabled = SENSORS_PRESENT if self.commander.armed else 0
        return mavlink2.MAVLink_sys_status_message(
            SENSORS_PRESENT, enabled, SENSORS_PRESENT, 0, 0, -1, -1, 0, 0, 0, 0, 0, 0
        )

    def _msg_HOME_POSITION(self):
        h = self.home_ned
        return mavlink2.MAVLink_home_position_message(
            0, 0, 0, h[0], h[1], h[2], [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0
        )
