"""The two vehicles as the ground client meets them: links, who is who, and taking control.

``Vehicles`` owns the drone's and the rover's MAVLink links and their states: each link locks
onto the first system on it that says it is an autopilot (a ground station or a stranger on the
same port is ignored), and folds that system's telemetry into its ``VehicleState``.

``TakeControl`` is the sequence PX4 asks of an offboard client, one step per control tick:

- ``init``: arm both vehicles, put the drone in AUTO.LOITER (a scenario's drone is already in
  the air, on its tether), ask for the streams the loop reads and for MPC_THR_HOVER;
- ``prestream``: stream setpoints for ``prestream`` seconds and until MPC_THR_HOVER is known,
  then ask both vehicles for OFFBOARD;
- ``offboard``: wait for every command to be accepted;
- ``fly``: the rover's path runs; ``done``: the client stops.

The rover's winch (``WinchTelemetry``): WINCH_STATUS gives the tether's length out, speed and
tension (sent in kg, kept here in N: kg x g_0), and whether the tether has parted (the
MAV_WINCH_STATUS_ABANDON_LINE flag, or the rover's STATUSTEXT "Tether parted ..."). Once it has,
``TakeControl`` hands the drone to its own landing: MAV_CMD_NAV_LAND (PX4's AUTO.LAND, which holds
the position where it was engaged and sinks at MPC_LAND_SPEED), re-sent until accepted.
"""

from __future__ import annotations

import math
import select
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from tetherkite.common.px4_modes import AutoSubMode, MainMode
from tetherkite.common.transport import UDP
from tetherkite.mission.commands import CommandQueue
from tetherkite.mission.config import MissionConfig
from tetherkite.mission.errors import MissionError
from tetherkite.mission.link import MavLink
from tetherkite.mission.telemetry import HANDLED_IDS, VehicleState

NAMES = ("drone", "rover")
#: kilogram-force [N]: WINCH_STATUS.tension is in kg
G0 = 9.80665
#: MAV_WINCH_STATUS_ABANDON_LINE (current common.xml; not in pymavlink 2.4.50's copy): the line
#: is gone, as the rover reports a parted tether
MAV_WINCH_STATUS_ABANDON_LINE = 1024
PARTED_TEXT = "Tether parted"
#: the message ids ``Vehicles._handle`` acts on: the vehicle state's, and the winch's
#: WINCH_STATUS and STATUSTEXT; the links build no other message (GLOBAL_POSITION_INT, VFR_HUD,
#: SYS_STATUS, ... still reach the tlog and the counters)
READ_IDS = HANDLED_IDS | {mavlink.MAVLINK_MSG_ID_WINCH_STATUS}


@dataclass
class WinchTelemetry:
    """What the rover has said of its winch and the tether: the last WINCH_STATUS (``t`` its
    time [s], ``length`` [m], ``speed`` [m/s, + paying out], ``tension`` [N], ``status`` flags)
    and ``parted_at`` (vehicle time [s] at which the client learnt that the tether parted, or
    None) with the rover's ``parted_text``."""

    t: float = -math.inf
    length: float = math.nan
    speed: float = math.nan
    tension: float = math.nan
    status: int = 0
    parted_at: float | None = None
    parted_text: str = ""

    def handle(self, msg, now: float) -> None:
        kind = msg.get_type()
        if kind == "WINCH_STATUS":
            t = msg.time_usec / 1e6
            if t <= self.t:
                return  # a duplicate or reordered datagram
            self.t, self.length, self.speed = t, float(msg.line_length), float(msg.speed)
            self.tension, self.status = float(msg.tension) * G0, int(msg.status)
            if self.status & MAV_WINCH_STATUS_ABANDON_LINE and self.parted_at is None:
                self.parted_at = t
        elif kind == "STATUSTEXT":
            text = msg.text.rstrip("\x00")
            if text.startswith(PARTED_TEXT) and self.parted_at is None:
                self.parted_at, self.parted_text = now, text

    @property
    def parted(self) -> bool:
        return self.parted_at is not None


