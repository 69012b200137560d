"""The commander: arming state and flight modes, like PX4's commander module.

Pure logic on sim time (so lockstep runs behave exactly as real-time ones): no sockets, no physics.
The protocol edge (:mod:`tetherkite.autopilot.vehicle`) turns requests into COMMAND_ACK results and
the returned event strings into STATUSTEXT.

PX4 rules copied here (PX4's code, not its user guide):

- OFFBOARD is available as soon as the last offboard setpoint is younger than ``COM_OF_LOSS_T``,
  says what it controls (PX4's ``offboard_control_mode`` flags) and the estimate that needs is
  valid (``commander/HealthAndArmingChecks/checks/offboardCheck.cpp``): one setpoint before
  DO_SET_MODE is enough, there is no rate or duration rule;
- in OFFBOARD, no setpoint for ``COM_OF_LOSS_T`` seconds triggers the failsafe action;
- the vehicle boots in AUTO.LOITER (``UserModeIntention.hpp``: the intended nav state starts as
  NAVIGATION_STATE_AUTO_LOITER);
- HEARTBEAT.custom_mode carries the main mode in bits 16-23 and the sub mode in bits 24-31
  (tetherkite.common.px4_modes, shared with the ground client).
"""

from __future__ import annotations

from collections.abc import Callable
from enum import IntEnum, IntFlag

from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot.params import AutopilotParams
from tetherkite.common.px4_modes import (
    LAND,
    LOITER,
    OFFBOARD,
    STABILIZED,
    AutoSubMode,
    MainMode,
    Mode,
)

TAKEOFF = Mode(MainMode.AUTO, AutoSubMode.TAKEOFF)
RTL = Mode(MainMode.AUTO, AutoSubMode.RTL)
POSCTL = Mode(MainMode.POSCTL)

DRONE_MODES = (STABILIZED, OFFBOARD, LAND, LOITER, TAKEOFF, RTL, POSCTL)
ROVER_MODES = (STABILIZED, OFFBOARD, LOITER)


class Result(IntEnum):
    """MAV_RESULT values used in COMMAND_ACK."""

    ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED
    TEMPORARILY_REJECTED = mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
    DENIED = mavlink2.MAV_RESULT_DENIED
    UNSUPPORTED = mavlink2.MAV_RESULT_UNSUPPORTED
    FAILED = mavlink2.MAV_RESULT_FAILED


class OffboardFlags(IntFlag):
    """PX4's ``offboard_control_mode`` flags: what the last offboard setpoint controls."""

    POSITION = 1
    VELOCITY = 2
    ACCELERATION = 4
    ATTITUDE = 8
    BODY_RATE = 16


class OffboardSignal:
    """The last offboard setpoint: when it came and what it controls (PX4 publishes
    ``offboard_control_mode`` for every valid setpoint, in any mode: ``mavlink_receiver.cpp``)."""

    def __init__(self):
        self.last: float | None = None
        self.flags = OffboardFlags(0)

    def add(self, now: float, flags: OffboardFlags) -> None:
        self.last = now
        self.flags = flags

    def age(self, now: float) -> float:
        return float("inf") if self.last is None else now - self.last


def _always_valid(flags: OffboardFlags) -> tuple[bool, str]:
    return True, ""


