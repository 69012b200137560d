"""The drone's MAVLink edge: sysid 1, MAV_TYPE_QUADROTOR, around a :class:`DroneControl`.

It reads the control side's state (:mod:`autopilot.drone`) into telemetry, only when a message is
due: ATTITUDE and ATTITUDE_QUATERNION (FRD in LOCAL_NED, from the attitude the control computed
once for the physics step), ATTITUDE_TARGET (the target in force, thrust normalised by
max_thrust), LOCAL_POSITION_NED, SYS_STATUS, EXTENDED_SYS_STATE, BATTERY_STATUS, and the shared
ones of :mod:`autopilot.vehicle`. SET_ATTITUDE_TARGET is checked by
:func:`autopilot.setpoints.parse_attitude_target` and handed over as an AttitudeSetpoint.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot.drone import DroneControl
from tetherkite.autopilot.paramtable import drone_entries
from tetherkite.autopilot.setpoints import parse_attitude_target
from tetherkite.autopilot.vehicle import MavlinkVehicle
from tetherkite.common import frames
from tetherkite.common.px4_modes import LAND, OFFBOARD

# MAV_SYS_STATUS_SENSOR bits this simulated vehicle really has (truth-fed IMU and controllers)
SENSORS_PRESENT = (
    mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink2.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink2.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
)


class DroneMavlink(MavlinkVehicle):
    """The drone as a MAVLink system: ``control`` in, its telemetry out."""

    control: DroneControl
    mav_type = mavlink2.MAV_TYPE_QUADROTOR
    stream_defaults_hz = {
        "HEARTBEAT": 1.0,
        "ATTITUDE": 50.0,
        "ATTITUDE_QUATERNION": 50.0,
        "ATTITUDE_TARGET": 10.0,
        "LOCAL_POSITION_NED": 50.0,
        "SYS_STATUS": 1.0,
        "EXTENDED_SYS_STATE": 1.0,
        "HOME_POSITION": 0.5,
        "BATTERY_STATUS": 1.0,
        "SYSTEM_TIME": 1.0,
    }

    def __init__(self, control: DroneControl, ports=(14540, 14550), sysid: int = 1, **kw):
        super().__init__(control, sysid, tuple(ports), **kw)
        self.handlers["SET_ATTITUDE_TARGET"] = self._on_set_attitude_target

    def _param_entries(self):
        physics = self.control.physics
        return drone_entries(lambda: physics.hover_thrust, lambda: physics.max_thrust)

    # -- setpoints in -------------------------------------------------------------------
    def _on_set_attitude_target(self, msg, link, now: float) -> None:
        sp = parse_attitude_target(msg)
        self.control.set_setpoint(sp, now)
        self.last_setpoint_ms = sp.time_boot_ms

    # -- telemetry out --------------------------------------------------------------------
    def _rates_frd(self) -> tuple[float, float, float]:
        p, q, r = self.control.rate_flu
        return p, -q, -r

    def _msg_ATTITUDE(self):
        if self.control.state is None:
            return None
        rows = frames.rows_enu_flu_to_ned_frd(self.control.rot)
        roll, pitch, yaw = frames.zyx_euler_from_rows(rows)
        p, q, r = self._rates_frd()
        return mavlink2.MAVLink_attitude_message(self.time_boot_ms, roll, pitch, yaw, p, q, r)

    def _msg_ATTITUDE_QUATERNION(self):
        if self.control.state is None:
            return None
        q = frames.rows_to_quat_wxyz(frames.rows_enu_flu_to_ned_frd(self.control.rot))
        p, qq, r = self._rates_frd()
        return mavlink2.MAVLink_attitude_quaternion_message(
            self.time_boot_ms, *q, p, qq, r, [0.0, 0.0, 0.0, 0.0]
        )

    def _msg_ATTITUDE_TARGET(self):
        c = self.control
        t = c.target
        q = frames.attitude_target_quaternion(t.phi, t.theta, t.psi)
        thrust = c.collective / c.physics.max_thrust
        return mavlink2.MAVLink_attitude_target_message(
            self.time_boot_ms, 0, q, t.phi_rate, -t.theta_rate, -t.psi_rate, thrust
        )

    def _msg_LOCAL_POSITION_NED(self):
        s = self.control.state
        if s is None:
            return None
        p = frames.enu_to_ned_floats(s.drone_pos.tolist())
        v = frames.enu_to_ned_floats(s.drone_vel.tolist())
        return mavlink2.MAVLink_local_position_ned_message(self.time_boot_ms, *p, *v)

    def _msg_SYS_STATUS(self):
        c = self.control.commander
        enabled = SENSORS_PRESENT if c.armed else 0
        if c.mode == OFFBOARD:
            # OFFBOARD flies the paper's constant collective: no altitude or position loop
            enabled &= ~(
                mavlink2.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
                | mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
            )
        return mavlink2.MAVLink_sys_status_message(
            SENSORS_PRESENT, enabled, SENSORS_PRESENT, 0, 0, -1, -1, 0, 0, 0, 0, 0, 0
        )

    def _msg_EXTENDED_SYS_STATE(self):
        s, c = self.control.state, self.control.commander
        landed = mavlink2.MAV_LANDED_STATE_ON_GROUND
        if s is not None and not bool(s.drone_contact_ground):
            landed = mavlink2.MAV_LANDED_STATE_IN_AIR
            if c.mode == LAND and c.armed:
                landed = mavlink2.MAV_LANDED_STATE_LANDING
        return mavlink2.MAVLink_extended_sys_state_message(0, landed)

    def _msg_BATTERY_STATUS(self):
        # a bench supply: the sim has no battery model, so capacity and charge are unknown (-1)
        cells = [4200] * 3 + [65535] * 7
        return mavlink2.MAVLink_battery_status_message(0, 1, 1, 32767, cells, -1, -1, -1, -1)
