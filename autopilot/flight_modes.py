"""The firmware's own outer loops for the non-OFFBOARD modes (pure code, no protocol).

Two families. PX4's auto modes (AUTO.TAKEOFF, AUTO.LOITER, AUTO.LAND, AUTO.RTL, a reposition)
are tasks that turn the vehicle's NED position into a ``trajectory_setpoint`` and per-cycle
limits for :class:`autopilot.position_control.PositionControl`, as PX4's navigator and flight
tasks (FlightTaskAuto) feed mc_pos_control: :class:`HoldTask`, :class:`TakeoffTask`,
:class:`GotoTask`, :class:`LandTask`, :class:`RtlTask`, and :class:`TakeoffHandling` (PX4's
``mc_pos_control/Takeoff/Takeoff.cpp``: no thrust until a setpoint asks to leave the ground).

The tethered loops (ENU/paper frame) fly the offboard-loss failsafe and the airborne start's
boot hold (the packaged scenarios' expectations are set on them):

- LAND and the default failsafe: level (phi = theta = 0), hold heading, and track a vertical
  speed of -land_speed with a PI loop on the collective (:class:`VerticalSpeedLoop`);
- LOITER (the loiter-like hold): hold the 3-D position where the mode was engaged with a PID on
  position (tilt from the horizontal acceleration wanted, small-angle inverse of Eq. 2/Eq. 3)
  and the same vertical loop; the integrators learn the tether's pull, so it leans against it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from tetherkite.autopilot.position_control import Limits, TrajectorySetpoint

NAN = math.nan


@dataclass
class VerticalSpeedLoop:
    """Collective F [N] from a vertical-speed error: F = F_0 + m (k_p e + k_i integral(e)) / c.

    ``F_0`` is the collective in force when the loop starts (bumpless), ``c`` = cos(tilt)
    compensates the tilted thrust. The integral is clamped to keep F within [0, F_max].
    """

    mass: float
    k_p: float
    k_i: float
    f0: float
    integral: float = 0.0

    def update(self, vz_target: float, vz: float, dt: float, tilt_cos: float, f_max: float):
        e = vz_target - vz
        self.integral += e * dt
        lim = f_max / max(self.mass * max(self.k_i, 1e-9), 1e-9)
        self.integral = float(np.clip(self.integral, -lim, lim))
        f = self.f0 + self.mass * (self.k_p * e + self.k_i * self.integral)
        return float(np.clip(f / max(tilt_cos, 0.5), 0.0, f_max))


@dataclass
class PositionHold:
    """Loiter: PID on position. Returns (phi_d, theta_d) and a vertical-speed target.

    Horizontal acceleration wanted a = k_p (p_d - p) - k_d v + k_i integral(p_d - p) in W; in the
    yaw-aligned frame the small-angle Eq. 3 gives a_x' = g theta, a_y' = -g phi.
    """

    target: np.ndarray
    k_p: float = 1.5
    k_d: float = 2.0
    k_i: float = 0.4
    k_z: float = 1.5
    g: float = 9.81
    integral: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def update(self, pos, vel, psi: float, dt: float, max_tilt: float):
        err = self.target[:2] - np.asarray(pos[:2])
        self.integral = np.clip(self.integral + err * dt, -3.0, 3.0)
        a = self.k_p * err - self.k_d * np.asarray(vel[:2]) + self.k_i * self.integral
        c, s = math.cos(psi), math.sin(psi)
        ax_b = c * a[0] + s * a[1]
        ay_b = -s * a[0] + c * a[1]
        theta = float(np.clip(ax_b / self.g, -max_tilt, max_tilt))
        phi = float(np.clip(-ay_b / self.g, -max_tilt, max_tilt))
        vz_target = float(np.clip(self.k_z * (self.target[2] - pos[2]), -1.0, 1.0))
        return phi, theta, vz_target


# -- PX4's auto modes (NED) -----------------------------------------------------------------


@dataclass(frozen=True)
class AutoSetpoint:
    """One auto-mode cycle: the setpoint, its limits, and what the setpoint is (PX4's
    position_setpoint type, read by EXTENDED_SYS_STATE): ``takeoff``, ``landing``."""

    setpoint: TrajectorySetpoint
    limits: Limits
    takeoff: bool = False
    landing: bool = False


def _position(p, yaw: float) -> TrajectorySetpoint:
    return TrajectorySetpoint(position=np.asarray(p, dtype=float), yaw=yaw)


class HoldTask:
    """AUTO.LOITER (and POSCTL with sticks centred): hold ``target`` (NED) at heading ``yaw``."""

    def __init__(self, target, yaw: float):
        self.target = np.asarray(target, dtype=float).copy()
        self.yaw = yaw
        self._sp = AutoSetpoint(_position(self.target, yaw), Limits())

    def update(self, pos, now: float, params) -> AutoSetpoint:
        return self._sp


class TakeoffTask:
    """AUTO.TAKEOFF (navigator ``takeoff.cpp``): climb at MPC_TKO_SPEED to ``z_target`` (NED)
    over where it started; ``done`` once within NAV_MC_ALT_RAD of it, when PX4's commander
    switches to AUTO.LOITER (holding the takeoff point)."""

    def __init__(self, start, z_target: float, yaw: float):
        self.target = np.array([start[0], start[1], z_target], dtype=float)
        self.yaw = yaw
        self.done = False

    def update(self, pos, now: float, params) -> AutoSetpoint:
        if abs(float(pos[2]) - self.target[2]) <= params.NAV_MC_ALT_RAD:
            self.done = True
        limits = Limits(vel_up=params.MPC_TKO_SPEED)
        return AutoSetpoint(_position(self.target, self.yaw), limits, takeoff=True)


class GotoTask:
    """Fly to ``target`` (NED) at up to MPC_XY_CRUISE (a reposition, RTL's legs); ``done`` when
    within ``radius`` horizontally and NAV_MC_ALT_RAD vertically."""

    def __init__(self, target, yaw: float, radius: float):
        self.target = np.asarray(target, dtype=float).copy()
        self.yaw = yaw
        self.radius = radius
        self.done = False

    def update(self, pos, now: float, params) -> AutoSetpoint:
        d_xy = math.hypot(float(pos[0]) - self.target[0], float(pos[1]) - self.target[1])
        if d_xy <= self.radius and abs(float(pos[2]) - self.target[2]) <= params.NAV_MC_ALT_RAD:
            self.done = True
        return AutoSetpoint(_position(self.target, self.yaw), Limits(vel_xy=params.MPC_XY_CRUISE))


class LandTask:
    """AUTO.LAND: hold ``xy`` (NED) and sink at MPC_LAND_SPEED until the land detector says
    landed (PX4 ``land.cpp`` with FlightTaskAuto's land: below MPC_LAND_ALT2 the land speed)."""

    def __init__(self, xy, yaw: float):
        self.xy = (float(xy[0]), float(xy[1]))
        self.yaw = yaw

    def update(self, pos, now: float, params) -> AutoSetpoint:
        sp = TrajectorySetpoint(
            position=np.array([self.xy[0], self.xy[1], NAN]),
            velocity=np.array([NAN, NAN, params.land_speed]),
            yaw=self.yaw,
        )
        return AutoSetpoint(sp, Limits(), landing=True)


def return_altitude(dest_alt: float, cur_alt: float, dist: float, params) -> float:
    """PX4 ``rtl.cpp`` computeReturnAltitude with the cone (multicopters): altitudes up, m.

    Within NAV_ACC_RAD of the destination dest + 2 d; within RTL_MIN_DIST
    min(dest + d / tan(RTL_CONE_ANG), dest + RTL_RETURN_ALT), at least dest + 2 NAV_ACC_RAD;
    beyond, dest + RTL_RETURN_ALT; then clamped to [current, dest + RTL_RETURN_ALT] from below
    by the current altitude (the return never descends to reach its altitude)."""
    top = dest_alt + params.RTL_RETURN_ALT
    if dist <= params.NAV_ACC_RAD:
        alt = dest_alt + 2.0 * dist
    elif dist <= params.RTL_MIN_DIST and 0.0 < params.RTL_CONE_ANG < 90.0:
        cone = dest_alt + dist / math.tan(math.radians(params.RTL_CONE_ANG))
        alt = max(min(cone, top), dest_alt + 2.0 * params.NAV_ACC_RAD)
    else:
        alt = top
    return max(min(alt, top), cur_alt)


class RtlPhase(IntEnum):
    """PX4 ``rtl_direct.h`` phases (the v1.14 names)."""

    CLIMBING = 1
    MOVE_TO_LOITER = 2
    LOITER_DOWN = 3
    LOITER_HOLD = 4
    LAND = 5
    IDLE = 6


class RtlTask:
    """AUTO.RTL, direct to home (RTL_TYPE 0): climb to the return altitude over where it
    started, fly over ``home`` (NED), descend to RTL_DESCEND_ALT above home (if higher), wait
    RTL_LAND_DELAY (-1: hover there), land. Landed when activated: IDLE (hold), as PX4."""

    def __init__(self, pos, home, yaw: float, params, landed: bool):
        self.home = np.asarray(home, dtype=float).copy()
        self.yaw = yaw
        pos = np.asarray(pos, dtype=float)
        dist = math.hypot(pos[0] - self.home[0], pos[1] - self.home[1])
        home_alt, cur_alt = -self.home[2], -float(pos[2])
        self.return_alt = return_altitude(home_alt, cur_alt, dist, params)
        self.phase = RtlPhase.IDLE if landed else RtlPhase.CLIMBING
        self._task = HoldTask(pos, yaw)
        self._hold_since: float | None = None
        if not landed:
            self._task = GotoTask([pos[0], pos[1], -self.return_alt], yaw, 1e9)

    def _next(self, pos, now: float, params) -> None:
        h = self.home
        if self.phase == RtlPhase.CLIMBING:
            self.phase = RtlPhase.MOVE_TO_LOITER
            self._task = GotoTask([h[0], h[1], -self.return_alt], self.yaw, params.NAV_ACC_RAD)
        elif self.phase == RtlPhase.MOVE_TO_LOITER:
            self.phase = RtlPhase.LOITER_DOWN
            descend = min(self.return_alt, -h[2] + params.RTL_DESCEND_ALT)
            self._task = GotoTask([h[0], h[1], -descend], self.yaw, params.NAV_ACC_RAD)
        elif self.phase == RtlPhase.LOITER_DOWN:
            self.phase = RtlPhase.LOITER_HOLD
            self._hold_since = now
            self._task = HoldTask(self._task.target, self.yaw)
        elif self.phase == RtlPhase.LOITER_HOLD:
            self.phase = RtlPhase.LAND
            self._task = LandTask(h, self.yaw)

    def update(self, pos, now: float, params) -> AutoSetpoint:
        if self.phase in (RtlPhase.CLIMBING, RtlPhase.MOVE_TO_LOITER, RtlPhase.LOITER_DOWN):
            self._task.update(pos, now, params)
            if self._task.done:
                self._next(pos, now, params)
        elif self.phase == RtlPhase.LOITER_HOLD:
            delay = params.RTL_LAND_DELAY
            if delay >= 0.0 and now - self._hold_since >= delay:
                self._next(pos, now, params)
        return self._task.update(pos, now, params)


class TakeoffState(IntEnum):
    """PX4 ``TakeoffState`` (mc_pos_control/Takeoff/Takeoff.hpp)."""

    DISARMED = 0
    SPOOLUP = 1
    READY_FOR_TAKEOFF = 2
    RAMPUP = 3
    FLIGHT = 4


#: PX4's COM_SPOOLUP_TIME default [s]: the motors spin up before a takeoff may start.
SPOOLUP_TIME = 1.0


class TakeoffHandling:
    """PX4 ``TakeoffHandling::updateTakeoffState``: while landed the position controller gives
    no thrust (and keeps its integrator reset) until a setpoint wants to take off (a position
    0.2 m above or a climb faster than 0.3 m/s, FlightTask ``_checkTakeoff``); then the
    allowed climb rate ramps from 0 to the asked one over MPC_TKO_RAMP_T. In the air (not
    landed) it is in FLIGHT at once; landing again returns it to READY_FOR_TAKEOFF."""

    def __init__(self):
        self.state = TakeoffState.DISARMED
        self._t = 0.0
        self.ramp_vz = 0.0

    @staticmethod
    def wants_takeoff(sp: TrajectorySetpoint, pos_z: float) -> bool:
        p, v, a = sp.position[2], sp.velocity[2], sp.acceleration[2]
        return (
            (math.isfinite(p) and p < pos_z - 0.2)
            or (math.isfinite(v) and v < -0.3)
            or (math.isfinite(a) and a < -0.3 and not math.isfinite(v))
        )

    def update(self, armed: bool, landed: bool, want: bool, now: float, params) -> TakeoffState:
        s = self.state
        if not armed:
            s = TakeoffState.DISARMED
        elif s == TakeoffState.DISARMED:
            s = TakeoffState.SPOOLUP
            self._t = now
        if s == TakeoffState.SPOOLUP and now - self._t >= SPOOLUP_TIME:
            s = TakeoffState.READY_FOR_TAKEOFF
        if s in (TakeoffState.SPOOLUP, TakeoffState.READY_FOR_TAKEOFF) and not landed:
            s = TakeoffState.FLIGHT  # armed in the air: no takeoff to do
        elif s == TakeoffState.READY_FOR_TAKEOFF and want:
            s = TakeoffState.RAMPUP
            self._t = now
        if s == TakeoffState.RAMPUP:
            frac = (now - self._t) / max(params.MPC_TKO_RAMP_T, 1e-3)
            self.ramp_vz = min(1.0, frac) * params.MPC_TKO_SPEED
            if frac >= 1.0:
                s = TakeoffState.FLIGHT
        if s == TakeoffState.FLIGHT and landed:
            s = TakeoffState.READY_FOR_TAKEOFF
        self.state = s
        return s
