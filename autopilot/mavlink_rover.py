"""The rover's MAVLink edge: sysid 2, MAV_TYPE_GROUND_ROVER, around a :class:`RoverControl`.

It takes SET_POSITION_TARGET_LOCAL_NED (position and/or velocity, NED, ArduPilot-style masks,
checked by :func:`autopilot.setpoints.parse_position_target`) and streams ATTITUDE,
LOCAL_POSITION_NED, SYS_STATUS (with GPS and PREARM_CHECK as the drone's), the shared messages of
:mod:`tetherkite.autopilot.vehicle` (GLOBAL_POSITION_INT, HOME_POSITION, ...), and the raw
load-cell samples as DEBUG_VECT "TETHER" (time_usec = the sample's sim time, the force the tether
exerts on the rover, newtons, NED) at the sensor's own sample times.

The winch (when the world has one), as common.xml has it:

- WINCH_STATUS at 10 Hz (:func:`winch_status_fields`): time_usec (sim time), line_length [m],
  speed [m/s, + paying out], tension [**kg**, the spec's unit: the line force at the drum in
  kilogram-force, |F| / g_0 with g_0 = 9.80665 m/s^2], voltage and current NaN and temperature
  INT16_MAX (the spec's "unknown"), status MAV_WINCH_STATUS_* flags: HEALTHY (line intact),
  FULLY_RETRACTED (at min_length), MOVING (|speed| > 1 cm/s), CLUTCH_ENGAGED (relaxed: the spec's
  "clutch engaged allowing motor to move freely"), and after a break ABANDON_LINE (1024, current
  common.xml; pymavlink 2.4.50's copy stops at CLUTCH_ENGAGED) instead of HEALTHY: of the spec's
  flags the one that says the line is gone.
- MAV_CMD_DO_WINCH (COMMAND_LONG / COMMAND_INT; param1 instance 1 (0 or NaN too), param2
  WINCH_ACTIONS, param3 length [m, + releases], param4 rate [m/s, + releases]): WINCH_RELAXED,
  WINCH_RELATIVE_LENGTH_CONTROL (param4, when finite and non-zero, caps the speed) and
  WINCH_RATE_CONTROL are ACCEPTED; a relative length ending outside [min_length, max_length], a
  rate above max_speed or a rate pointing past the limit the line is at is DENIED with a
  STATUSTEXT naming the limit (a rate within the limits runs until the line reaches one, where the
  drum stops); other actions are UNSUPPORTED; a command to a parted tether is DENIED. A DO_WINCH
  takes control from the length schedule.
- The tether's break: STATUSTEXT (MAV_SEVERITY_CRITICAL) "Tether parted at the rover end at
  t=12.34 s" once (the control side's notice), and the flag above.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot.commander import Result
from tetherkite.autopilot.paramtable import rover_entries
from tetherkite.autopilot.rover import RoverControl
from tetherkite.autopilot.setpoints import parse_position_target
from tetherkite.autopilot.vehicle import Answer, Command, MavlinkVehicle
from tetherkite.autopilot.winch_control import LIMIT_TOLERANCE, WinchMode
from tetherkite.common import frames

STATE_FED = (
    mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
)
GPS = mavlink2.MAV_SYS_STATUS_SENSOR_GPS
SENSORS_PRESENT = STATE_FED | GPS | mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS


#: kilogram-force [N]: WINCH_STATUS.tension is in kg (PX4's CONSTANTS_ONE_G)
G0 = 9.80665
#: MAV_WINCH_STATUS_ABANDON_LINE of current common.xml (not in pymavlink 2.4.50's copy)
MAV_WINCH_STATUS_ABANDON_LINE = 1024
#: WINCH_STATUS.temperature when unknown (the spec: INT16_MAX)
INT16_MAX = 32767
#: m/s: faster than this the drum counts as MOVING
MOVING_SPEED = 0.01


def winch_status_flags(length: float, speed: float, relaxed: bool, broken: bool, limits) -> int:
    """MAV_WINCH_STATUS_* flags of the winch's state (module docstring)."""
    flags = MAV_WINCH_STATUS_ABANDON_LINE if broken else mavlink2.MAV_WINCH_STATUS_HEALTHY
    if length <= limits.min_length + LIMIT_TOLERANCE:
        flags |= mavlink2.MAV_WINCH_STATUS_FULLY_RETRACTED
    if abs(speed) > MOVING_SPEED:
        flags |= mavlink2.MAV_WINCH_STATUS_MOVING
    if relaxed:
        flags |= mavlink2.MAV_WINCH_STATUS_CLUTCH_ENGAGED
    return flags


def winch_status_fields(t: float, winch, tension_n: float, limits) -> tuple:
    """WINCH_STATUS's constructor arguments for a ``WinchState`` at sim time ``t``, line force
    ``tension_n`` [N] -> kg."""
    flags = winch_status_flags(
        float(winch.length), float(winch.speed), bool(winch.relaxed), bool(winch.broken), limits
    )
    return (
        int(round(t * 1e6)),
        float(winch.length),
        float(winch.speed),
        float(tension_n) / G0,
        math.nan,
        math.nan,
        INT16_MAX,
        flags,
    )


