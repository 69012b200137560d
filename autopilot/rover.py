"""The rover's control side: offboard position/velocity following and a differential drive.

Plain code on sim time, no protocol: in OFFBOARD it follows the last checked position target
(position and/or velocity in the plane, LOCAL_NED) with :mod:`tetherkite.autopilot.rover_control` or
the paper's Eq. 20 (``rover_law``), and brakes in any other mode or when disarmed. Its MAVLink edge,
:mod:`tetherkite.autopilot.mavlink_rover`, hands it the setpoints and streams its state and the load
cell.

With a winch (the world's ``winch`` parameters) it also drives the drum:
:class:`tetherkite.autopilot.winch_control.WinchControl` plays the length schedule or the last
MAV_CMD_DO_WINCH, whatever the drive's mode (the winch is its own actuator), and
:meth:`RoverControl.actuate_winch` hands the line rate to the world once per physics step. A parted
tether (``WorldState.winch.broken``) is told once, as a CRITICAL notice naming the end and the time,
and the drum stops.
"""

from __future__ import annotations

from dataclasses import dataclass

from tetherkite.autopilot.control import Notice, Severity, VehicleControl
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.autopilot.rover_control import tracker_velocity_xy, unicycle_command, wheel_speeds
from tetherkite.autopilot.setpoints import PositionSetpoint
from tetherkite.autopilot.winch_control import Schedule, WinchControl, WinchLimits
from tetherkite.common import frames
from tetherkite.common.px4_modes import OFFBOARD
from tetherkite.common.rover_law import reference_velocity_xy


@dataclass(frozen=True)
class RoverPhysics:
    """Drive geometry: wheel radius [m], track (wheel separation) [m], wheel limit [rad/s]."""

    wheel_radius: float
    track: float
    max_wheel_speed: float


#: WinchState.break_end's codes (0: not broken)
BREAK_ENDS = {1: "rover", 2: "drone"}


class RoverControl(VehicleControl):
    """The rover's commander and drive.

    Typed state it exposes (beside :class:`~tetherkite.autopilot.control.VehicleControl`'s):
    ``state`` (the last WorldState observed, with the load-cell sample of its step), ``setpoint``
    (the last valid PositionSetpoint) and ``applied_setpoint_ms``, ``v_ref`` (the reference velocity
    in W, m/s) and ``wheels`` (left, right, rad/s); ``winch`` (a
    :class:`~tetherkite.autopilot.winch_control.WinchControl`, None without a winch) and
    ``tether_break`` ((sim time, "rover" | "drone") once the tether has parted, else None).
    """

    kind = "rover"

    def __init__(self, physics: RoverPhysics, params: AutopilotParams, winch=None):
        super().__init__(params)
        self.physics = physics
        self.winch: WinchControl | None = None
        if winch is not None:
            self.winch = WinchControl(WinchLimits.of(winch), Schedule.of(winch.schedule))
        self.tether_break: tuple[float, str] | None = None
        self._relaxed_sent = False
        self.setpoint: PositionSetpoint | None = None
        self.state = None
        self.wheels = (0.0, 0.0)
        self.braking = True  # brake() as the last control() found it (the wheels held)
        self.v_ref: tuple[float, float] = (0.0, 0.0)
        self.applied_setpoint_ms: int | None = None

    def observe(self, state) -> None:
        """Latest WorldState (called after every physics step)."""
        if self.state is None:
            self.home_ned = frames.enu_to_ned(state.rover.pos)
        self.state = state
        w = state.winch
        if w is not None and w.broken and self.tether_break is None:
            self._on_tether_break(float(w.break_t), BREAK_ENDS.get(int(w.break_end), "rover"))

    def _on_tether_break(self, t: float, end: str) -> None:
        self.tether_break = (t, end)
        self.notices.append(
            Notice(f"Tether parted at the {end} end at t={t:.2f} s", Severity.CRITICAL)
        )
        if self.winch is not None:
            self.winch.hold()  # nothing left to pay out or reel in

    def actuate_winch(self, world, dt: float) -> None:
        """The drum's line rate for the next physics step of ``dt`` s, handed to ``world``'s
        winch (``set_winch_rate`` [m/s, + pays out], ``set_winch_relaxed`` when it changes);
        nothing without a winch."""
        w = self.winch
        s = self.state
        if w is None or s is None or s.winch is None:
            return
        rate = w.update(float(s.t), float(s.winch.length), dt)
        if w.relaxed != self._relaxed_sent:
            self._relaxed_sent = w.relaxed
            world.set_winch_relaxed(w.relaxed)
        if not w.relaxed:
            world.set_winch_rate(rate)

    def set_setpoint(self, sp: PositionSetpoint, now: float) -> None:
        """A checked offboard position target, received at sim time ``now``."""
        self.setpoint = sp
        self.commander.on_setpoint(now)

    def update(self, now: float) -> None:
        """Commander timers (offboard loss); call once per physics step."""
        for text in self.commander.update(now):
            self.notices.append(Notice(text, Severity.CRITICAL))

    def brake(self) -> bool:
        """True when the wheels should be held (disarmed or not driving)."""
        c = self.commander
        if not c.armed:
            return True
        return c.mode != OFFBOARD

    def control(self, dt: float) -> tuple[float, float]:
        """Wheel speeds (left, right) [rad/s] (runs at the physics rate)."""
        s = self.state
        braking = self.braking = self.brake()
        if s is None or braking or self.setpoint is None:
            self.wheels = (0.0, 0.0)
            self.v_ref = (0.0, 0.0)
            return self.wheels
        sp = self.setpoint
        # NED -> W (ENU) in the plane: (n, e) -> (e, n)
        goal = None if sp.position is None else (sp.position[1], sp.position[0])
        vel = None if sp.velocity is None else (sp.velocity[1], sp.velocity[0])
        p = self.params
        px, py, _ = s.rover.pos
        if p.rover_law == "paper":
            v_ref = reference_velocity_xy(px, py, goal, vel, p.k_g_p, p.k_g_d)
        else:
            v_ref = tracker_velocity_xy(
                px, py, goal, vel, p.rover_speed_gain, p.rover_max_speed, p.rover_accept_radius
            )
        self.v_ref = v_ref
        yaw = frames.paper_euler_from_rows(frames.quat_xyzw_rows(s.rover.quat))[2]
        v, w = unicycle_command(v_ref, yaw, p.rover_heading_gain)
        ph = self.physics
        self.wheels = wheel_speeds(v, w, ph.wheel_radius, ph.track, ph.max_wheel_speed)
        self.applied_setpoint_ms = sp.time_boot_ms
        return self.wheels
