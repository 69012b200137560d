"""The drone's control side: commander, attitude loop (Eq. 30-32), mixer, failsafes.

Plain code on sim time, no protocol: :meth:`DroneControl.control` turns the current WorldState
into four rotor speeds at the physics rate; the MAVLink edge (:mod:`autopilot.mavlink_drone`)
hands it checked setpoints and requests and reads its state for telemetry. Modes:

- OFFBOARD: the last valid attitude setpoint (SET_ATTITUDE_TARGET). Its quaternion
  (LOCAL_NED -> FRD) becomes the paper's (phi^d, theta^d, psi^d); its thrust the collective
  F = thrust * max_thrust with max_thrust = 4 k_f w_max^2, hence omega^h = sqrt(F / 4 k_f)
  (Eq. 8). With the yaw rate given, yaw tracks body_yaw_rate (FRD, positive clockwise from
  above, so psi_dot^d = -body_yaw_rate) by integrating psi^d: the paper's experiment commanded
  yaw rate.
- STABILIZED (level hold): level, hold heading, keep the collective in force.
- AUTO.LAND and the default failsafe: level, descend at land_speed, disarm when landed.
- AUTO.LOITER: hold the 3-D position where engaged (see :mod:`autopilot.flight_modes`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tetherkite.autopilot.attitude import AttitudeTarget, pd_axes
from tetherkite.autopilot.control import Notice, Severity, VehicleControl
from tetherkite.autopilot.flight_modes import PositionHold, VerticalSpeedLoop
from tetherkite.autopilot.mixer import hover_speed, max_thrust, mix_rotors
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.autopilot.setpoints import AttitudeSetpoint
from tetherkite.common import frames
from tetherkite.common.px4_modes import LAND, LOITER, OFFBOARD, Mode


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


class DroneControl(VehicleControl):
    """The quadrotor's commander, attitude law and mixer.

    Typed state it exposes (beside :class:`~autopilot.control.VehicleControl`'s): ``state`` (the
    last WorldState observed), its attitude computed once per state for every reader: ``rot``
    (R_enu_flu, 9 floats row-major), ``eta`` (the paper's phi, theta, psi), ``rate_flu`` (body
    rates, FLU, rad/s); ``setpoint`` (the last valid AttitudeSetpoint) and
    ``applied_setpoint_ms`` (its time_boot_ms once a physics step has flown it); ``target``
    (the AttitudeTarget in force), ``collective`` (F, N) and ``rotor_speeds`` (rad/s).
    """

    kind = "drone"

    def __init__(self, physics: DronePhysics, params: AutopilotParams):
        super().__init__(params)
        self.physics = physics
        self.setpoint: AttitudeSetpoint | None = None
        self.target = AttitudeTarget()
        self.collective = 0.0
        self.state = None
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

    def preflight(self) -> tuple[bool, str]:
        if self.state is None:
            return False, "no state yet"
        if self.rot[8] < math.cos(self.params.max_tilt):
            return False, "vehicle not level"
        return True, ""

    # -- setpoints and transitions --------------------------------------------------------
    def set_setpoint(self, sp: AttitudeSetpoint, now: float) -> None:
        """A checked offboard attitude setpoint, received at sim time ``now``."""
        self.setpoint = sp
        self.commander.on_setpoint(now)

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
            self.notices.append(Notice(text, Severity.CRITICAL))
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
                    self.notices.append(Notice(self.commander.disarm("landed"), Severity.INFO))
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
                phi_d, theta_d, psi_d = frames.paper_euler_of_attitude_quaternion(sp.q)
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
