"""The rover's MAVLink edge: sysid 2, MAV_TYPE_GROUND_ROVER, around a :class:`RoverControl`.

It takes SET_POSITION_TARGET_LOCAL_NED (position and/or velocity, NED, ArduPilot-style masks,
checked by :func:`autopilot.setpoints.parse_position_target`) and streams ATTITUDE,
LOCAL_POSITION_NED, SYS_STATUS (with GPS and PREARM_CHECK as the drone's), the shared messages of
:mod:`tetherkite.autopilot.vehicle` (GLOBAL_POSITION_INT, HOME_POSITION, ...), and the raw
load-cell samples as DEBUG_VECT "TETHER" (time_usec = the sample's sim time, the force the tether
exerts on the rover, newtons, NED) at the sensor's own sample times.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot.paramtable import rover_entries
from tetherkite.autopilot.rover import RoverControl
from tetherkite.autopilot.setpoints import parse_position_target
from tetherkite.autopilot.vehicle import MavlinkVehicle
from tetherkite.common import frames

STATE_FED = (
    mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
)
GPS = mavlink2.MAV_SYS_STATUS_SENSOR_GPS
SENSORS_PRESENT = STATE_FED | GPS | mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS


def tether_message(sample):
    """DEBUG_VECT "TETHER" of one load-cell sample: its sim time, its force in NED [N]."""
    x, y, z = frames.enu_to_ned_floats(sample.force)
    return mavlink2.MAVLink_debug_vect_message(
        b"TETHER", int(round(float(sample.t) * 1e6)), x, y, z
    )


class RoverMavlink(MavlinkVehicle):
    """The rover as a MAVLink system: ``control`` in, its telemetry and the load cell out."""

    control: RoverControl
    mav_type = mavlink2.MAV_TYPE_GROUND_ROVER
    streamed = (
        "HEARTBEAT",
        "ATTITUDE",
        "LOCAL_POSITION_NED",
        "SYS_STATUS",
        "SYSTEM_TIME",
        "HOME_POSITION",
        "GLOBAL_POSITION_INT",
    )

    def __init__(self, control: RoverControl, ports=(14541, 14551), sysid: int = 2, **kw):
        super().__init__(control, sysid, tuple(ports), **kw)
        self.handlers["SET_POSITION_TARGET_LOCAL_NED"] = self._on_set_position_target
        self._sample_sent = None

    def _param_entries(self):
        return rover_entries()

    def _on_set_position_target(self, msg, link, now: float) -> None:
        sp = parse_position_target(msg)
        self.control.set_setpoint(sp, now)
        self.last_setpoint_ms = sp.time_boot_ms

    def publish_due(self, now: float) -> None:
        """The physics step's load-cell sample (a new one only), then what is due."""
        s = self.control.state
        sample = None if s is None else s.loadcell
        if sample is not None and sample is not self._sample_sent:
            self._sample_sent = sample
            if self._notices:
                self._send_notices()  # the step's notices first, as its update() came first
            self.send(tether_message(sample))
        MavlinkVehicle.publish_due(self, now)  # not super(): a super object every physics step

    def _msg_ATTITUDE(self):
        s = self.control.state
        if s is None:
            return None
        rot = frames.quat_xyzw_rows(s.rover_quat.tolist())
        roll, pitch, yaw = frames.zyx_euler_from_rows(frames.rows_enu_flu_to_ned_frd(rot))
        p, q, r = frames.body_rate_flu_rows(rot, s.rover_omega.tolist())
        return mavlink2.MAVLink_attitude_message(self.time_boot_ms, roll, pitch, yaw, p, -q, -r)

    def _msg_LOCAL_POSITION_NED(self):
        s = self.control.state
        if s is None:
            return None
        p = frames.enu_to_ned_floats(s.rover_pos.tolist())
        v = frames.enu_to_ned_floats(s.rover_vel.tolist())
        return mavlink2.MAVLink_local_position_ned_message(self.time_boot_ms, *p, *v)

    def _pose_ned(self):
        s = self.control.state
        if s is None:
            return None
        p = frames.enu_to_ned_floats(s.rover_pos.tolist())
        v = frames.enu_to_ned_floats(s.rover_vel.tolist())
        rot = frames.quat_xyzw_rows(s.rover_quat.tolist())
        yaw = frames.zyx_euler_from_rows(frames.rows_enu_flu_to_ned_frd(rot))[2]
        return p, v, yaw

    def _msg_SYS_STATUS(self):
        health = mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        if self.control.state is not None:
            health |= STATE_FED
            if self.gps_fix():
                health |= GPS
            if self.ready_to_arm()[0]:
                health |= mavlink2.MAV_SYS_STATUS_PREARM_CHECK
        return mavlink2.MAVLink_sys_status_message(
            SENSORS_PRESENT, SENSORS_PRESENT, health, 0, 65535, -1, -1, 0, 0, 0, 0, 0, 0
        )
