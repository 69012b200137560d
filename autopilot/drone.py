"""The drone's firmware: commander, attitude loop (Eq. 30-32), mixer, MAVLink telemetry.

It runs at the physics rate inside the sim process: :meth:`DroneFirmware.control` turns the
current WorldState into four rotor speeds. Modes:

- OFFBOARD: the last valid SET_ATTITUDE_TARGET. Its quaternion (LOCAL_NED -> FRD) becomes the
  paper's (phi^d, theta^d, psi^d); its thrust the collective F = thrust * max_thrust with
  max_thrust = 4 k_f w_max^2, hence omega^h = sqrt(F / 4 k_f) (Eq. 8). With the yaw-rate bit
  not ignored, yaw tracks body_yaw_rate (FRD, positive clockwise from above, so psi_dot^d =
  -body_yaw_rate) by integrating psi^d: the paper's experiment commanded yaw rate.
- STABILIZED (level hold): level, hold heading, keep the collective in force.
- AUTO.LAND and the default failsafe: level, descend at land_speed, disarm when landed.
- AUTO.LOITER: hold the 3-D position where engaged (see :mod:`autopilot.flight_modes`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot import frames
from tetherkite.autopilot.attitude import AttitudeTarget, pd_axes
from tetherkite.autopilot.commander import LAND, LOITER, OFFBOARD, Mode
from tetherkite.autopilot.flight_modes import PositionHold, VerticalSpeedLoop
from tetherkite.autopilot.mixer import hover_speed, max_thrust, mix_rotors
from tetherkite.autopilot.paramtable import drone_entries
from tetherkite.autopilot.setpoints import (
    ATT_THROTTLE_IGNORE,
    AttitudeSetpoint,
    parse_attitude_target,
)
from tetherkite.autopilot.vehicle import MavlinkVehicle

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


@dataclass(frozen=True)
class DronePhysics:
    """What the firmware knows of its airframe: mass [kg], k_f [N s^2], w_max [rad/s], g."""

    mass: float
    k_f: float
    max_rotor_speed: float
    gravity: float = 9.81

    @property
    def max_thrust(self) -> float:
        return max_thrust(self.k_f, self.max_rotor_speed)

    @property
    def hover_thrust(self) -> float:
        """MPC_THR_HOVER = m g / max_thrust (normalised)."""
        return self.mass * self.gravity / self.max_thrust


class DroneFirmware(MavlinkVehicle):
    """sysid 1, MAV_TYPE_QUADROTOR."""

    kind = "drone"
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

    def __init__(self, physics: DronePhysics, ports=(14540, 14550), sysid: int = 1, **kw):
        self.physics = physics
        super().__init__(sysid, tuple(ports), **kw)
        self.setpoint: AttitudeSetpoint | None = None
        self.setpoint_received_at = -math.inf
        self.target = AttitudeTarget()
        self.collective = 0.0
        self.state = None
        self.home_ned = np.zeros(3)
        self._psi_track: float | None = None
        # what depends only on the setpoint (50 Hz), kept for the physics steps (240 Hz) using it
        self._sp_cache: AttitudeSetpoint | None = None
        self._sp_fixed: tuple = ()
        self._sp_target: AttitudeTarget | None = None
        self._sp_tilt = math.nan
        self._vz_loop: VerticalSpeedLoop | None = None
        self._hold: PositionHold | None = None
        self._landed_since: float | None = None
        self.applied_setpoint_ms: int | None = None
        self.rotor_speeds: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
        # the attitude of the last observed state, computed once for every consumer (control,
        # preflight, telemetry): rotation rows R_enu_flu, paper angles eta, FLU body rates
        self.rot: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        self.eta: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.rate_flu: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def _param_entries(self):
        return drone_entries(lambda: self.physics.hover_thrust, lambda: self.physics.max_thrust)

    # -- state in -----------------------------------------------------------------------
    def observe(self, state) -> None:
        """Latest WorldState (called after every physics step)."""
        first = self.state is None
        if first:
            self.home_ned = frames.enu_to_ned(state.drone_pos)
        self.state = state
        self.rot = rot = frames.quat_xyzw_rows(state.drone_quat.tolist())
        self.eta = frames.paper_euler_from_rows(rot)
        self.rate_flu = frames.body_rate_flu_rows(rot, state.drone_omega.tolist())
        if first and self.params.start_airborne:
            self.commander.armed = True
            self.commander.mode = LOITER
            self._on_arm_change(True)

    def _preflight(self) -> tuple[bool, str]:
        if self.state is None:
            return False, "no state yet"
        if self.rot[8] < math.cos(self.params.max_tilt):
            return False, "vehicle not level"
        return True, ""

    # -- setpoints ----------------------------------------------------------------------
    def _on_setpoint_message(self, msg, now: float) -> bool:
        if msg.get_type() != "SET_ATTITUDE_TARGET":
            return False
        sp = parse_attitude_target(msg)
        self.setpoint = sp
        self.setpoint_received_at = now
        self.last_setpoint_ms = self.setpoint.time_boot_ms
        self.commander.on_setpoint(now)
        return True

    def _on_mode_change(self, old: Mode, new: Mode) -> None:
        self._enter(new)

    def _on_arm_change(self, armed: bool) -> None:
        if armed:
            if self.collective <= 0.0:
                self.collective = self.physics.mass * self.physics.gravity
            self._enter(self.commander.mode)
        else:
            self.collective = 0.0

    def _enter(self, mode: Mode) -> None:
        s = self.state
        self._psi_track = None
        self._vz_loop = None
        self._hold = None
        if s is None:
            return
        p = self.params
        f0 = self.collective if self.collective > 0 else self.physics.mass * self.physics.gravity
        if mode in (LAND, LOITER):
            self._vz_loop = VerticalSpeedLoop(self.physics.mass, p.vz_kp, p.vz_ki, f0)
        if mode == LOITER:
            self._hold = PositionHold(np.asarray(s.drone_pos, float).copy(), g=self.physics.gravity)
        self.target = AttitudeTarget(psi=self.eta[2])

    # -- the control law ----------------------------------------------------------------
    def update(self, now: float) -> None:
        """Commander timers (offboard loss) and land detection; call once per physics step."""
        old = self.commander.mode
        for text in self.commander.update(now):
            self.statustext(text, 2)  # MAV_SEVERITY_CRITICAL
        if self.commander.mode != old:
            self._enter(self.commander.mode)
            if not self.commander.armed:
                self._on_arm_change(False)
        if self.commander.armed and self.commander.mode == LAND and self.state is not None:
            s = self.state
            on_ground = bool(s.drone_contact_ground) and abs(float(s.drone_vel[2])) < 0.2
            if on_ground:
                self._landed_since = self._landed_since if self._landed_since else now
                if now - self._landed_since > 0.5:
                    self.statustext(self.commander.disarm("landed"))
                    self._on_arm_change(False)
                    self._landed_since = None
            else:
                self._landed_since = None

    def control(self, dt: float) -> tuple[float, float, float, float]:
        """Rotor speeds 1..4 [rad/s] for the next physics step (runs at the physics rate)."""
        s = self.state
        if s is None or not self.commander.armed:
            self.rotor_speeds = (0.0, 0.0, 0.0, 0.0)
            return self.rotor_speeds
        phys = self.physics
        eta = self.eta
        mode = self.commander.mode
        sp = self.setpoint
        if mode == OFFBOARD and sp is not None:
            tgt = self._offboard_target(sp, eta, dt)
            if sp.thrust is not None:
                self.collective = sp.thrust * phys.max_thrust
            self.applied_setpoint_ms = sp.time_boot_ms
        elif mode in (LAND, LOITER) and self._vz_loop is not None:
            vz_target = -self.params.land_speed
            phi_d = theta_d = 0.0
            vz = float(s.drone_vel[2])
            if mode == LOITER and self._hold is not None:
                phi_d, theta_d, vz_target = self._hold.update(
                    s.drone_pos, s.drone_vel, eta[2], dt, self.params.max_tilt
                )
            self.collective = self._vz_loop.update(vz_target, vz, dt, self.rot[8], phys.max_thrust)
            tgt = AttitudeTarget(phi=phi_d, theta=theta_d, psi=self.target.psi)
        else:
            tgt = self.target
            if tgt.phi or tgt.theta or tgt.phi_rate or tgt.theta_rate or tgt.psi_rate:
                tgt = AttitudeTarget(psi=tgt.psi)
        self.target = tgt
        p = self.params
        d_phi, d_theta, d_psi = pd_axes(tgt, eta, self.rate_flu, p.k_eta_p, p.k_eta_d)
        self.rotor_speeds = mix_rotors(
            hover_speed(self.collective, phys.k_f), d_phi, d_theta, d_psi, phys.max_rotor_speed
        )
        return self.rotor_speeds

    def _offboard_target(self, sp: AttitudeSetpoint, eta, dt: float) -> AttitudeTarget:
        p_frd, q_frd, r_frd = sp.body_rates
        if sp.q is not None:
            max_tilt = self.params.max_tilt
            if self._sp_cache is not sp or self._sp_tilt != max_tilt:
                # a setpoint arrives at the control rate but is used at every physics step:
                # its angles, clipped (MPC_TILTMAX_AIR may change any time), and rates, once
                phi_d, theta_d, psi_d = frames.paper_euler_from_matrix(
                    frames.mavlink_quat_to_sim_matrix(sp.q)
                )
                self._sp_cache, self._sp_tilt = sp, max_tilt
                self._sp_fixed = (
                    min(max(phi_d, -max_tilt), max_tilt),
                    min(max(theta_d, -max_tilt), max_tilt),
                    psi_d,
                    p_frd or 0.0,
                    -(q_frd or 0.0),
                )
                self._sp_target = None
            phi_c, theta_c, psi_d, phi_rate, theta_rate = self._sp_fixed
            if r_frd is None:
                self._psi_track = None
                if self._sp_target is None:
                    self._sp_target = AttitudeTarget(
                        phi_c, theta_c, frames.wrap_pi(psi_d), phi_rate, theta_rate, 0.0
                    )
                return self._sp_target
        else:
            # attitude ignored: body rates only, integrated on the held target
            max_tilt = self.params.max_tilt
            phi_c = min(max(self.target.phi + (p_frd or 0.0) * dt, -max_tilt), max_tilt)
            theta_c = min(max(self.target.theta - (q_frd or 0.0) * dt, -max_tilt), max_tilt)
            psi_d = self.target.psi - (r_frd or 0.0) * dt
            phi_rate, theta_rate = p_frd or 0.0, -(q_frd or 0.0)
        psi_rate = 0.0
        if r_frd is not None:
            # yaw-rate mode: psi_dot^d = -r_frd (FRD z is down); psi^d integrates it
            psi_rate = -r_frd
            if self._psi_track is None:
                self._psi_track = eta[2]
            self._psi_track = frames.wrap_pi(self._psi_track + psi_rate * dt)
            psi_d = self._psi_track
        else:
            self._psi_track = None
        return AttitudeTarget(phi_c, theta_c, frames.wrap_pi(psi_d), phi_rate, theta_rate, psi_rate)

    # -- telemetry ----------------------------------------------------------------------
    def _rates_frd(self) -> tuple[float, float, float]:
        p, q, r = self.rate_flu
        return p, -q, -r

    def _msg_ATTITUDE(self):
        if self.state is None:
            return None
        roll, pitch, yaw = frames.zyx_euler_from_rows(frames.rows_enu_flu_to_ned_frd(self.rot))
        p, q, r = self._rates_frd()
        return mavlink2.MAVLink_attitude_message(self.time_boot_ms, roll, pitch, yaw, p, q, r)

    def _msg_ATTITUDE_QUATERNION(self):
        if self.state is None:
            return None
        q = frames.rows_to_quat_wxyz(frames.rows_enu_flu_to_ned_frd(self.rot))
        p, qq, r = self._rates_frd()
        return mavlink2.MAVLink_attitude_quaternion_message(
            self.time_boot_ms, *q, p, qq, r, [0.0, 0.0, 0.0, 0.0]
        )

    def _msg_ATTITUDE_TARGET(self):
        t = self.target
        r = frames.r_enu_flu_to_ned_frd(frames.matrix_from_paper_euler(t.phi, t.theta, t.psi))
        q = frames.matrix_to_quat_wxyz(r)
        thrust = self.collective / self.physics.max_thrust
        return mavlink2.MAVLink_attitude_target_message(
            self.time_boot_ms, 0, q, t.phi_rate, -t.theta_rate, -t.psi_rate, thrust
        )

    def _msg_LOCAL_POSITION_NED(self):
        if self.state is None:
            return None
        p = frames.enu_to_ned_floats(self.state.drone_pos.tolist())
        v = frames.enu_to_ned_floats(self.state.drone_vel.tolist())
        return mavlink2.MAVLink_local_position_ned_message(self.time_boot_ms, *p, *v)

    def _msg_SYS_STATUS(self):
        enabled = SENSORS_PRESENT if self.commander.armed else 0
        if self.commander.mode == OFFBOARD:
            # OFFBOARD flies the paper's constant collective: no altitude or position loop
            enabled &= ~(
                mavlink2.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
                | mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
            )
        return mavlink2.MAVLink_sys_status_message(
            SENSORS_PRESENT, enabled, SENSORS_PRESENT, 0, 0, -1, -1, 0, 0, 0, 0, 0, 0
        )

    def _msg_EXTENDED_SYS_STATE(self):
        landed = mavlink2.MAV_LANDED_STATE_ON_GROUND
        if self.state is not None and not bool(self.state.drone_contact_ground):
            landed = mavlink2.MAV_LANDED_STATE_IN_AIR
            if self.commander.mode == LAND and self.commander.armed:
                landed = mavlink2.MAV_LANDED_STATE_LANDING
        return mavlink2.MAVLink_extended_sys_state_message(0, landed)

    def _msg_HOME_POSITION(self):
        # no global frame in the sim: lat/lon/alt 0, local home = the start position (NED)
        h = self.home_ned
        return mavlink2.MAVLink_home_position_message(
            0, 0, 0, h[0], h[1], h[2], [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0
        )

    def _msg_BATTERY_STATUS(self):
        # a bench supply: the sim has no battery model, so capacity and charge are unknown (-1)
        cells = [4200] * 3 + [65535] * 7
        return mavlink2.MAVLink_battery_status_message(0, 1, 1, 32767, cells, -1, -1, -1, -1)


__all__ = ["DroneFirmware", "DronePhysics", "ATT_THROTTLE_IGNORE"]
