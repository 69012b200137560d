"""The MAVLink edge both vehicles share: links, incoming messages, commands, parameters, streams.

A vehicle's edge (:mod:`autopilot.mavlink_drone`, :mod:`autopilot.mavlink_rover`) subclasses
:class:`MavlinkVehicle` around that vehicle's control side (:mod:`autopilot.control`): it builds
telemetry from the control's typed state and turns what arrives into checked setpoints and
typed requests for it, as PX4's mavlink module sits beside commander and the controllers.

- Telemetry: message ``NAME`` is built by the method ``_msg_NAME`` (None while there is nothing
  to say), only when it is due or asked for. ``stream_defaults_hz`` lists the streams and their
  default rates; SET_MESSAGE_INTERVAL changes them, REQUEST_MESSAGE asks for any message with a
  builder. A new message is one builder (and a row there if it streams).
- Incoming: :attr:`MavlinkVehicle.handlers` maps a message type to its handler. COMMAND_LONG and
  COMMAND_INT become a :class:`Command`, dispatched by id through
  :attr:`MavlinkVehicle.commands`; a command handler returns the MAV_RESULT for COMMAND_ACK (the
  one PX4 would give) and the message to send after the ack, if any. A new command is one
  handler and one row.
- What the control side says unasked (its notices: a failsafe, a landing) leaves as STATUSTEXT
  when the physics step's telemetry is published, before that telemetry.
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot.commander import Result
from tetherkite.autopilot.control import VehicleControl
from tetherkite.autopilot.link import UdpLink
from tetherkite.autopilot.paramtable import ParamTable
from tetherkite.autopilot.setpoints import InvalidSetpoint
from tetherkite.autopilot.streams import StreamScheduler
from tetherkite.common.px4_modes import LAND, Mode

ARM_FORCE_MAGIC = 21196
CAPABILITIES = (
    mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
# Handled before the target check, whoever they are addressed to
UNADDRESSED = frozenset({"HEARTBEAT", "RADIO_STATUS", "TIMESYNC"})


class Command(NamedTuple):
    """A COMMAND_LONG or COMMAND_INT as its handler reads it.

    ``params`` are param1..param7 as sent (COMMAND_INT's x, y, z as 5..7), ``source`` the
    sender's (system, component), which the COMMAND_ACK targets."""

    id: int
    params: tuple[float, ...]
    source: tuple[int, int]

    def param(self, n: int, default: float = 0.0) -> float:
        """param ``n`` (1..7), with NaN (unused, as SDKs send it) read as ``default``."""
        v = self.params[n - 1]
        return default if math.isnan(v) else v


# What a command handler returns: the COMMAND_ACK's result and the message to send after it
Answer = tuple[Result, "mavlink2.MAVLink_message | None"]


def parse_command(msg) -> Command:
    """The :class:`Command` a COMMAND_LONG or COMMAND_INT carries."""
    if msg.get_type() == "COMMAND_INT":
        rest = (msg.x, msg.y, msg.z)
    else:
        rest = (msg.param5, msg.param6, msg.param7)
    params = tuple(float(v) for v in (msg.param1, msg.param2, msg.param3, msg.param4, *rest))
    return Command(int(msg.command), params, (msg.get_srcSystem(), msg.get_srcComponent()))


def message_name(msg_id: int) -> str | None:
    """The MAVLink message name of a message id (None if common.xml has no such id)."""
    cls = mavlink2.mavlink_map.get(msg_id)
    return None if cls is None else cls.msgname


class MavlinkVehicle:
    """One MAVLink system: ``sysid``, component 1, one UdpLink per destination port, around
    ``control``."""

    mav_type = mavlink2.MAV_TYPE_GENERIC
    stream_defaults_hz: dict[str, float] = {}

    def __init__(
        self,
        control: VehicleControl,
        sysid: int,
        ports: tuple[int, ...],
        bind: str = "127.0.0.1",
        signing_key: bytes | None = None,
        unix_time_base: float | None = None,
        lockstep_markers: bool = False,
    ):
        self.control = control
        self.sysid = sysid
        # A destination port of 0 is no link at all: a batch run with no ground station saves
        # half of its sends (each datagram to a closed port also costs an ICMP round).
        self.links = [
            UdpLink(p, sysid, 1, bind=bind, signing_key=signing_key, link_id=i)
            for i, p in enumerate(ports)
            if p
        ]
        self.streams = StreamScheduler(self.stream_defaults_hz)
        self.table = ParamTable(self._param_entries(), lambda: control.params, control.set_params)
        self.builders = {n[5:]: getattr(self, n) for n in dir(self) if n.startswith("_msg_")}
        unbuilt = sorted(set(self.stream_defaults_hz) - set(self.builders))
        if unbuilt:
            raise TypeError(f"{type(self).__name__}: streams without a _msg_ builder: {unbuilt}")
        self.handlers = {
            "COMMAND_LONG": self._on_command,
            "COMMAND_INT": self._on_command,
            "PARAM_REQUEST_LIST": self._on_param_request_list,
            "PARAM_REQUEST_READ": self._on_param_request_read,
            "PARAM_SET": self._on_param_set,
            "SET_MODE": self._on_set_mode,
        }
        self.commands = {
            mavlink2.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm_disarm,
            mavlink2.MAV_CMD_DO_SET_MODE: self._cmd_do_set_mode,
            mavlink2.MAV_CMD_NAV_LAND: self._cmd_nav_land,
            mavlink2.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
            mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._cmd_request_capabilities,
            mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_set_message_interval,
            mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL: self._cmd_get_message_interval,
        }
        # time_unix_usec: wall clock in real time; a fixed base in lockstep keeps runs identical
        self.unix_time_base = time.time() if unix_time_base is None else unix_time_base
        self.lockstep_markers = lockstep_markers
        self.invalid_setpoints = 0
        self.ignored_messages = 0
        self.last_invalid: str = ""
        self.last_setpoint_ms: int | None = None  # time_boot_ms of the last valid setpoint
        self._invalid_reported_at = -math.inf
        self._notices = control.notices  # the control's queue itself: one lookup per step
        self.now = 0.0

    def _param_entries(self):
        return []

    # -- sending ---------------------------------------------------------------------------
    @property
    def time_boot_ms(self) -> int:
        return int(round(self.now * 1000.0))

    def send(self, msg, link: UdpLink | None = None) -> None:
        for lk in [link] if link is not None else self.links:
            lk.send(msg)

    def begin_batch(self) -> None:
        for lk in self.links:
            lk.begin_batch()

    def flush(self) -> None:
        for lk in self.links:
            lk.flush()

    def statustext(self, text: str, severity: int = mavlink2.MAV_SEVERITY_INFO) -> None:
        if text:
            self.send(mavlink2.MAVLink_statustext_message(severity, text[:50].encode()))

    def _send_notices(self) -> None:
        for text, severity in self._notices:
            self.statustext(text, int(severity))
        self._notices.clear()

    def build(self, name: str):
        """The message ``name`` built from the vehicle's current state (or None)."""
        builder = self.builders.get(name)
        return None if builder is None else builder()

    def publish_due(self, now: float) -> None:
        """Send the control's notices, then every stream due at sim time ``now``."""
        self.now = now
        if self._notices:
            self._send_notices()
        for name in self.streams.due(now):
            if name == "SYSTEM_TIME" and self.lockstep_markers:
                continue  # in lockstep SYSTEM_TIME is the tick marker, sent last, only then
            msg = self.builders[name]()
            if msg is not None:
                self.send(msg)

    def tick_marker(self, now: float) -> None:
        """SYSTEM_TIME carrying the tick time: the lockstep marker (sent last in a tick)."""
        self.now = now
        self.send(self._msg_SYSTEM_TIME())

    def _msg_HEARTBEAT(self):
        c = self.control.commander
        status = mavlink2.MAV_STATE_STANDBY
        if c.armed:
            status = mavlink2.MAV_STATE_CRITICAL if c.failsafe else mavlink2.MAV_STATE_ACTIVE
        return mavlink2.MAVLink_heartbeat_message(
            self.mav_type, mavlink2.MAV_AUTOPILOT_PX4, c.base_mode, c.mode.custom_mode, status, 3
        )

    def _msg_SYSTEM_TIME(self):
        unix_us = int(round((self.unix_time_base + self.now) * 1e6))
        return mavlink2.MAVLink_system_time_message(unix_us, self.time_boot_ms)

    def _msg_AUTOPILOT_VERSION(self):
        # flight_sw_version in PX4's encoding: major.minor.patch.type (0xFF = release)
        version = (1 << 24) | (14 << 16) | (0 << 8) | 0xFF
        return mavlink2.MAVLink_autopilot_version_message(
            CAPABILITIES, version, 0, 0, 0, b"\0" * 8, b"\0" * 8, b"\0" * 8, 0, 0, self.sysid
        )

    def _msg_HOME_POSITION(self):
        # no global frame in the sim: lat/lon/alt 0, local home = the start position (NED)
        h = self.control.home_ned
        return mavlink2.MAVLink_home_position_message(
            0, 0, 0, h[0], h[1], h[2], [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0
        )

    # -- receiving -------------------------------------------------------------------------
    def poll(self, now: float, ready=None) -> int:
        """Read and handle everything waiting on the links (only those whose socket is in
        ``ready``, as ``select`` reported them, when given); returns the messages handled."""
        self.now = now
        n = 0
        for link in self.links:
            if ready is not None and link.sock not in ready:
                continue
            for msg in link.receive():
                n += 1
                try:
                    self.handle(msg, link, now)
                except InvalidSetpoint as err:
                    self._invalid(str(err), now)
                except Exception as err:  # noqa: BLE001 - a message must never stop the vehicle
                    self.ignored_messages += 1
                    self._invalid(f"{msg.get_type()}: {err}", now)
        return n

    def _invalid(self, text: str, now: float) -> None:
        self.invalid_setpoints += 1
        self.last_invalid = text
        # rate-limit the report: a flood must not become a STATUSTEXT flood
        if now - self._invalid_reported_at >= 1.0:
            self._invalid_reported_at = now
            self.statustext(
                f"Rejected {self.invalid_setpoints}: {text}"[:50], mavlink2.MAV_SEVERITY_WARNING
            )

    def handle(self, msg, link: UdpLink, now: float) -> None:
        kind = msg.get_type()
        if kind in UNADDRESSED:
            if kind == "TIMESYNC" and msg.tc1 == 0:
                link.send(mavlink2.MAVLink_timesync_message(int(now * 1e9), msg.ts1))
            return
        if getattr(msg, "target_system", 0) not in (0, self.sysid):
            return
        handler = self.handlers.get(kind)
        if handler is None:
            self.ignored_messages += 1
        else:
            handler(msg, link, now)

    def _set_mode(self, mode: Mode, now: float) -> Result:
        result, text = self.control.request_mode(now, mode)
        self.statustext(
            text,
            mavlink2.MAV_SEVERITY_INFO
            if result == Result.ACCEPTED
            else mavlink2.MAV_SEVERITY_WARNING,
        )
        return result

    def _on_set_mode(self, msg, link: UdpLink, now: float) -> None:
        self._set_mode(Mode.from_custom_mode(int(msg.custom_mode)), now)

    # -- parameter protocol ----------------------------------------------------------------
    def _send_param(self, i: int, link: UdpLink) -> None:
        e = self.table.entries[i]
        link.send(
            mavlink2.MAVLink_param_value_message(
                e.name.encode(),
                self.table.value(i),
                mavlink2.MAV_PARAM_TYPE_REAL32,
                len(self.table),
                i,
            )
        )

    def _on_param_request_list(self, msg, link: UdpLink, now: float) -> None:
        for i in range(len(self.table)):
            self._send_param(i, link)

    def _on_param_request_read(self, msg, link: UdpLink, now: float) -> None:
        name = msg.param_id.rstrip("\0") if isinstance(msg.param_id, str) else ""
        i = int(msg.param_index)
        if i < 0:
            i = self.table.by_name.get(name, -1)
        if 0 <= i < len(self.table):
            self._send_param(i, link)
        else:
            self.statustext(f"Param {name or i} unknown", mavlink2.MAV_SEVERITY_WARNING)

    def _on_param_set(self, msg, link: UdpLink, now: float) -> None:
        name = msg.param_id.rstrip("\0") if isinstance(msg.param_id, str) else ""
        i, err = self.table.set(name, float(msg.param_value))
        if err:
            self.statustext(err, mavlink2.MAV_SEVERITY_WARNING)
        if i >= 0:
            # PX4 answers a set with the value in force, on every link
            for lk in self.links:
                self._send_param(i, lk)

    # -- commands --------------------------------------------------------------------------
    def _on_command(self, msg, link: UdpLink, now: float) -> None:
        cmd = parse_command(msg)
        handler = self.commands.get(cmd.id)
        result, reply = (Result.UNSUPPORTED, None) if handler is None else handler(cmd, now)
        link.send(mavlink2.MAVLink_command_ack_message(cmd.id, int(result), 0, 0, *cmd.source))
        if reply is not None:
            link.send(reply)

    def _cmd_arm_disarm(self, cmd: Command, now: float) -> Answer:
        force = int(round(cmd.param(2))) == ARM_FORCE_MAGIC
        result, text = self.control.request_arm(now, cmd.param(1) > 0.5, force=force)
        self.statustext(
            text,
            mavlink2.MAV_SEVERITY_INFO
            if result == Result.ACCEPTED
            else mavlink2.MAV_SEVERITY_WARNING,
        )
        return result, None

    def _cmd_do_set_mode(self, cmd: Command, now: float) -> Answer:
        if not int(cmd.param(1)) & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self.statustext("Set mode: only custom (PX4) modes", mavlink2.MAV_SEVERITY_WARNING)
            return Result.UNSUPPORTED, None
        return self._set_mode(Mode(int(cmd.param(2)) & 0xFF, int(cmd.param(3)) & 0xFF), now), None

    def _cmd_nav_land(self, cmd: Command, now: float) -> Answer:
        return self._set_mode(LAND, now), None

    def _cmd_request_message(self, cmd: Command, now: float) -> Answer:
        builder = self.builders.get(message_name(int(cmd.param(1))))
        if builder is None:
            return Result.DENIED, None
        return Result.ACCEPTED, builder()

    def _cmd_request_capabilities(self, cmd: Command, now: float) -> Answer:
        return Result.ACCEPTED, self._msg_AUTOPILOT_VERSION()

    def _cmd_set_message_interval(self, cmd: Command, now: float) -> Answer:
        name = message_name(int(cmd.param(1)))
        if name is None or not self.streams.known(name):
            return Result.DENIED, None
        self.streams.set_interval_us(name, cmd.param(2), now)
        return Result.ACCEPTED, None

    def _cmd_get_message_interval(self, cmd: Command, now: float) -> Answer:
        msg_id = int(cmd.param(1))
        name = message_name(msg_id)
        if name is None or not self.streams.known(name):
            return Result.DENIED, None
        interval = mavlink2.MAVLink_message_interval_message(msg_id, self.streams.interval_us(name))
        return Result.ACCEPTED, interval

    def close(self) -> None:
        for link in self.links:
            link.close()
