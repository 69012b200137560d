"""The protocol edge shared by both vehicles: links, commands, parameters, streams, STATUSTEXT.

A vehicle firmware (drone or rover) subclasses :class:`MavlinkVehicle` and supplies telemetry
builders (``_msg_<NAME>``) and its setpoint handler. Commands are answered with the MAV_RESULT
PX4 would give; NaN in unused command params is what SDKs send and is ignored.
"""

from __future__ import annotations

import math
import time

from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot.commander import LAND, Commander, Mode, Result
from tetherkite.autopilot.link import UdpLink
from tetherkite.autopilot.params import AutopilotParams
from tetherkite.autopilot.paramtable import ParamTable
from tetherkite.autopilot.setpoints import InvalidSetpoint
from tetherkite.autopilot.streams import StreamScheduler

MAV_AUTOPILOT_PX4 = mavlink2.MAV_AUTOPILOT_PX4
ARM_FORCE_MAGIC = 21196
SEVERITY_INFO = mavlink2.MAV_SEVERITY_INFO
SEVERITY_WARNING = mavlink2.MAV_SEVERITY_WARNING
SEVERITY_CRITICAL = mavlink2.MAV_SEVERITY_CRITICAL
CAPABILITIES = (
    mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)


def param(value, default: float = 0.0) -> float:
    """A command param, with NaN (unused, as SDKs send it) read as ``default``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return default
    return default if math.isnan(v) else v


class MavlinkVehicle:
    """One MAVLink system: ``sysid``, component 1, one UdpLink per destination port."""

    kind = "vehicle"
    mav_type = mavlink2.MAV_TYPE_GENERIC
    stream_defaults_hz: dict[str, float] = {}

    def __init__(
        self,
        sysid: int,
        ports: tuple[int, ...],
        params: AutopilotParams,
        bind: str = "127.0.0.1",
        signing_key: bytes | None = None,
        unix_time_base: float | None = None,
    ):
        self.sysid = sysid
        self.params = params
        # A destination port of 0 is no link at all: a batch run with no ground station saves
        # half of its sends (each datagram to a closed port also costs an ICMP round).
        self.links = [
            UdpLink(p, sysid, 1, bind=bind, signing_key=signing_key, link_id=i)
            for i, p in enumerate(ports)
            if p
        ]
        self.commander = Commander(params, self.kind)
        self.streams = StreamScheduler(self.stream_defaults_hz)
        self.table = ParamTable(self._param_entries(), lambda: self.params, self._set_params)
        # time_unix_usec: wall clock in real time; a fixed base in lockstep keeps runs identical
        self.unix_time_base = time.time() if unix_time_base is None else unix_time_base
        self.invalid_setpoints = 0
        self.ignored_messages = 0
        self.last_invalid: str = ""
        self.last_setpoint_ms: int | None = None  # time_boot_ms of the last valid setpoint
        self._invalid_reported_at = -math.inf
        self.now = 0.0
        self.lockstep_markers = False

    # -- hooks for subclasses -------------------------------------------------------------
    def _param_entries(self):
        return []

    def _preflight(self) -> tuple[bool, str]:
        return True, ""

    def _on_setpoint_message(self, msg, now: float) -> bool:
        """Handle a setpoint message; return True when it was one."""
        return False

    def _on_mode_change(self, old: Mode, new: Mode) -> None:
        pass

    def _on_arm_change(self, armed: bool) -> None:
        pass

    # -- parameters -----------------------------------------------------------------------
    def _set_params(self, params: AutopilotParams) -> None:
        self.params = params
        self.commander.set_params(params)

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

    def statustext(self, text: str, severity: int = SEVERITY_INFO) -> None:
        if text:
            self.send(mavlink2.MAVLink_statustext_message(severity, text[:50].encode()))

    def build(self, name: str):
        """The message ``name`` built from the vehicle's current state (or None)."""
        builder = getattr(self, f"_msg_{name}", None)
        return None if builder is None else builder()

    def publish_due(self, now: float) -> None:
        """Send every stream due at sim time ``now``."""
        self.now = now
        for name in self.streams.due(now):
            if name == "SYSTEM_TIME" and self.lockstep_markers:
                continue  # in lockstep SYSTEM_TIME is the tick marker, sent last, only then
            msg = self.build(name)
            if msg is not None:
                self.send(msg)

    def tick_marker(self, now: float) -> None:
        """SYSTEM_TIME carrying the tick time: the lockstep marker (sent last in a tick)."""
        self.now = now
        self.send(self._msg_SYSTEM_TIME())

    def _msg_HEARTBEAT(self):
        c = self.commander
        status = mavlink2.MAV_STATE_STANDBY
        if c.armed:
            status = mavlink2.MAV_STATE_CRITICAL if c.failsafe else mavlink2.MAV_STATE_ACTIVE
        return mavlink2.MAVLink_heartbeat_message(
            self.mav_type, MAV_AUTOPILOT_PX4, c.base_mode, c.mode.custom_mode, status, 3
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
            self.statustext(f"Rejected {self.invalid_setpoints}: {text}"[:50], SEVERITY_WARNING)

    def _for_us(self, msg) -> bool:
        ts = getattr(msg, "target_system", 0)
        return ts in (0, self.sysid)

    def handle(self, msg, link: UdpLink, now: float) -> None:
        kind = msg.get_type()
        if kind in ("HEARTBEAT", "RADIO_STATUS", "TIMESYNC"):
            if kind == "TIMESYNC" and msg.tc1 == 0:
                link.send(mavlink2.MAVLink_timesync_message(int(now * 1e9), msg.ts1))
            return
        if not self._for_us(msg):
            return
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(msg, link, now)
        elif kind == "PARAM_REQUEST_LIST":
            for i in range(len(self.table)):
                self._send_param(i, link)
        elif kind == "PARAM_REQUEST_READ":
            self._param_read(msg, link)
        elif kind == "PARAM_SET":
            self._param_set(msg, link)
        elif kind == "SET_MODE":
            custom = int(msg.custom_mode)
            self._set_mode(Mode((custom >> 16) & 0xFF, (custom >> 24) & 0xFF), now)
        elif not self._on_setpoint_message(msg, now):
            self.ignored_messages += 1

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

    def _param_read(self, msg, link: UdpLink) -> None:
        name = msg.param_id.rstrip("\0") if isinstance(msg.param_id, str) else ""
        i = int(msg.param_index)
        if i < 0:
            i = self.table.by_name.get(name, -1)
        if 0 <= i < len(self.table):
            self._send_param(i, link)
        else:
            self.statustext(f"Param {name or i} unknown", SEVERITY_WARNING)

    def _param_set(self, msg, link: UdpLink) -> None:
        name = msg.param_id.rstrip("\0") if isinstance(msg.param_id, str) else ""
        i, err = self.table.set(name, float(msg.param_value))
        if err:
            self.statustext(err, SEVERITY_WARNING)
        if i >= 0:
            # PX4 answers a set with the value in force, on every link
            for lk in self.links:
                self._send_param(i, lk)

    # -- commands --------------------------------------------------------------------------
    def _ack(self, link: UdpLink, msg, command: int, result: int) -> None:
        link.send(
            mavlink2.MAVLink_command_ack_message(
                command, int(result), 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
        )

    def _set_mode(self, mode: Mode, now: float) -> Result:
        old = self.commander.mode
        result, text = self.commander.request_mode(now, mode)
        if result == Result.ACCEPTED and old != self.commander.mode:
            self._on_mode_change(old, self.commander.mode)
        self.statustext(text, SEVERITY_INFO if result == Result.ACCEPTED else SEVERITY_WARNING)
        return result

    def _command(self, msg, link: UdpLink, now: float) -> None:
        cmd = int(msg.command)
        p1, p2, p3 = param(msg.param1), param(msg.param2), param(msg.param3)
        result = Result.ACCEPTED
        if cmd == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            was = self.commander.armed
            force = int(round(p2)) == ARM_FORCE_MAGIC
            result, text = self.commander.request_arm(
                now, p1 > 0.5, force=force, preflight=self._preflight()
            )
            self.statustext(text, SEVERITY_INFO if result == Result.ACCEPTED else SEVERITY_WARNING)
            if self.commander.armed != was:
                self._on_arm_change(self.commander.armed)
        elif cmd == mavlink2.MAV_CMD_DO_SET_MODE:
            if not int(p1) & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                result = Result.UNSUPPORTED
                self.statustext("Set mode: only custom (PX4) modes", SEVERITY_WARNING)
            else:
                result = self._set_mode(Mode(int(p2) & 0xFF, int(p3) & 0xFF), now)
        elif cmd == mavlink2.MAV_CMD_NAV_LAND:
            result = self._set_mode(LAND, now)
        elif cmd == mavlink2.MAV_CMD_REQUEST_MESSAGE:
            result = self._request_message(int(p1), link)
        elif cmd == mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(link, msg, cmd, Result.ACCEPTED)
            link.send(self._msg_AUTOPILOT_VERSION())
            return
        elif cmd == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            name = self._msg_name(int(p1))
            if name is None or not self.streams.known(name):
                result = Result.DENIED
            else:
                self.streams.set_interval_us(name, p2, now)
        elif cmd == mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL:
            name = self._msg_name(int(p1))
            if name is None or not self.streams.known(name):
                result = Result.DENIED
            else:
                self._ack(link, msg, cmd, Result.ACCEPTED)
                link.send(
                    mavlink2.MAVLink_message_interval_message(
                        int(p1), self.streams.interval_us(name)
                    )
                )
                return
        else:
            result = Result.UNSUPPORTED
        self._ack(link, msg, cmd, result)
        if cmd == mavlink2.MAV_CMD_REQUEST_MESSAGE and result == Result.ACCEPTED:
            link.send(self.build(self._msg_name(int(p1))))

    @staticmethod
    def _msg_name(msg_id: int) -> str | None:
        cls = mavlink2.mavlink_map.get(msg_id)
        return None if cls is None else cls.msgname

    def _request_message(self, msg_id: int, link: UdpLink) -> Result:
        name = self._msg_name(msg_id)
        if name is None or not hasattr(self, f"_msg_{name}"):
            return Result.DENIED
        return Result.ACCEPTED

    def close(self) -> None:
        for link in self.links:
            link.close()