def tether_fields(sample) -> tuple:
    """DEBUG_VECT "TETHER"'s constructor arguments for one load-cell sample: its sim time, its
    force in NED [N]."""
    x, y, z = frames.enu_to_ned(sample.force)
    return (b"TETHER", int(round(float(sample.t) * 1e6)), x, y, z)


DEBUG_VECT = mavlink2.MAVLink_debug_vect_message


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
        "WINCH_STATUS",
    )

    def __init__(self, control: RoverControl, ports=(14541, 14551), sysid: int = 2, **kw):
        super().__init__(control, sysid, tuple(ports), **kw)
        self.handlers["SET_POSITION_TARGET_LOCAL_NED"] = self._on_set_position_target
        self.commands[mavlink2.MAV_CMD_DO_WINCH] = self._cmd_do_winch
        self._sample_sent = None  # the last load-cell sample sent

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
            fields = tether_fields(sample)
            for link in self.links:
                link.send_fields(DEBUG_VECT, fields)
        super().publish_due(now)

    # -- telemetry out (each builder: the pymavlink constructor's arguments, vehicle.py) -------
    def _msg_ATTITUDE(self):
        s = self.control.state
        if s is None:
            return None
        rot = frames.quat_xyzw_rows(s.rover.quat)
        roll, pitch, yaw = frames.zyx_euler_from_rows(frames.rows_enu_flu_to_ned_frd(rot))
        p, q, r = frames.body_rate_flu_rows(rot, s.rover.omega)
        return (self.time_boot_ms, roll, pitch, yaw, p, -q, -r)

    def _pose_ned(self):
        s = self.control.state
        if s is None:
            return None
        rot = frames.quat_xyzw_rows(s.rover.quat)
        heading = frames.zyx_euler_from_rows(frames.rows_enu_flu_to_ned_frd(rot))[2]
        return frames.enu_to_ned(s.rover.pos), frames.enu_to_ned(s.rover.vel), heading

    def _msg_SYS_STATUS(self):
        health = mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        if self.control.state is not None:
            health |= STATE_FED
            if self.gps_fix():
                health |= GPS
            if self.ready_to_arm()[0]:
                health |= mavlink2.MAV_SYS_STATUS_PREARM_CHECK
        return (SENSORS_PRESENT, SENSORS_PRESENT, health, 0, 65535, -1, -1, 0, 0, 0, 0, 0, 0)

    # -- the winch -------------------------------------------------------------------------
    def _msg_WINCH_STATUS(self):
        s = self.control.state
        w = self.control.winch
        if w is None or s is None or s.winch is None:
            return None  # no winch fitted: nothing to report
        tension = float(np.linalg.norm(s.tension_rover))
        return winch_status_fields(float(s.t), s.winch, tension, w.limits)

    def _cmd_do_winch(self, cmd: Command, now: float) -> Answer:
        """MAV_CMD_DO_WINCH (module docstring): the answer and, if refused, why (STATUSTEXT)."""
        w = self.control.winch
        s = self.control.state
        warn = mavlink2.MAV_SEVERITY_WARNING
        if w is None or s is None or s.winch is None:
            self.statustext("Winch: none fitted", warn)
            return Result.UNSUPPORTED, None
        instance = cmd.param(1, 1.0)
        if instance not in (0.0, 1.0):
            return self._winch_denied(f"Winch: no instance {instance:g}")
        if self.control.tether_break is not None:
            return self._winch_denied("Winch: tether parted")
        action = cmd.param(2, -1.0)
        length = float(s.winch.length)
        if action == mavlink2.WINCH_RELAXED:
            w.relax()
            return Result.ACCEPTED, None
        if action == mavlink2.WINCH_RELATIVE_LENGTH_CONTROL:
            delta = cmd.param(3, math.nan)
            why = w.check(length, WinchMode.LENGTH, delta)
            if why:
                return self._winch_denied(why)
            w.go_to(length + delta, abs(cmd.param(4, 0.0)))
            return Result.ACCEPTED, None
        if action == mavlink2.WINCH_RATE_CONTROL:
            rate = cmd.param(4, math.nan)
            why = w.check(length, WinchMode.RATE, rate)
            if why:
                return self._winch_denied(why)
            w.run_at(rate)
            return Result.ACCEPTED, None
        self.statustext(f"Winch: action {action:g} unsupported", warn)
        return Result.UNSUPPORTED, None

    def _winch_denied(self, why: str) -> Answer:
        """A DO_WINCH refused: DENIED, and why as a STATUSTEXT (warning)."""
        self.statustext(why, mavlink2.MAV_SEVERITY_WARNING)
        return Result.DENIED, None
