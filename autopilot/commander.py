"""The commander: arming state and flight modes, like PX4's commander module.

Pure logic on sim time (so lockstep runs behave exactly as real-time ones): no sockets, no
physics. The protocol edge (:mod:`autopilot.vehicle`) turns requests into COMMAND_ACK results
and the returned event strings into STATUSTEXT.

PX4 rules copied here:
- OFFBOARD is accepted only once a setpoint stream has run faster than ``offboard_min_rate_hz``
  (2 Hz) for longer than ``offboard_min_time`` (1 s);
- in OFFBOARD, no setpoint for ``COM_OF_LOSS_T`` seconds triggers the failsafe action;
- HEARTBEAT.custom_mode carries the main mode in bits 16-23 and the sub mode in bits 24-31
  (tetherkite.common.px4_modes, shared with the ground client).
"""

from __future__ import annotations

from collections import deque
from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot.params import AutopilotParams
from tetherkite.common.px4_modes import LAND, LOITER, OFFBOARD, STABILIZED, Mode

SUPPORTED_MODES = (STABILIZED, OFFBOARD, LAND, LOITER)


class Result(IntEnum):
    """MAV_RESULT values used in COMMAND_ACK."""

    ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED
    TEMPORARILY_REJECTED = mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
    DENIED = mavlink2.MAV_RESULT_DENIED
    UNSUPPORTED = mavlink2.MAV_RESULT_UNSUPPORTED
    FAILED = mavlink2.MAV_RESULT_FAILED


class SetpointStream:
    """Arrival times of offboard setpoints, to judge the ">2 Hz for >1 s" rule."""

    def __init__(self, min_rate_hz: float, min_time: float):
        self.min_gap = 1.0 / min_rate_hz
        self.min_time = min_time
        self.start: float | None = None
        self.last: float | None = None
        self._recent: deque[float] = deque(maxlen=64)

    def add(self, now: float) -> None:
        if self.last is None or now - self.last > self.min_gap:
            # a gap longer than 1/rate breaks the stream: the 1 s starts again
            self.start = now
        self.last = now
        self._recent.append(now)

    def healthy(self, now: float) -> bool:
        """True when the stream has run continuously above the rate for the minimum time."""
        if self.start is None or self.last is None:
            return False
        return now - self.last <= self.min_gap and self.last - self.start > self.min_time

    def age(self, now: float) -> float:
        return float("inf") if self.last is None else now - self.last


class Commander:
    """Arming and mode state machine of one vehicle (``kind`` "drone" or "rover")."""

    def __init__(self, params: AutopilotParams, kind: str = "drone"):
        if kind not in ("drone", "rover"):
            raise ValueError(f"kind: expected 'drone' or 'rover', got {kind!r}")
        self.kind = kind
        self.params = params
        self.armed = False
        self.mode = STABILIZED if kind == "drone" else LOITER
        self.failsafe = False
        self.stream = SetpointStream(params.offboard_min_rate_hz, params.offboard_min_time)

    def set_params(self, params: AutopilotParams) -> None:
        self.params = params
        self.stream.min_gap = 1.0 / params.offboard_min_rate_hz
        self.stream.min_time = params.offboard_min_time

    def on_setpoint(self, now: float) -> None:
        self.stream.add(now)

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
            if self.mode == OFFBOARD and not self.stream.healthy(now) and not force:
                return Result.DENIED, "Arming denied: no offboard setpoint stream"
            self.armed = True
            self.failsafe = False
            return Result.ACCEPTED, "Armed"
        if not self.armed:
            return Result.ACCEPTED, ""
        self.armed = False
        return Result.ACCEPTED, "Disarmed"

    def request_mode(self, now: float, mode: Mode) -> tuple[Result, str]:
        """DO_SET_MODE / SET_MODE to a (main, sub) mode."""
        if mode not in SUPPORTED_MODES:
            return Result.UNSUPPORTED, f"Mode {mode.main}/{mode.sub} not supported"
        if mode == OFFBOARD and not self.stream.healthy(now):
            return (
                Result.TEMPORARILY_REJECTED,
                "Offboard rejected: no setpoint stream above "
                f"{self.params.offboard_min_rate_hz:g} Hz for {self.params.offboard_min_time:g} s",
            )
        if self.kind == "rover" and mode == LAND:
            return Result.UNSUPPORTED, "Rover cannot land"
        changed = mode != self.mode
        self.mode = mode
        self.failsafe = False
        return Result.ACCEPTED, f"Mode {mode.name}" if changed else ""

    def disarm(self, why: str) -> str:
        self.armed = False
        return f"Disarmed: {why}"

    def update(self, now: float) -> list[str]:
        """Time-driven transitions; returns event texts (for STATUSTEXT)."""
        events: list[str] = []
        if self.mode == OFFBOARD and self.stream.age(now) > self.params.COM_OF_LOSS_T:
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
        if self.mode in (OFFBOARD, LAND, LOITER):
            flags |= mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED | mavlink2.MAV_MODE_FLAG_AUTO_ENABLED
        if self.armed:
            flags |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        return flags
