"""The drone's control side: commander, PX4-like flight modes, position and attitude loops, mixer.

Plain code on sim time, no protocol: :meth:`DroneControl.control` turns the current WorldState into
four rotor speeds at the physics rate; the MAVLink edge (:mod:`tetherkite.autopilot.mavlink_drone`)
hands it checked setpoints and requests and reads its state for telemetry. Modes:

- OFFBOARD with attitude setpoints (SET_ATTITUDE_TARGET): the last valid one. Its quaternion
  (LOCAL_NED -> FRD) becomes the paper's (phi^d, theta^d, psi^d); its thrust the collective
  F = thrust * max_thrust with max_thrust = 4 k_f w_max^2, hence omega^h = sqrt(F / 4 k_f)
  (Eq. 8). With the yaw rate given, yaw tracks body_yaw_rate (FRD, positive clockwise from
  above, so psi_dot^d = -body_yaw_rate) by integrating psi^d: the paper's experiment commanded
  yaw rate. With the attitude ignored and body rates given, the rates are integrated on the held
  target: body-rate control through the same PD law.
- OFFBOARD with position / velocity / acceleration setpoints (SET_POSITION_TARGET_*), and the auto
  modes AUTO.TAKEOFF, AUTO.LOITER, AUTO.LAND, AUTO.RTL and POSCTL (a hold with no sticks): PX4's
  multicopter position controller (:mod:`tetherkite.autopilot.position_control`, PX4's
  mc_pos_control) at ``POSITION_CONTROL_HZ``, fed by the mode's task
  (:mod:`tetherkite.autopilot.flight_modes`, PX4's navigator / flight tasks) or the offboard
  setpoint; its attitude and thrust setpoint is flown by the paper's PD attitude law (Eq. 30-32) and
  the mixer, like any attitude setpoint. The tether is not special-cased: its pull is one more force
  the velocity integrator learns.
- STABILIZED (level hold): level, hold heading, keep the collective in force.
- The offboard-loss failsafe (level and descend, or hold) and the airborne start's boot hold fly the
  firmware's tethered loops (:class:`tetherkite.autopilot.flight_modes.VerticalSpeedLoop`,
  :class:`~tetherkite.autopilot.flight_modes.PositionHold`): "level and descend" is the
  documented failsafe, and the packaged scenarios boot airborne in the hold. A mode the client
  asks for leaves them.

Landing and arming as PX4: a land detector (:mod:`tetherkite.autopilot.land_detector`, PX4's
MulticopterLandDetector) at the position-control rate gives ``landed_state`` (:class:`LandedState`,
MAV_LANDED_STATE's values, for EXTENDED_SYS_STATE); no thrust while landed until a setpoint asks to
take off (:class:`~tetherkite.autopilot.flight_modes.TakeoffHandling`); auto-disarm after
COM_DISARM_LAND seconds landed once it has flown (COM_DISARM_PRFLT if it never took off),
Commander.cpp's handleAutoDisarm, and then AUTO.LOITER (PX4's mode after disarming).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from tetherkite.autopilot.attitude import AttitudeTarget, pd_axes
from tetherkite.autopilot.commander import POSCTL, RTL, TAKEOFF, OffboardFlags, Result
from tetherkite.autopilot.control import Notice, Severity, VehicleControl
from tetherkite.autopilot.flight_modes import (
    GotoTask,
    HoldTask,
    LandTask,
    PositionHold,
    RtlTask,
    TakeoffHandling,
    TakeoffState,
    TakeoffTask,
    VerticalSpeedLoop,
)
from tetherkite.autopilot.land_detector import LandDetector, LandInputs
from tetherkite.autopilot.mixer import hover_speed, max_thrust, mix_rotors
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.autopilot.position_control import (
    Limits,
    MpcParams,
    PositionControl,
    TrajectorySetpoint,
    VehicleState,
    failsafe_setpoint,
)
from tetherkite.autopilot.setpoints import AttitudeSetpoint, PositionTarget
from tetherkite.common import frames
from tetherkite.common.px4_modes import LAND, LOITER, OFFBOARD, Mode

#: mc_pos_control's rate in PX4 SITL (it runs on each local-position estimate, 50 Hz
#: in SITL's EKF2 output); the land detector runs with it.
POSITION_CONTROL_HZ = 50.0
#: low-pass cut-off of the velocity derivative fed to the D term (PX4 MPC_VELD_LP, 5 Hz)
MPC_VELD_LP = 5.0
AUTO_MODES = (LAND, LOITER, TAKEOFF, RTL, POSCTL)


class LandedState(IntEnum):
    """MAV_LANDED_STATE's values (no pymavlink here): what EXTENDED_SYS_STATE reports."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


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


