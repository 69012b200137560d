"""The drone's MAVLink edge: sysid 1, MAV_TYPE_QUADROTOR, around a :class:`DroneControl`.

It reads the control side's state (:mod:`tetherkite.autopilot.drone`) into telemetry, only when a
message is due: ATTITUDE and ATTITUDE_QUATERNION (FRD in LOCAL_NED, from the attitude the control
computed once for the physics step), ATTITUDE_TARGET (the target in force, thrust normalised by
max_thrust), LOCAL_POSITION_NED, SYS_STATUS, EXTENDED_SYS_STATE, BATTERY_STATUS, GPS_RAW_INT,
ALTITUDE, VFR_HUD, and the shared ones of :mod:`tetherkite.autopilot.vehicle` (GLOBAL_POSITION_INT,
HOME_POSITION, ...). SET_ATTITUDE_TARGET is checked by
:func:`autopilot.setpoints.parse_attitude_target` and handed over as an AttitudeSetpoint.

Health, as MAVSDK reads it (``plugins/telemetry/telemetry_impl.cpp``; docs/px4-parity-notes.md
§6): SYS_STATUS has gyro, accelerometer, magnetometer, barometer, GPS, the attitude estimate
(AHRS, ATTITUDE_STABILIZATION) and the local position estimate (XY_POSITION_CONTROL, PX4's
mapping in streams/SYS_STATUS.hpp) present and enabled; each is healthy once there is a state
to read it from, GPS only with a 3-D fix (MAVSDK's is_global_position_ok, and through it
is_local_position_ok); MAV_SYS_STATUS_PREARM_CHECK is healthy when the vehicle can arm
(MAVSDK's is_armable).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot.commander import RTL, Result
from tetherkite.autopilot.drone import DroneControl
from tetherkite.autopilot.paramtable import drone_entries
from tetherkite.autopilot.setpoints import (
    parse_attitude_target,
    parse_global_target,
    parse_local_target,
)
from tetherkite.autopilot.vehicle import MavlinkVehicle, centidegrees
from tetherkite.common import frames
from tetherkite.common.px4_modes import LAND

# MAV_SYS_STATUS_SENSOR bits of what this simulated vehicle has, all fed from the truth: the
# sensors and estimates read from the state, the GPS, and the outputs
STATE_FED = (
    mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink2.MAV_SYS_STATUS_AHRS
    | mavlink2.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
)
GPS = mavlink2.MAV_SYS_STATUS_SENSOR_GPS
SENSORS_PRESENT = STATE_FED | GPS | mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
PREARM_CHECK = mavlink2.MAV_SYS_STATUS_PREARM_CHECK
BATTERY_MV = 12600  # the bench supply BATTERY_STATUS reports: 3 cells of 4.2 V
# its BATTERY_STATUS.voltages [mV]: the 3 cells, UINT16_MAX for the 7 cells it does not have
BATTERY_CELLS_MV = (4200,) * 3 + (65535,) * 7
# PX4 SITL's GPS (sensor_gps_sim): hdop 0.7 and vdop 1.1, which GPS_RAW_INT carries x 100 as
# eph/epv (streams/GPS_RAW_INT.hpp); eph 0.9 m, epv 1.78 m, speed accuracy 0.4 m/s as h_acc,
# v_acc, vel_acc [mm, mm/s]
GPS_EPH, GPS_EPV, GPS_H_ACC, GPS_V_ACC, GPS_VEL_ACC = 70, 110, 900, 1780, 400


class DroneMavlink(MavlinkVehicle):
    """The drone as a MAVLink system: ``control`` in, its telemetry out."""

    control: DroneControl
    mav_type = mavlink2.MAV_TYPE_QUADROTOR
    streamed = (
        "HEARTBEAT",
        "ATTITUDE",
        "ATTITUDE_QUATERNION",
        "ATTITUDE_TARGET",
        "LOCAL_POSITION_NED",
        "SYS_STATUS",
        "EXTENDED_SYS_STATE",
        "HOME_POSITION",
        "BATTERY_STATUS",
        "SYSTEM_TIME",
        "GLOBAL_POSITION_INT",
        "GPS_RAW_INT",
        "ALTITUDE",
        "VFR_HUD",
    )

    def __init__(self, control: DroneControl, ports=(14540, 14550), sysid: int = 1, **kw):
        super().__init__(control, sysid, tuple(ports), **kw)
        self.handlers["SET_ATTITUDE_TARGET"] = self._on_set_attitude_target
        self.handlers["SET_POSITION_TARGET_LOCAL_NED"] = self._on_set_position_target_local_ned
        self.handlers["SET_POSITION_TARGET_GLOBAL_INT"] = self._on_set_position_target_global_int
        self.commands[mavlink2.MAV_CMD_NAV_TAKEOFF] = self._cmd_nav_takeoff
        self.commands[mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH] = self._cmd_nav_return_to_launch
        self.commands[mavlink2.MAV_CMD_DO_REPOSITION] = self._cmd_do_reposition

    def _param_entries(self):
        physics = self.control.physics
        return drone_entries(lambda: physics.hover_thrust, lambda: physics.max_thrust)

    # -- setpoints in -------------------------------------------------------------------
    def _on_set_attitude_target(self, msg, link, now: float) -> None:
        sp = parse_attitude_target(msg)
        self.control.set_setpoint(sp, now)
        self.last_setpoint_ms = sp.time_boot_ms

    def _r_ned_frd(self):
        r = frames.rows_enu_flu_to_ned_frd(self.control.rot)
        return (r[0:3], r[3:6], r[6:9])

    def _on_set_position_target_local_ned(self, msg, link, now: float) -> None:
        pt = parse_local_target(msg, self._r_ned_frd())
        self.control.set_trajectory(pt, now)
        self.last_setpoint_ms = pt.time_boot_ms

    def _home_amsl(self) -> float:
        return self.origin.alt - float(self.control.home_ned[2])

    def _on_set_position_target_global_int(self, msg, link, now: float) -> None:
        pt = parse_global_target(msg, self.origin, self._home_amsl())
        self.control.set_trajectory(pt, now)
        self.last_setpoint_ms = pt.time_boot_ms

    # -- commands (PX4's Commander.cpp and navigator_main.cpp) ------------------------------
    def _answer(self, result: Result, text: str) -> tuple:
        ok = result == Result.ACCEPTED
        self.statustext(text, mavlink2.MAV_SEVERITY_INFO if ok else mavlink2.MAV_SEVERITY_WARNING)
        return result, None

    def _local_of(self, lat: float, lon: float, alt: float) -> tuple[float, float, float]:
        """LOCAL_NED of a latitude, longitude [deg] and altitude [m AMSL] (NaN stays NaN)."""
        n = e = d = math.nan
        if math.isfinite(lat) and math.isfinite(lon):
            n, e, _ = (float(v) for v in self.origin.to_local(lat, lon, self.origin.alt))
        if math.isfinite(alt):
            d = self.origin.alt - alt
        return n, e, d

    def _cmd_nav_takeoff(self, cmd, now: float):
        """NAV_TAKEOFF: AUTO.TAKEOFF; param 7 the altitude AMSL (NaN: current +
        MIS_TAKEOFF_ALT), params 5/6 lat/lon if both finite (navigator_main.cpp)."""
        lat, lon, alt = cmd.params[4], cmd.params[5], cmd.params[6]
        n, e, d = self._local_of(lat, lon, alt)
        xy = (n, e) if math.isfinite(n) and math.isfinite(e) else None
        z = d if math.isfinite(d) else None
        return self._answer(*self.control.request_takeoff(now, z, xy))

    def _cmd_nav_return_to_launch(self, cmd, now: float):
        return self._set_mode(RTL, now), None

    def _cmd_do_reposition(self, cmd, now: float):
        """DO_REPOSITION: go to param5/6 (lat, lon; NaN: here) at param7 (m AMSL; NaN: this
        altitude) and hold there in AUTO.LOITER."""
        if self.control.state is None:
            return Result.TEMPORARILY_REJECTED, None
        n, e, d = self._local_of(cmd.params[4], cmd.params[5], cmd.params[6])
        return self._answer(*self.control.request_reposition(now, (n, e, d)))

    # -- telemetry out (each builder: the pymavlink constructor's arguments, vehicle.py) -------
    def _euler_ned_frd(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) of the attitude in LOCAL_NED -> FRD."""
        return frames.zyx_euler_from_rows(frames.rows_enu_flu_to_ned_frd(self.control.rot))

    def _msg_ATTITUDE(self):
        c = self.control
        if c.state is None:
            return None
        roll, pitch, yaw = self._euler_ned_frd()
        p, q, r = c.rate_flu
        return (self.time_boot_ms, roll, pitch, yaw, p, -q, -r)

    def _msg_ATTITUDE_QUATERNION(self):
        c = self.control
        if c.state is None:
            return None
        w, x, y, z = frames.rows_to_quat_wxyz(frames.rows_enu_flu_to_ned_frd(c.rot))
        p, q, r = c.rate_flu
        return (self.time_boot_ms, w, x, y, z, p, -q, -r, [0.0, 0.0, 0.0, 0.0])

    def _msg_ATTITUDE_TARGET(self):
        c = self.control
        t = c.target
        q = frames.attitude_target_quaternion(t.phi, t.theta, t.psi)
        thrust = c.collective / c.physics.max_thrust
        return (self.time_boot_ms, 0, q, t.phi_rate, -t.theta_rate, -t.psi_rate, thrust)

    def _pose_ned(self):
        s = self.control.state
        if s is None:
            return None
        return (
            frames.enu_to_ned(s.drone.pos),
            frames.enu_to_ned(s.drone.vel),
            self._euler_ned_frd()[2],
        )

    def health(self) -> int:
        """SYS_STATUS onboard_control_sensors_health (module docstring)."""
        if self.control.state is None:
            return mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS  # nothing measured yet
        bits = STATE_FED | mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        if self.gps_fix():
            bits |= GPS
        if self.ready_to_arm()[0]:
            bits |= PREARM_CHECK
        return bits

    def _msg_SYS_STATUS(self):
        # PX4 (streams/SYS_STATUS.hpp): enabled = present, or required and unhealthy
        return (
            SENSORS_PRESENT, SENSORS_PRESENT, self.health(), 0, BATTERY_MV, -1, -1,
            0, 0, 0, 0, 0, 0,
        )  # fmt: skip

    def _landed_state(self) -> int:
        """MAV_LANDED_STATE: the control side's ``landed_state`` (its land detector), else
        derived from ground contact (LANDING while AUTO.LAND flies armed)."""
        landed = getattr(self.control, "landed_state", None)
        if landed is not None:
            return int(landed)
        s, c = self.control.state, self.control.commander
        if s is None or bool(s.drone_contact_ground):
            return mavlink2.MAV_LANDED_STATE_ON_GROUND
        if c.mode == LAND and c.armed:
            return mavlink2.MAV_LANDED_STATE_LANDING
        return mavlink2.MAV_LANDED_STATE_IN_AIR

    def _msg_EXTENDED_SYS_STATE(self):
        return (mavlink2.MAV_VTOL_STATE_UNDEFINED, self._landed_state())

    def _msg_GPS_RAW_INT(self):
        """GPS_RAW_INT as PX4 SITL sends it (streams/GPS_RAW_INT.hpp over sensor_gps_sim): the
        position without the simulated noise, time_usec the sample's boot time (SITL has no
        UTC), satellites SIM_GPS_USED, a 3-D fix from 4 of them."""
        pose = self.pose_ned()
        if pose is None:
            return None
        (n, e, d), (vn, ve, _), _ = pose
        lat, lon, alt = self.origin.to_global(n, e, d)
        sats = self.gps_satellites()
        fix = mavlink2.GPS_FIX_TYPE_3D_FIX if sats >= 4 else mavlink2.GPS_FIX_TYPE_NO_FIX
        alt_mm = int(round(alt * 1000.0))
        return (
            self.time_boot_ms * 1000, fix, int(round(lat * 1e7)), int(round(lon * 1e7)), alt_mm,
            GPS_EPH, GPS_EPV, int(round(math.hypot(vn, ve) * 100.0)),
            centidegrees(math.atan2(ve, vn)), sats, alt_mm, GPS_H_ACC, GPS_V_ACC, GPS_VEL_ACC,
            0, 0,
        )  # fmt: skip

    def _msg_ALTITUDE(self):
        """ALTITUDE (streams/ALTITUDE.hpp): monotonic (the barometer's, truth here) and AMSL
        altitudes, local (-z), relative to home; terrain and clearance NaN (no range sensor)."""
        pose = self.pose_ned()
        if pose is None:
            return None
        d = pose[0][2]
        amsl = self.origin.alt - d
        rel = float(self.control.home_ned[2]) - d
        return (self.time_boot_ms * 1000, amsl, amsl, -d, rel, math.nan, math.nan)

    def _msg_VFR_HUD(self):
        """VFR_HUD (streams/VFR_HUD.hpp): no airspeed sensor (NaN), ground speed, heading
        [deg], throttle [%] of the collective while armed, AMSL altitude, climb rate."""
        pose = self.pose_ned()
        if pose is None:
            return None
        (_, _, d), (vn, ve, vd), yaw = pose
        c = self.control
        throttle = c.collective / c.physics.max_thrust * 100.0 if c.commander.armed else 0.0
        return (
            math.nan, math.hypot(vn, ve), centidegrees(yaw) // 100, int(round(throttle)),
            self.origin.alt - d, -vd,
        )  # fmt: skip

    def _msg_BATTERY_STATUS(self):
        # a bench supply: the sim has no battery model, so capacity and charge are unknown (-1)
        return (0, 1, 1, 32767, list(BATTERY_CELLS_MV), -1, -1, -1, -1)