class Vehicles:
    """The drone's and the rover's links and what each has reported."""

    def __init__(self, cfg: MissionConfig, signing_key: bytes | None, network=UDP):
        src = (cfg.link.source_system, cfg.link.source_component)
        self.links = {
            "drone": MavLink(cfg.link.drone, *src, signing_key=signing_key, network=network),
            "rover": MavLink(cfg.link.rover, *src, signing_key=signing_key, network=network),
        }
        self.state = {name: VehicleState() for name in NAMES}
        self.winch = WinchTelemetry()

    def pump(self, timeout: float) -> None:
        """Wait up to `timeout` wall seconds for datagrams, then fold in everything waiting."""
        # timeout 0 reads every link anyway: no select (a memory link has nothing to wait on)
        ready = None
        if timeout != 0.0:
            ready = select.select(list(self.links.values()), [], [], max(0.0, timeout))[0]
        for name, link in self.links.items():
            if ready is None or link in ready:
                for msg in link.poll(READ_IDS):
                    self._handle(name, msg)

    def _handle(self, name: str, msg) -> None:
        st = self.state[name]
        sysid = msg.get_srcSystem()
        if st.sysid is None:
            # The vehicle is the first system on this link that says it is an autopilot.
            if msg.get_type() == "HEARTBEAT" and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
                st.sysid = sysid
            else:
                return
        if sysid != st.sysid:
            return  # another system on the same port (a GCS, a stranger): not our vehicle
        st.handle(msg)
        if name == "rover" and msg.get_type() in ("WINCH_STATUS", "STATUSTEXT"):
            self.winch.handle(msg, st.time_s)

    def connected(self) -> bool:
        return all(s.sysid is not None for s in self.state.values())

    def wait_for_heartbeats(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not self.connected():
            if time.monotonic() > deadline:
                missing = [n for n, s in self.state.items() if s.sysid is None]
                raise MissionError(
                    f"no heartbeat from {', '.join(missing)} within {timeout:.0f} s on "
                    + ", ".join(self.links[n].url for n in missing)
                )
            self.pump(0.2)

    def target(self, name: str) -> tuple[int, int]:
        return self.state[name].sysid or 1, 1

    def send(self, name: str, msg) -> None:
        self.links[name].send(msg)

    def close(self) -> None:
        for link in self.links.values():
            link.close()


class TakeControl:
    """PX4's take-control sequence for both vehicles (module docstring), one call per tick."""

    def __init__(self, cfg: MissionConfig, vehicles: Vehicles):
        self.cfg = cfg
        self.vehicles = vehicles
        self.commands = CommandQueue()
        self.phase = "init"
        self._phase_t0 = 0.0
        self.path_t0: float | None = None
        self.landing_asked = False

    def _stream_requests(self) -> list[tuple[str, int, float]]:
        """SET_MESSAGE_INTERVAL requests (link, message id, interval µs; -1 stops a stream).

        The loop needs the drone's attitude and both positions at the control rate; the rover's
        heading only for the log; the attitude quaternion and target it never reads, so they are
        stopped (PX4 streams per link, so a ground station elsewhere keeps its own)."""
        tick = 1e6 / self.cfg.control_hz
        m = mavlink
        return [
            ("drone", m.MAVLINK_MSG_ID_ATTITUDE, tick),
            ("drone", m.MAVLINK_MSG_ID_LOCAL_POSITION_NED, tick),
            ("drone", m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, -1),
            ("drone", m.MAVLINK_MSG_ID_ATTITUDE_TARGET, -1),
            ("rover", m.MAVLINK_MSG_ID_LOCAL_POSITION_NED, tick),
            ("rover", m.MAVLINK_MSG_ID_ATTITUDE, max(tick, 1e5)),
        ]

    def _ask_hover_thrust(self) -> None:
        sysid, compid = self.vehicles.target("drone")
        self.vehicles.send(
            "drone",
            mavlink.MAVLink_param_request_read_message(sysid, compid, b"MPC_THR_HOVER", -1),
        )

    def advance(self, t: float) -> None:
        """Settle acknowledgements, move the sequence on at vehicle time ``t``."""
        state = self.vehicles.state
        self.commands.settle(lambda link: state[link].acks)
        ask, cfg = self.commands.ask, self.cfg
        custom = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.phase == "init":
            ask("arm rover", "rover", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
            ask("arm drone", "drone", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
            ask(
                "AUTO.LOITER",
                "drone",
                mavlink.MAV_CMD_DO_SET_MODE,
                custom,
                MainMode.AUTO,
                AutoSubMode.LOITER,
            )
            for link, msg_id, interval_us in self._stream_requests():
                ask(
                    f"interval {msg_id}",
                    link,
                    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                    msg_id,
                    interval_us,
                )
            self._ask_hover_thrust()
            self.phase, self._phase_t0 = "prestream", t
        elif self.phase == "prestream":
            known = "MPC_THR_HOVER" in state["drone"].params
            if not known and int(round((t - self._phase_t0) * cfg.control_hz)) % 25 == 0:
                self._ask_hover_thrust()
            if t - self._phase_t0 >= cfg.prestream and not self.commands and known:
                for link in NAMES:
                    ask("OFFBOARD", link, mavlink.MAV_CMD_DO_SET_MODE, custom, MainMode.OFFBOARD)
                self.phase = "offboard"
        elif self.phase == "offboard" and not self.commands:
            self.phase, self.path_t0 = "fly", t
        if self.vehicles.winch.parted and not self.landing_asked and self.phase != "init":
            # the tether law has nothing to lean on: the drone lands by itself (PX4 AUTO.LAND)
            self.landing_asked = True
            nan = math.nan
            ask("LAND", "drone", mavlink.MAV_CMD_NAV_LAND, nan, nan, nan, nan, nan, nan, nan)

    def send_commands(self, t: float) -> None:
        for link, msg in self.commands.due(t, self.vehicles.target):
            self.vehicles.send(link, msg)
