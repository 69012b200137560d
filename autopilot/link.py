"""The vehicle's MAVLink 2 link over UDP, PX4 SITL style, on tetherkite.common.endpoint.

The link owns a socket bound to an ephemeral port on ``bind`` (loopback unless asked), sends to
its destination port, and once somebody writes to the socket answers that address instead. On a
:class:`tetherkite.common.transport.MemoryNetwork` (``network``) the socket is a memory one, for
runs in one process; everything else is the same code.
Parsing is the endpoint's: garbage becomes counted bad data, never an exception.

Each link is one PX4 ``Mavlink`` instance: it has a ``mode`` ("onboard" for the offboard-API port,
"normal" for a ground station, :mod:`tetherkite.autopilot.streams`) and its own ``streams``, so a
SET_MESSAGE_INTERVAL arriving on one link changes that link's rates only.

Signing (MAVLink 2, optional): with a 32-byte key the link signs what it sends, and unsigned or
wrongly signed messages that act on the vehicle (COMMAND_LONG, COMMAND_INT, SET_*, PARAM_SET)
are rejected and counted; other unsigned traffic (heartbeats, requests for data) passes, as
the MAVLink signing guide suggests. With a key the link answers only the source of a correctly
signed message: an unsigned heartbeat must not be able to redirect the telemetry.
"""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot.streams import ONBOARD, PX4_STREAM_HZ, StreamScheduler
from tetherkite.common.endpoint import MavlinkEndpoint
from tetherkite.common.transport import UDP

# Messages that change the vehicle: with a key they must carry a good signature.
SIGNED_ONLY = frozenset(
    {
        mavlink2.MAVLINK_MSG_ID_COMMAND_LONG,
        mavlink2.MAVLINK_MSG_ID_COMMAND_INT,
        mavlink2.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,
        mavlink2.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
        mavlink2.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT,
        mavlink2.MAVLINK_MSG_ID_SET_MODE,
        mavlink2.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET,
        mavlink2.MAVLINK_MSG_ID_SET_HOME_POSITION,
        mavlink2.MAVLINK_MSG_ID_SET_GPS_GLOBAL_ORIGIN,
        mavlink2.MAVLINK_MSG_ID_PARAM_SET,
    }
)


# What a link counts in send_errors instead of raising: a value that cannot be packed (e.g. a
# float beyond float32) must not stop the simulation
UNPACKABLE = (OverflowError, ValueError, TypeError, struct.error)


class UdpLink(MavlinkEndpoint):
    """The vehicle's end of one link: speaks first to ``dest_port``, then follows the answer.

    ``mode`` is its PX4 link mode; ``streams`` its stream rates (none until the vehicle sets
    them from the streams it builds)."""

    def __init__(
        self,
        dest_port: int,
        sysid: int,
        compid: int = 1,
        bind: str = "127.0.0.1",
        dest_host: str = "127.0.0.1",
        signing_key: bytes | None = None,
        link_id: int = 0,
        mode: str = ONBOARD,
        network=UDP,
    ):
        if not 0 < int(dest_port) < 65536:
            raise ValueError(f"port: expected 1..65535, got {dest_port}")
        if mode not in PX4_STREAM_HZ:
            raise ValueError(f"mode: expected one of {sorted(PX4_STREAM_HZ)}, got {mode!r}")
        self.mode = mode
        self.streams = StreamScheduler({})
        self.dest = (dest_host, int(dest_port))
        self.peer: tuple[str, int] | None = None
        super().__init__(
            bind,
            0,
            sysid,
            compid,
            signing_key,
            link_id,
            allow_unsigned=self._allow_unsigned,
            network=network,
        )
        self.rejected_unsigned = 0
        self._batch: list[bytes] | None = None

    def _allow_unsigned(self, msg_id: int) -> bool:
        if msg_id in SIGNED_ONLY:
            self.rejected_unsigned += 1
            return False
        return True

    def write(self, frame: bytes) -> None:
        """Each frame pymavlink packs: collected while batching, else sent at once."""
        if self._batch is not None:
            self._batch.append(bytes(frame))
            return
        self.send_frame(frame, self.peer or self.dest)

    def begin_batch(self) -> None:
        """Collect what is sent until :meth:`flush`, which sends it in as few datagrams as fit.

        The lockstep clock sends a tick's telemetry this way: one wake-up of the client per link
        and tick instead of one per message. Real time sends each frame at once."""
        if self._batch is None:
            self._batch = []

    def flush(self) -> None:
        frames, self._batch = self._batch, None
        self.send_frames(frames or (), self.peer or self.dest)

    def send(self, msg) -> None:
        """Pack and send one pymavlink message object (sequence and signature added here).

        A value that cannot be packed (e.g. a float beyond float32) is counted, not raised: the
        simulation must not stop because one telemetry message is unsendable."""
        try:
            self.mav.send(msg)
        except UNPACKABLE:
            self.send_errors += 1

    def send_fields(self, cls, fields) -> None:
        """:meth:`send` of ``cls(*fields)``: a message class and its constructor's arguments
        (the vehicle's telemetry builders give those), unpackable values counted likewise."""
        try:
            self.mav.send(cls(*fields))
        except UNPACKABLE:
            self.send_errors += 1

    def receive(self, max_datagrams: int = 256) -> list:
        """Read waiting datagrams; return the good messages, counting everything else."""
        out = []
        for _ in range(max_datagrams):
            try:
                got = self.read()
            except OSError:
                # e.g. ECONNREFUSED reported for an earlier send on Linux
                continue
            if got is None:
                break
            data, addr = got
            follow = False
            for m in self.parse(data):
                # with a key only a proven signer may redirect the telemetry (PX4-like
                # "answer whoever speaks" without one)
                follow = follow or not self.signed or m.get_signed()
                out.append(m)
            if follow:
                self.peer = addr
        return out