class Commander:
    """Arming and mode state machine of one vehicle (``kind`` "drone" or "rover").

    ``estimate_ok(flags)`` -> (valid, reason) is the vehicle's answer to "is the estimate these
    offboard flags need valid" (local position for POSITION, local velocity for VELOCITY,
    attitude for ACCELERATION), as offboardCheck.cpp asks the estimator.
    """

    def __init__(
        self,
        params: AutopilotParams,
        kind: str = "drone",
        estimate_ok: Callable[[OffboardFlags], tuple[bool, str]] = _always_valid,
    ):
        if kind not in ("drone", "rover"):
            raise ValueError(f"kind: expected 'drone' or 'rover', got {kind!r}")
        self.kind = kind
        self.params = params
        self.armed = False
        self.mode = LOITER
        self.failsafe = False
        self.offboard = OffboardSignal()
        self.estimate_ok = estimate_ok
        self.modes = DRONE_MODES if kind == "drone" else ROVER_MODES

    def set_params(self, params: AutopilotParams) -> None:
        self.params = params

    def on_setpoint(
        self,
        now: float,
        flags: OffboardFlags = OffboardFlags.POSITION | OffboardFlags.VELOCITY,
    ) -> None:
        """A valid offboard setpoint arrived at ``now`` controlling ``flags``."""
        self.offboard.add(now, flags)

    def offboard_available(self, now: float) -> tuple[bool, str]:
        """offboardCheck.cpp: a setpoint younger than COM_OF_LOSS_T whose estimate is valid."""
        sig = self.offboard
        if sig.last is None or not sig.flags:
            return False, "no offboard setpoint"
        if sig.age(now) > self.params.COM_OF_LOSS_T:
            return False, f"no offboard setpoint for {self.params.COM_OF_LOSS_T:g} s"
        return self.estimate_ok(sig.flags)

    def request_arm(
        self, now: float, arm: bool, force: bool = False, preflight: tuple[bool, str] = (True, "")
    ) -> tuple[Result, str]:
        """COMPONENT_ARM_DISARM. ``preflight`` = (checks passed, reason) from the vehicle."""
        if arm:
            if self.armed:
                return Result.ACCEPTED, ""
            ok, why = preflight
            if not ok and not force:
                return Result.DENIED, f"Arming denied: {why}"
            if self.mode == OFFBOARD and not force:
                ok, why = self.offboard_available(now)
                if not ok:
                    return Result.DENIED, f"Arming denied: {why}"
            self.armed = True
            self.failsafe = False
            return Result.ACCEPTED, "Armed"
        if not self.armed:
            return Result.ACCEPTED, ""
        self.armed = False
        return Result.ACCEPTED, "Disarmed"

    def request_mode(self, now: float, mode: Mode) -> tuple[Result, str]:
        """DO_SET_MODE / SET_MODE to a (main, sub) mode."""
        if mode not in self.modes:
            if self.kind == "rover" and mode == LAND:
                return Result.UNSUPPORTED, "Rover cannot land"
            return Result.UNSUPPORTED, f"Mode {mode.main}/{mode.sub} not supported"
        if mode == OFFBOARD:
            ok, why = self.offboard_available(now)
            if not ok:
                return Result.TEMPORARILY_REJECTED, f"Offboard rejected: {why}"
        changed = mode != self.mode
        self.mode = self.modes[self.modes.index(mode)]  # this module's constant, not the copy
        self.failsafe = False
        return Result.ACCEPTED, f"Mode {mode.name}" if changed else ""

    def disarm(self, why: str) -> str:
        self.armed = False
        return f"Disarmed: {why}"

    def update(self, now: float) -> list[str]:
        """Time-driven transitions; returns event texts (for STATUSTEXT)."""
        events: list[str] = []
        if self.mode == OFFBOARD and self.offboard.age(now) > self.params.COM_OF_LOSS_T:
            self.failsafe = True
            action = self.params.failsafe if self.kind == "drone" else "hold"
            if action == "descend":
                self.mode = LAND
                events.append("Failsafe: offboard lost, level and descend")
            elif action == "hold":
                self.mode = LOITER
                events.append("Failsafe: offboard lost, hold")
            else:
                self.mode = LOITER
                if self.armed:
                    events.append(self.disarm("failsafe, offboard lost"))
        return events

    @property
    def base_mode(self) -> int:
        """MAV_MODE_FLAG bits: CUSTOM_MODE_ENABLED, STABILIZE, GUIDED/AUTO, SAFETY_ARMED."""
        # every mode here holds attitude
        flags = (
            mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink2.MAV_MODE_FLAG_STABILIZE_ENABLED
        )
        if self.mode == OFFBOARD or self.mode.main == MainMode.AUTO:
            flags |= mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED | mavlink2.MAV_MODE_FLAG_AUTO_ENABLED
        if self.armed:
            flags |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        return flags