def mpc_params(params: AutopilotParams, physics: DronePhysics) -> MpcParams:
    """The position controller's MpcParams from the firmware's parameters and airframe."""
    hover = physics.hover_thrust
    return MpcParams(
        MPC_XY_P=params.MPC_XY_P,
        MPC_Z_P=params.MPC_Z_P,
        MPC_XY_VEL_P_ACC=params.MPC_XY_VEL_P_ACC,
        MPC_XY_VEL_I_ACC=params.MPC_XY_VEL_I_ACC,
        MPC_XY_VEL_D_ACC=params.MPC_XY_VEL_D_ACC,
        MPC_Z_VEL_P_ACC=params.MPC_Z_VEL_P_ACC,
        MPC_Z_VEL_I_ACC=params.MPC_Z_VEL_I_ACC,
        MPC_Z_VEL_D_ACC=params.MPC_Z_VEL_D_ACC,
        MPC_XY_VEL_MAX=params.MPC_XY_VEL_MAX,
        MPC_Z_VEL_MAX_UP=params.MPC_Z_VEL_MAX_UP,
        MPC_Z_VEL_MAX_DN=params.MPC_Z_VEL_MAX_DN,
        MPC_TILTMAX_AIR=math.degrees(params.max_tilt),
        MPC_THR_HOVER=hover,
        MPC_THR_MIN=min(params.MPC_THR_MIN, hover),
        MPC_THR_MAX=max(params.MPC_THR_MAX, hover),
        MPC_ACC_HOR=params.MPC_ACC_HOR,
        MPC_LAND_SPEED=params.land_speed,
    )


def _nan3() -> np.ndarray:
    return np.full(3, np.nan)


class RateGate:
    """A task on sim time at ``hz``: ``due(now)`` is True once per period."""

    def __init__(self, hz: float):
        self.period = 1.0 / hz
        self.next = -math.inf

    def due(self, now: float) -> bool:
        if now < self.next - 1e-9:
            return False
        self.next = now + self.period
        return True


class VelocityDerivative:
    """d/dt of the NED velocity, low-passed at ``MPC_VELD_LP`` (PX4's vel_dot): the position
    controller's D term and the land detector's specific force read ``value``."""

    def __init__(self):
        self.value = np.zeros(3)
        self._vel: np.ndarray | None = None
        self._t: float | None = None

    def update(self, vel_ned: np.ndarray, now: float) -> None:
        if self._vel is not None and now > self._t:
            dt = now - self._t
            a = dt / (dt + 1.0 / (2.0 * math.pi * MPC_VELD_LP))
            self.value = self.value + a * ((vel_ned - self._vel) / dt - self.value)
        self._vel, self._t = vel_ned, now


@dataclass
class AutoDisarm:
    """Commander.cpp's handleAutoDisarm state: whether the drone has flown since it armed, and
    since when it has been landed (None: not landed)."""

    taken_off: bool = False
    landed_since: float | None = None


