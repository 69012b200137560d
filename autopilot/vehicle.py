"""The MAVLink edge both vehicles share: links, incoming messages, commands, parameters, streams.

A vehicle's edge (:mod:`tetherkite.autopilot.mavlink_drone`,
:mod:`tetherkite.autopilot.mavlink_rover`) subclasses :class:`MavlinkVehicle` around that vehicle's
control side (:mod:`tetherkite.autopilot.control`): it builds telemetry from the control's typed
state and turns what arrives into checked setpoints and typed requests for it, as PX4's mavlink
module sits beside commander and the controllers.

- Telemetry: message ``NAME``'s fields are built by the method ``_msg_NAME``: the pymavlink
  constructor's arguments as a tuple (None while there is nothing to say), only when it is due or
  asked for, once per physics step however many links want it; the link makes the pymavlink
  message of them and sends it (:meth:`tetherkite.autopilot.link.UdpLink.send_fields`), as
  :meth:`MavlinkVehicle.build` and REQUEST_MESSAGE do.
  ``streamed`` lists the streams; each link has its own rates, PX4 SITL's defaults for its mode
  (:mod:`tetherkite.autopilot.streams`: the offboard port "onboard", the ground-station port
  "normal"). SET_MESSAGE_INTERVAL changes the rates of the link it arrives on only, REQUEST_MESSAGE
  asks for any message with a builder and is answered on its link. A new message is one builder (and
  a name in ``streamed`` if it streams).
- Positions: the world's local frame (W, ENU) is LOCAL_NED about the geodetic ``origin``
  (:class:`tetherkite.common.geodesy.GeodeticOrigin`, PX4's MapProjection), which gives
  GLOBAL_POSITION_INT and HOME_POSITION their latitude, longitude and altitude. Home is the control
  side's ``home_ned`` (the start position, then where the vehicle armed, as PX4's Commander::arm
  sets it). - Parameters: :class:`~tetherkite.autopilot.paramtable.ParamTable` with PX4's types;
  INT32 values travel byte-wise (:mod:`tetherkite.autopilot.param_encoding`), a PARAM_SET of the
  wrong type is refused (``mavlink_parameters.cpp``: "param types mismatch", no PARAM_VALUE).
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

from tetherkite.autopilot.clock import SimClock
from tetherkite.autopilot.commander import Result
from tetherkite.autopilot.control import VehicleControl
from tetherkite.autopilot.link import UdpLink
from tetherkite.autopilot.param_encoding import from_wire, to_wire
from tetherkite.autopilot.paramtable import ParamTable
from tetherkite.autopilot.setpoints import InvalidSetpoint
from tetherkite.autopilot.streams import StreamScheduler, link_mode, link_rates
from tetherkite.common.geodesy import GeodeticOrigin
from tetherkite.common.px4_modes import LAND, Mode

ARM_FORCE_MAGIC = 21196
# What PX4 advertises (mavlink_main.cpp, send_autopilot_capabilities) and this firmware does:
# byte-wise INT32 parameters, COMMAND_INT, the offboard setpoints, MAVLink 2, and MISSION_INT (an
# empty mission: MISSION_REQUEST_LIST is answered with a count of 0). Left out: PX4's
# PARAM_FLOAT (deprecated, read by some clients as C-cast encoding, which contradicts
# ENCODE_BYTEWISE), FTP, actuator targets, flight termination, fence and rally, which this
# firmware does not have. SET_POSITION_TARGET_GLOBAL_INT is taken (as by PX4, which does not
# advertise it).
CAPABILITIES = (
    mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
# Handled before the target check, whoever they are addressed to
UNADDRESSED = frozenset({"HEARTBEAT", "RADIO_STATUS", "TIMESYNC"})
# The world's default physics rate [Hz] (tetherkite.sim.params), for a vehicle not told its own
DEFAULT_PHYSICS_HZ = 240.0
# PX4 SITL's simulated receiver: SIM_GPS_USED satellites (sensor_gps_sim, default 10)
DEFAULT_SATELLITES = 10


_TWO_PI = 2.0 * math.pi


def centidegrees(yaw: float) -> int:
    """A NED yaw [rad] as PX4 sends headings: degrees of wrap_2pi(yaw) x 100, 0..35999."""
    return int(round(math.degrees(yaw % _TWO_PI) * 100.0)) % 36000


class Command(NamedTuple):
    """A COMMAND_LONG or COMMAND_INT as its handler reads it.

    ``params`` are param1..param7 as sent (COMMAND_INT's x, y, z as 5..7), ``source`` the
    sender's (system, component), which the COMMAND_ACK targets, ``link`` the UdpLink it came
    on (None when parsed outside a link): per-link commands (message intervals) act there."""

    id: int
    params: tuple[float, ...]
    source: tuple[int, int]
    link: UdpLink | None = None

    def param(self, n: int, default: float = 0.0) -> float:
        """param ``n`` (1..7), with NaN (unused, as SDKs send it) read as ``default``."""
        v = self.params[n - 1]
        return default if math.isnan(v) else v


# What a command handler returns: the COMMAND_ACK's result and the message to send after it
Answer = tuple[Result, "mavlink2.MAVLink_message | None"]


def parse_command(msg, link: UdpLink | None = None) -> Command:
    """The :class:`Command` a COMMAND_LONG or COMMAND_INT carries (arrived on ``link``)."""
    if msg.get_type() == "COMMAND_INT":
        rest = (msg.x, msg.y, msg.z)
    else:
        rest = (msg.param5, msg.param6, msg.param7)
    params = tuple(float(v) for v in (msg.param1, msg.param2, msg.param3, msg.param4, *rest))
    return Command(int(msg.command), params, (msg.get_srcSystem(), msg.get_srcComponent()), link)


def message_name(msg_id: int) -> str | None:
    """The MAVLink message name of a message id (None if common.xml has no such id)."""
    cls = mavlink2.mavlink_map.get(msg_id)
    return None if cls is None else cls.msgname


def message_class(name: str):
    """The pymavlink class of message ``name`` (common.xml's MAVLINK_MSG_ID_<name>)."""
    return mavlink2.mavlink_map[getattr(mavlink2, f"MAVLINK_MSG_ID_{name}")]


class MavlinkVehicle:
    """One MAVLink system: ``sysid``, component 1, one UdpLink per destination port (the first
    the offboard API's, PX4 mode "onboard"; the others ground stations', "normal"), around
    ``control``; positions about the geodetic ``origin``."""

    mav_type = mavlink2.MAV_TYPE_GENERIC
    streamed: tuple[str, ...] = ()

    def __init__(
        self,
        control: VehicleControl,
        sysid: int,
        ports: tuple[int, ...],
        bind: str = "127.0.0.1",
        signing_key: bytes | None = None,
        unix_time_base: float | None = None,
        lockstep_markers: bool = False,
        origin: GeodeticOrigin | None = None,
        network=None,
        physics_hz: float | None = None,
    ):
        self.control = control
        self.sysid = sysid
        self.origin = origin or GeodeticOrigin()
        self.builders = {n[5:]: getattr(self, n) for n in dir(self) if n.startswith("_msg_")}
        self.classes = {name: message_class(name) for name in self.builders}
        unbuilt = sorted(set(self.streamed) - set(self.builders))
        if unbuilt:
            raise TypeError(f"{type(self).__name__}: streams without a _msg_ builder: {unbuilt}")
        # A destination port of 0 is no link at all: a batch run with no ground station saves
        # half of its sends (each datagram to a closed port also costs an ICMP round). The mode
        # goes by the port's place, so a missing ground-station port leaves the offboard one's.
        self._link_args = dict(bind=bind, signing_key=signing_key)
        if network is not None:  # a MemoryNetwork (tetherkite.common.transport): one process
            self._link_args["network"] = network
        self.links: list[UdpLink] = []
        for i, p in enumerate(ports):
            if p:
                self.add_link(p, i)
        self.table = ParamTable(self._param_entries(), lambda: control.params, control.set_params)
        self.handlers = {
            "COMMAND_LONG": self._on_command,
            "COMMAND_INT": self._on_command,
            "PARAM_REQUEST_LIST": self._on_param_request_list,
            "PARAM_REQUEST_READ": self._on_param_request_read,
            "PARAM_SET": self._on_param_set,
            "SET_MODE": self._on_set_mode,
            "MISSION_REQUEST_LIST": self._on_mission_request_list,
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
        self._unix_base_us = int(round(self.unix_time_base * 1e6))
        # the time fields from the integer step count (exact after any number of steps)
        self.clock = SimClock(physics_hz or DEFAULT_PHYSICS_HZ)
        self.lockstep_markers = lockstep_markers
        self.invalid_setpoints = 0
        self.ignored_messages = 0
        self.last_invalid: str = ""
        self.last_setpoint_ms: int | None = None  # time_boot_ms of the last valid setpoint
        self._invalid_reported_at = -math.inf
        self._notices = control.notices  # the control's queue (the same list for its life)
        self.now = 0.0

    def _param_entries(self):
        return []

    def add_link(self, dest_port: int, link_id: int) -> UdpLink:
        """A new link to ``dest_port``: PX4 mode and default streams of place ``link_id``."""
        mode = link_mode(link_id)
        link = UdpLink(dest_port, self.sysid, 1, link_id=link_id, mode=mode, **self._link_args)
        link.streams = StreamScheduler(link_rates(mode, self.streamed))
        self.links.append(link)
        return link

    # -- sending ---------------------------------------------------------------------------
    @property
    def time_boot_ms(self) -> int:
        return self.clock.ms_at(self.now)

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
        fields = None if builder is None else builder()
        return None if fields is None else self.classes[name](*fields)

    def send_built(self, name: str, link: UdpLink | None = None) -> None:
        """Message ``name`` from the current state, if there is one, on ``link`` (all links if
        None), packed from its fields."""
        fields = self.builders[name]()
        if fields is not None:
            cls = self.classes[name]
            for lk in [link] if link is not None else self.links:
                lk.send_fields(cls, fields)

    def publish_due(self, now: float) -> None:
        """Send the control's notices, then on each link every stream due there at sim time
        ``now`` (a message due on several links is built once)."""
        self.now = now
        if self._notices:
            self._send_notices()
        built = {}
        for link in self.links:
            for name in link.streams.due(now):
                if self.lockstep_markers and name == "SYSTEM_TIME":
                    continue  # in lockstep SYSTEM_TIME is the tick marker, sent last, only then
                if name not in built:
                    built[name] = self.builders[name]()
                if built[name] is not None:
                    link.send_fields(self.classes[name], built[name])

    def tick_marker(self, now: float) -> None:
        """SYSTEM_TIME carrying the tick time: the lockstep marker (sent last in a tick)."""
        self.now = now
        self.send_built("SYSTEM_TIME")

    def _msg_HEARTBEAT(self):
        c = self.control.commander
        status = mavlink2.MAV_STATE_STANDBY
        if c.armed:
            status = mavlink2.MAV_STATE_CRITICAL if c.failsafe else mavlink2.MAV_STATE_ACTIVE
        return (
            self.mav_type,
            mavlink2.MAV_AUTOPILOT_PX4,
            c.base_mode,
            c.mode.custom_mode,
            status,
            3,
        )

    def _msg_SYSTEM_TIME(self):
        return (self._unix_base_us + self.clock.usec_at(self.now), self.time_boot_ms)

    def _msg_AUTOPILOT_VERSION(self):
        # flight_sw_version in PX4's encoding: major.minor.patch.type (0xFF = release)
        version = (1 << 24) | (14 << 16) | (0 << 8) | 0xFF
        z8 = b"\0" * 8
        return (CAPABILITIES, version, 0, 0, 0, z8, z8, z8, 0, 0, self.sysid)

    # -- positions (the vehicle's edge says where its body is) -----------------------------
    def _pose_ned(self):
        """(position, velocity) LOCAL_NED [m, m/s] and the heading (NED yaw, rad) of the last
        state; None before the first."""
        return None

    def pose_ned(self):
        """:meth:`_pose_ned` (the vehicle's edge says where its body is)."""
        return self._pose_ned()

    def _home_global(self) -> tuple[float, float, float]:
        """Home's latitude, longitude [deg] and altitude [m AMSL]."""
        n, e, d = (float(v) for v in self.control.home_ned)
        return self.origin.to_global(n, e, d)

    def _msg_LOCAL_POSITION_NED(self):
        pose = self.pose_ned()
        if pose is None:
            return None
        (n, e, d), (vn, ve, vd), _ = pose
        return (self.time_boot_ms, n, e, d, vn, ve, vd)

    def _msg_GLOBAL_POSITION_INT(self):
        """GLOBAL_POSITION_INT as PX4's streams/GLOBAL_POSITION_INT.hpp fills it: lat/lon
        [1e-7 deg], alt [mm AMSL], relative_alt [mm above home], vx/vy/vz [cm/s NED], hdg
        [cdeg, 0..359.99]. PX4 truncates lat/lon to integers; they are rounded here, which
        halves the quantisation (1e-7 deg of latitude is 1.1 cm)."""
        pose = self.pose_ned()
        if pose is None or self.gps_satellites() < 4:
            return None  # no global position without a GPS fix (EKF2 has no other source here)
        (n, e, d), (vn, ve, vd), yaw = pose
        lat, lon, alt = self.origin.to_global(n, e, d)
        home_d = float(self.control.home_ned[2])
        return (
            self.time_boot_ms,
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            int(round(alt * 1000.0)),
            int(round((home_d - d) * 1000.0)),
            int(round(vn * 100.0)),
            int(round(ve * 100.0)),
            int(round(vd * 100.0)),
            centidegrees(yaw),
        )

    def _msg_HOME_POSITION(self):
        """HOME_POSITION as PX4's streams/HOME_POSITION.hpp: the geodetic home, the local one
        (LOCAL_NED about the origin), the attitude at home (NaN when not captured: PX4 takes it
        only on the ground, HomePosition::setHomePosition), approach vector 0."""
        lat, lon, alt = self._home_global()
        h = self.control.home_ned
        yaw = getattr(self.control, "home_yaw", math.nan)
        if math.isfinite(yaw):
            q = [math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)]
        else:
            q = [math.nan] * 4
        return (
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            int(round(alt * 1000.0)),
            float(h[0]),
            float(h[1]),
            float(h[2]),
            q,
            0.0,
            0.0,
            0.0,
            self.time_boot_ms * 1000,
        )

    # -- health -------------------------------------------------------------------------------
    def ready_to_arm(self) -> tuple[bool, str]:
        """(arming possible now, why not) as the control side says: its ``ready_to_arm`` and
        ``prearm_reason`` (PX4's health_report can_arm_mode_flags), else its preflight()."""
        ready = getattr(self.control, "ready_to_arm", None)
        if ready is not None:
            return bool(ready), str(getattr(self.control, "prearm_reason", ""))
        return self.control.preflight()

    def gps_fix(self) -> bool:
        """A 3-D fix: SIM_GPS_USED (PX4 SITL's satellite count, default 10) at least 4, as
        SensorGpsSim.cpp decides, and a state to take the position from."""
        return self.pose_ned() is not None and self.gps_satellites() >= 4

    def gps_satellites(self) -> int:
        return int(getattr(self.control.params, "SIM_GPS_USED", DEFAULT_SATELLITES))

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
                link.send(mavlink2.MAVLink_timesync_message(self.clock.ns_at(now), msg.ts1))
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
                to_wire(self.table.value(i), e.param_type),
                e.param_type,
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
        i = self.table.by_name.get(name, -1)
        if i >= 0 and int(msg.param_type) != self.table.entries[i].param_type:
            # PX4 (mavlink_parameters.cpp): "param types mismatch", nothing set, no PARAM_VALUE
            self.statustext(f"Param {name}: types mismatch", mavlink2.MAV_SEVERITY_WARNING)
            return
        value = from_wire(float(msg.param_value), self.table.entries[i].param_type if i >= 0 else 0)
        i, err = self.table.set(name, value)
        if err:
            self.statustext(err, mavlink2.MAV_SEVERITY_WARNING)
        if i >= 0:
            # PX4 answers a set with the value in force, on every link
            for lk in self.links:
                self._send_param(i, lk)

    # -- commands --------------------------------------------------------------------------
    def _on_mission_request_list(self, msg, link: UdpLink, now: float) -> None:
        # no mission storage: the mission (of any type) is empty, as PX4's at boot
        link.send(
            mavlink2.MAVLink_mission_count_message(
                msg.get_srcSystem(), msg.get_srcComponent(), 0, int(msg.mission_type)
            )
        )

    def _on_command(self, msg, link: UdpLink, now: float) -> None:
        cmd = parse_command(msg, link)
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
        name = message_name(int(cmd.param(1)))
        if name not in self.builders:
            return Result.DENIED, None
        return Result.ACCEPTED, self.build(name)

    def _cmd_request_capabilities(self, cmd: Command, now: float) -> Answer:
        return Result.ACCEPTED, self.build("AUTOPILOT_VERSION")

    def _streams_of(self, cmd: Command) -> StreamScheduler:
        """The stream rates of the link ``cmd`` came on (the first link's if none)."""
        return (cmd.link or self.links[0]).streams

    def _cmd_set_message_interval(self, cmd: Command, now: float) -> Answer:
        name = message_name(int(cmd.param(1)))
        streams = self._streams_of(cmd)
        if name is None or not streams.known(name):
            return Result.DENIED, None
        streams.set_interval_us(name, cmd.param(2), now)
        return Result.ACCEPTED, None

    def _cmd_get_message_interval(self, cmd: Command, now: float) -> Answer:
        msg_id = int(cmd.param(1))
        name = message_name(msg_id)
        streams = self._streams_of(cmd)
        if name is None or not streams.known(name):
            return Result.DENIED, None
        interval = mavlink2.MAVLink_message_interval_message(msg_id, streams.interval_us(name))
        return Result.ACCEPTED, interval

    def close(self) -> None:
        for link in self.links:
            link.close()
