"""The control side both vehicles share: parameters, the commander, arm and mode requests, notices.

A vehicle's control side (:mod:`tetherkite.autopilot.drone`, :mod:`tetherkite.autopilot.rover`) is
plain code on sim time: WorldState in, actuator commands out, no protocol. It exposes what it is
doing as typed attributes (the commander's arming and mode, the setpoint in force, the targets, the
actuator commands), and the MAVLink edge (:mod:`tetherkite.autopilot.vehicle` and the vehicles' own
edges, :mod:`tetherkite.autopilot.mavlink_drone`, :mod:`tetherkite.autopilot.mavlink_rover`) reads
them, as PX4's mavlink module reads uORB topics beside, not inside, commander and mc_att_control.

Requests come in typed (arm, disarm, a mode) and are answered with a :class:`Result` and a text;
the edge turns those into COMMAND_ACK and STATUSTEXT. What the vehicle decides on its own (a
failsafe, a landing detected) it appends to :attr:`VehicleControl.notices`, like PX4's
mavlink_log, and the edge sends those as STATUSTEXT after the physics step.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from tetherkite.autopilot.commander import Commander, Result
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.common import frames
from tetherkite.common.px4_modes import Mode


class Severity(IntEnum):
    """How urgent a notice is: syslog's levels (RFC 5424), which MAV_SEVERITY copies."""

    CRITICAL = 2
    WARNING = 4
    INFO = 6


class Notice(NamedTuple):
    """Something the vehicle tells whoever listens, unasked."""

    text: str
    severity: Severity


class VehicleControl:
    """Parameters, commander and the notice queue of one vehicle (``kind`` "drone" or "rover").

    Typed state for the edge: ``params`` (AutopilotParams in force), ``commander`` (armed, mode,
    failsafe), ``home_ned`` (LOCAL_NED, m: the start position, then where the vehicle was when
    it last armed, as PX4's Commander::arm sets home, HomePosition::setHomePosition) and
    ``home_yaw`` (NED heading there, rad; NaN until an arming captured it), ``notices`` (drained
    by the edge; the list object itself is kept for the vehicle's life, so the edge may hold it).
    """

    kind = "vehicle"

    def __init__(self, params: AutopilotParams):
        self.params = params
        self.commander = Commander(params, self.kind)
        self.home_ned = np.zeros(3)
        self.home_yaw = math.nan
        self.notices: list[Notice] = []

    def set_params(self, params: AutopilotParams) -> None:
        """New parameters (validated as a whole): for the vehicle and its commander."""
        self.params = params
        self.commander.set_params(params)

    def preflight(self) -> tuple[bool, str]:
        """(checks passed, reason) for arming."""
        return True, ""

    def request_arm(self, now: float, arm: bool, force: bool = False) -> tuple[Result, str]:
        """Arm (``arm``) or disarm; ``force`` skips the preflight and stream checks."""
        was = self.commander.armed
        result, text = self.commander.request_arm(now, arm, force=force, preflight=self.preflight())
        if self.commander.armed != was:
            if self.commander.armed:
                self._set_home()
            self._on_arm_change(self.commander.armed)
        return result, text

    def _set_home(self) -> None:
        """Home = the vehicle's position and heading now (its last state, ``state``)."""
        s = getattr(self, "state", None)
        if s is not None:
            body = getattr(s, self.kind)  # the state's rover or drone (BodyState)
            self.home_ned = frames.enu_to_ned(body.pos)
            rows = frames.quat_xyzw_rows(body.quat)
            self.home_yaw = frames.zyx_euler_from_rows(frames.rows_enu_flu_to_ned_frd(rows))[2]

    def request_mode(self, now: float, mode: Mode) -> tuple[Result, str]:
        """Switch to a (main, sub) PX4 mode, as the commander allows."""
        old = self.commander.mode
        result, text = self.commander.request_mode(now, mode)
        if result == Result.ACCEPTED and old != self.commander.mode:
            self._on_mode_change(old, self.commander.mode)
        return result, text

    def _on_mode_change(self, old: Mode, new: Mode) -> None:
        pass

    def _on_arm_change(self, armed: bool) -> None:
        pass