class DroneControl(VehicleControl):
    """The quadrotor's commander, flight modes, position and attitude loops and mixer.

    Typed state it exposes (beside :class:`~tetherkite.autopilot.control.VehicleControl`'s):
    ``state`` (the last WorldState observed), its attitude computed once per state for every reader:
    ``rot`` (R_enu_flu, 9 floats row-major), ``eta`` (the paper's phi, theta, psi), ``rate_flu``
    (body rates, FLU, rad/s); ``setpoint`` (the last valid AttitudeSetpoint) and
    ``applied_setpoint_ms`` (its time_boot_ms once a physics step has flown it); ``trajectory`` (the
    last valid offboard PositionTarget); ``target`` (the AttitudeTarget in force), ``collective``
    (F, N) and ``rotor_speeds`` (rad/s); ``landed_state`` (:class:`LandedState`), ``landed`` (the
    land detector's verdict), ``takeoff_state``; ``pc_output`` (the last position-controller output,
    or None).
    """

    kind = "drone"

    def __init__(self, physics: DronePhysics, params: AutopilotParams):
        super().__init__(params)
        self.commander.estimate_ok = self._estimate_ok
        self.physics = physics
        self.setpoint: AttitudeSetpoint | None = None
        self.trajectory: PositionTarget | None = None
        self.target = AttitudeTarget()
        self.collective = 0.0
        self.state = None
        self.applied_setpoint_ms: int | None = None
        self.rotor_speeds: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
        # the attitude of the last observed state, for every consumer (control, preflight,
        # telemetry): rotation rows R_enu_flu, paper angles eta, FLU body rates
        self.rot: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        self.eta: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.rate_flu: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._psi_track: float | None = None  # psi^d integrated in yaw-rate mode
        # the tethered loops fly the failsafe and the airborne boot hold (module docstring)
        self._tethered = False
        self._vz_loop: VerticalSpeedLoop | None = None
        self._hold: PositionHold | None = None
        self._tethered_landed_since: float | None = None
        # PX4's position control: controller, mode task, its last output between cycles
        self._mpc = mpc_params(params, physics)
        self.pc = PositionControl(self._mpc)
        self.pc_output = None
        self._pc_gate = RateGate(POSITION_CONTROL_HZ)
        self._pc_last: float | None = None
        self._pc_target = AttitudeTarget()
        self._vz_sp = math.nan  # the vertical velocity setpoint (NaN: not controlled)
        self._vel_dot = VelocityDerivative()
        self._task = None
        # what a takeoff or reposition request asked for, until its task is made
        self._takeoff_z: float | None = None
        self._takeoff_xy: tuple[float, float] | None = None
        self._goto: np.ndarray | None = None
        self.takeoff = TakeoffHandling()
        # landing: PX4's land detector at the position-control rate, and auto-disarm
        self.land_detector = LandDetector(landed=True)
        self.landed = True
        self.landed_state = LandedState.ON_GROUND
        self._ld_gate = RateGate(POSITION_CONTROL_HZ)
        self._disarm = AutoDisarm()

    def set_params(self, params: AutopilotParams) -> None:
        super().set_params(params)
        self._mpc = mpc_params(params, self.physics)
        self.pc.params = self._mpc

    # -- state in -----------------------------------------------------------------------
    def observe(self, state) -> None:
        """Latest WorldState (called after every physics step)."""
        first = self.state is None
        if first:
            self.home_ned = frames.enu_to_ned(state.drone.pos)
        self.state = state
        drone = state.drone
        self.rot = rot = frames.quat_xyzw_rows(drone.quat)
        self.eta = frames.paper_euler_from_rows(rot)
        self.rate_flu = frames.body_rate_flu_rows(rot, drone.omega)
        if first:
            if self.params.start_airborne:
                self.land_detector = LandDetector(landed=False)
                self.landed = False
                self.landed_state = LandedState.IN_AIR
                self.commander.armed = True
                self.commander.mode = LOITER
                self._tethered = True
                self._on_arm_change(True)
            else:
                self.land_detector.force_landed(float(state.t))

    def _estimate_ok(self, flags: OffboardFlags) -> tuple[bool, str]:
        """offboardCheck.cpp's estimate checks: the sim's estimate is the truth, valid once
        there is a state."""
        if self.state is None:
            return False, "no local position estimate yet"
        return True, ""

    def preflight(self) -> tuple[bool, str]:
        if self.state is None:
            return False, "no state yet"
        if self.rot[8] < math.cos(self.params.max_tilt):
            return False, "vehicle not level"
        return True, ""

    # -- setpoints and requests -----------------------------------------------------------
    def set_setpoint(self, sp: AttitudeSetpoint, now: float) -> None:
        """A checked offboard attitude setpoint, received at sim time ``now``."""
        self.setpoint = sp
        flags = OffboardFlags.ATTITUDE if sp.q is not None else OffboardFlags.BODY_RATE
        self.commander.on_setpoint(now, flags)

    def set_trajectory(self, pt: PositionTarget, now: float) -> None:
        """A checked offboard position / velocity / acceleration setpoint (NED)."""
        self.trajectory = pt
        self.commander.on_setpoint(now, OffboardFlags(pt.flags))

    def request_takeoff(
        self, now: float, z_ned: float | None = None, xy_ned: tuple[float, float] | None = None
    ) -> tuple[Result, str]:
        """MAV_CMD_NAV_TAKEOFF: AUTO.TAKEOFF to ``z_ned`` (LOCAL_NED down, from param 7 AMSL)
        or the current altitude + MIS_TAKEOFF_ALT when None (takeoff.cpp)."""
        if self.state is None:
            return Result.TEMPORARILY_REJECTED, "Takeoff denied: no position"
        z_now = -self.state.drone.pos[2]
        text = ""
        if z_ned is None:
            z_ned = z_now - self.params.MIS_TAKEOFF_ALT
            text = "Using default takeoff altitude"
        elif z_ned > z_now:
            z_ned = z_now
            text = "Already higher than takeoff altitude"
        self._takeoff_z = z_ned
        self._takeoff_xy = xy_ned
        old = self.commander.mode
        result, mode_text = self.commander.request_mode(now, TAKEOFF)
        if result == Result.ACCEPTED:
            self._tethered = False
            if old == TAKEOFF:
                self._enter(TAKEOFF)
            elif old != self.commander.mode:
                self._on_mode_change(old, TAKEOFF)
        return result, text or mode_text

    def request_reposition(self, now: float, target_ned) -> tuple[Result, str]:
        """MAV_CMD_DO_REPOSITION: fly to ``target_ned`` and hold there (AUTO.LOITER), as PX4's
        navigator does with a reposition triplet; NaN components keep the current ones."""
        if self.state is None or self.landed or not self.commander.armed:
            return Result.TEMPORARILY_REJECTED, "Reposition denied: not flying"
        pos = frames.enu_to_ned(self.state.drone.pos)
        t = np.asarray(target_ned, dtype=float)
        self._goto = np.where(np.isfinite(t), t, pos)
        result, text = self.commander.request_mode(now, LOITER)
        if result == Result.ACCEPTED:
            self._tethered = False
            self._enter(LOITER)
        self._goto = None
        return result, text or "Reposition"

    def _on_mode_change(self, old: Mode, new: Mode) -> None:
        self._tethered = False
        self._enter(new)

    def _on_arm_change(self, armed: bool) -> None:
        if armed:
            if self.collective <= 0.0 and not self.landed:
                # armed in the air: start from hover (on the ground the takeoff handling
                # keeps the thrust at zero until a takeoff)
                self.collective = self.physics.mass * self.physics.gravity
            self._disarm = AutoDisarm()
            if not (self.commander.mode == TAKEOFF and self._task is not None):
                self._enter(self.commander.mode)  # (a takeoff asked for disarmed keeps its target)
        else:
            self.collective = 0.0
            self.takeoff.state = TakeoffState.DISARMED

    def _enter(self, mode: Mode) -> None:
        s = self.state
        self._psi_track = None
        self._vz_loop = None
        self._hold = None
        self._task = None
        if s is None:
            return
        p = self.params
        f0 = self.collective if self.collective > 0 else self.physics.mass * self.physics.gravity
        if self._tethered and mode in (LAND, LOITER):
            self._vz_loop = VerticalSpeedLoop(self.physics.mass, p.vz_kp, p.vz_ki, f0)
            if mode == LOITER:
                self._hold = PositionHold(np.array(s.drone.pos), g=self.physics.gravity)
        elif mode in AUTO_MODES:
            self._task = self._make_task(mode)
        self.target = AttitudeTarget(psi=self.eta[2])

    def _yaw_ned(self) -> float:
        return frames.zyx_euler_from_rows(frames.rows_enu_flu_to_ned_frd(self.rot))[2]

    def _make_task(self, mode: Mode):
        pos = frames.enu_to_ned(self.state.drone.pos)
        yaw = self._yaw_ned()
        if mode == TAKEOFF:
            xy = self._takeoff_xy or (pos[0], pos[1])
            z = (
                self._takeoff_z
                if self._takeoff_z is not None
                else pos[2] - (self.params.MIS_TAKEOFF_ALT)
            )
            return TakeoffTask((xy[0], xy[1]), min(z, pos[2]), yaw)
        if mode == LAND:
            return LandTask(pos, yaw)
        if mode == RTL:
            return RtlTask(pos, self.home_ned, yaw, self.params, self.landed)
        if self._goto is not None:
            return GotoTask(self._goto, yaw, self.params.NAV_ACC_RAD)
        return HoldTask(pos, yaw)

    # -- time-driven: commander, land detector, auto-disarm --------------------------------
    def update(self, now: float) -> None:
        """Commander timers (offboard loss), land detection and auto-disarm; call once per
        physics step."""
        old = self.commander.mode
        for text in self.commander.update(now):
            self.notices.append(Notice(text, Severity.CRITICAL))
        if self.commander.mode != old:
            self._tethered = True  # a failsafe: the tethered loops (module docstring)
            self._enter(self.commander.mode)
            if not self.commander.armed:
                self._on_arm_change(False)
        if self.state is None:
            return
        if self._ld_gate.due(now):
            self._vel_dot.update(frames.enu_to_ned(self.state.drone.vel), now)
            self._detect_landing(now)
        if self._tethered and self.commander.armed and self.commander.mode == LAND:
            s = self.state
            on_ground = s.drone_contact_ground and abs(s.drone.vel[2]) < 0.2
            if on_ground:
                if not self._tethered_landed_since:
                    self._tethered_landed_since = now
                if now - self._tethered_landed_since > 0.5:
                    self.notices.append(Notice(self.commander.disarm("landed"), Severity.INFO))
                    self._on_arm_change(False)
                    self._tethered_landed_since = None
            else:
                self._tethered_landed_since = None
        elif self._task is not None and isinstance(self._task, TakeoffTask) and self._task.done:
            # takeoff complete: the commander switches to Hold at the takeoff point
            target = self._task.target
            self.commander.mode = LOITER
            self._enter(LOITER)
            self._task = HoldTask(target, self._task.yaw)
            self.notices.append(Notice("Takeoff complete, holding", Severity.INFO))

    def _detect_landing(self, now: float) -> None:
        vx, vy, vz_up = self.state.drone.vel
        vz = -vz_up  # NED
        vxy = math.hypot(vx, vy)
        p, q, _ = self.rate_flu
        mt = self.physics.max_thrust
        thrust = self.collective / mt if self.commander.armed else 0.0
        f = float(np.linalg.norm(self._vel_dot.value - (0.0, 0.0, self.physics.gravity)))
        inp = LandInputs(vz, vxy, self._vz_sp, thrust, math.hypot(p, q), f)
        hover = self._mpc.MPC_THR_HOVER
        landed = self.land_detector.update(now, inp, self.params, hover, self._mpc.MPC_THR_MIN)
        self.landed = landed
        c = self.commander
        if not c.armed:
            self.landed_state = LandedState.ON_GROUND if landed else LandedState.IN_AIR
            return
        if not landed:
            self._disarm = AutoDisarm(taken_off=True)
        task = self._task
        if landed:
            self.landed_state = LandedState.ON_GROUND
        elif isinstance(task, TakeoffTask):
            self.landed_state = LandedState.TAKEOFF
        elif isinstance(task, LandTask) or (
            isinstance(task, RtlTask) and isinstance(task._task, LandTask)
        ):
            self.landed_state = LandedState.LANDING
        elif self._tethered and c.mode == LAND:
            self.landed_state = LandedState.LANDING
        else:
            self.landed_state = LandedState.IN_AIR
        if landed and not self._tethered:
            self._auto_disarm(now)

    def _auto_disarm(self, now: float) -> None:
        """Commander.cpp handleAutoDisarm: landed for COM_DISARM_LAND after a takeoff, for
        COM_DISARM_PRFLT if it never took off (<= 0 disables each)."""
        d = self._disarm
        wait = self.params.COM_DISARM_LAND if d.taken_off else self.params.COM_DISARM_PRFLT
        if wait <= 0.0:
            return
        if d.landed_since is None:
            d.landed_since = now
        if now - d.landed_since >= wait:
            why = "landing" if d.taken_off else "auto preflight disarming"
            self.notices.append(Notice(self.commander.disarm(why), Severity.INFO))
            self._on_arm_change(False)
            d.landed_since = None
            if self.commander.mode in (LAND, RTL, TAKEOFF):
                self.commander.mode = LOITER  # PX4's UserModeIntention::onDisarm
                self._enter(LOITER)

    # -- the control law ----------------------------------------------------------------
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
        offboard = mode == OFFBOARD
        trajectory = offboard and self.trajectory is not None and self._offboard_is_trajectory()
        if offboard and sp is not None and not trajectory:
            tgt = self._offboard_target(sp, eta, dt)
            if sp.thrust is not None:
                self.collective = sp.thrust * phys.max_thrust
            self.applied_setpoint_ms = sp.time_boot_ms
            self._vz_sp = math.nan
        elif self._vz_loop is not None and mode in (LAND, LOITER):
            vz_target = -self.params.land_speed
            phi_d = theta_d = 0.0
            pos, vel = s.drone.pos, s.drone.vel
            vz = vel[2]
            if mode == LOITER and self._hold is not None:
                phi_d, theta_d, vz_target = self._hold.update(
                    pos, vel, eta[2], dt, self.params.max_tilt
                )
            self.collective = self._vz_loop.update(vz_target, vz, dt, self.rot[8], phys.max_thrust)
            tgt = AttitudeTarget(phi=phi_d, theta=theta_d, psi=self.target.psi)
        elif trajectory or self._task is not None:
            tgt = self._position_control(s, trajectory)
        else:
            tgt = self.target
            if tgt.phi or tgt.theta or tgt.phi_rate or tgt.theta_rate or tgt.psi_rate:
                tgt = AttitudeTarget(psi=tgt.psi)
            self._vz_sp = math.nan
        self.target = tgt
        p = self.params
        d_phi, d_theta, d_psi = pd_axes(tgt, eta, self.rate_flu, p.k_eta_p, p.k_eta_d)
        omega_h = hover_speed(self.collective, phys.k_f)
        self.rotor_speeds = mix_rotors(omega_h, d_phi, d_theta, d_psi, phys.max_rotor_speed)
        return self.rotor_speeds

    def _offboard_is_trajectory(self) -> bool:
        flags = self.commander.offboard.flags
        return self.trajectory is not None and not flags & (
            OffboardFlags.ATTITUDE | OffboardFlags.BODY_RATE
        )

    def _position_control(self, s, trajectory: bool) -> AttitudeTarget:
        """PX4's mc_pos_control at POSITION_CONTROL_HZ; between its cycles the physics steps
        fly its last attitude and thrust setpoint."""
        now = float(s.t)
        if not self._pc_gate.due(now):
            return self._pc_target
        dt = 0.04 if self._pc_last is None else now - self._pc_last
        self._pc_last = now
        dt = min(max(dt, 0.002), 0.04)  # PositionControl's dt, PX4 constrains it to 2..40 ms
        pos = frames.enu_to_ned(s.drone.pos)
        vel = frames.enu_to_ned(s.drone.vel)
        # acc_lp is d/dt of the NED velocity (PX4's vel_dot, for the D term)
        est = VehicleState(pos, vel, self._vel_dot.value.copy(), self._yaw_ned())
        limits = Limits()
        if trajectory:
            sp = self._offboard_setpoint()
        else:
            auto = self._task.update(pos, now, self.params)
            sp, limits = auto.setpoint, auto.limits
        want = TakeoffHandling.wants_takeoff(sp, float(pos[2]))
        state = self.takeoff.update(self.commander.armed, self.landed, want, now, self.params)
        if state < TakeoffState.RAMPUP:
            # landed, not taking off: no thrust and the integrator held at zero (PX4 keeps the
            # acceleration setpoint at (0, 0, 100): thrust zero, attitude level)
            self.pc.reset_integral()
            self.collective = 0.0
            self._vz_sp = math.nan
            self.pc_output = None
            self._pc_target = AttitudeTarget(psi=self.eta[2])
            return self._pc_target
        if state == TakeoffState.RAMPUP:
            up = limits.vel_up if limits.vel_up is not None else self._mpc.MPC_Z_VEL_MAX_UP
            limits = Limits(limits.vel_xy, min(up, self.takeoff.ramp_vz), limits.vel_down)
        out = self.pc.update(est, sp, dt, limits)
        if out is None:
            # mc_pos_control: an invalid setpoint flies generateFailsafeSetpoint
            out = self.pc.update(est, failsafe_setpoint(est, self._mpc), dt, limits)
        if out is None:
            return self._pc_target
        self.pc_output = out
        att = out.attitude
        phi, theta, psi = frames.paper_euler_of_attitude_quaternion(att.q_d)
        self._pc_target = AttitudeTarget(phi, theta, psi, 0.0, 0.0, -att.yaw_sp_move_rate)
        self.collective = att.thrust * self.physics.max_thrust
        self._vz_sp = float(out.vel_sp[2])
        return self._pc_target

    def _offboard_setpoint(self) -> TrajectorySetpoint:
        """The offboard PositionTarget as PX4's trajectory_setpoint (NaN = not controlled)."""
        pt = self.trajectory
        return TrajectorySetpoint(
            position=np.array(pt.position, dtype=float),
            velocity=np.array(pt.velocity, dtype=float),
            acceleration=np.array(pt.acceleration, dtype=float),
            yaw=pt.yaw,
            yawspeed=pt.yawspeed,
        )

    def _offboard_target(self, sp: AttitudeSetpoint, eta, dt: float) -> AttitudeTarget:
        """The AttitudeTarget of an offboard setpoint: its attitude clipped to max_tilt and its
        roll and pitch rates, or, with the attitude ignored, the body rates integrated on the
        held target; with a yaw rate, psi^d integrates psi_dot^d = -r_frd (FRD z is down)."""
        p_frd, q_frd, r_frd = sp.body_rates
        phi_rate, theta_rate = p_frd or 0.0, -(q_frd or 0.0)
        if sp.q is not None:
            phi_d, theta_d, psi_d = frames.paper_euler_of_attitude_quaternion(sp.q)
        else:
            phi_d = self.target.phi + phi_rate * dt
            theta_d = self.target.theta + theta_rate * dt
            psi_d = self.target.psi - (r_frd or 0.0) * dt
        max_tilt = self.params.max_tilt
        phi_c = min(max(phi_d, -max_tilt), max_tilt)
        theta_c = min(max(theta_d, -max_tilt), max_tilt)
        psi_rate = 0.0
        if r_frd is not None:
            psi_rate = -r_frd
            if self._psi_track is None:
                self._psi_track = eta[2]
            self._psi_track = frames.wrap_pi(self._psi_track + psi_rate * dt)
            psi_d = self._psi_track
        else:
            self._psi_track = None
        return AttitudeTarget(phi_c, theta_c, frames.wrap_pi(psi_d), phi_rate, theta_rate, psi_rate)
