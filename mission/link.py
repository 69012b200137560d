"""The ground client's MAVLink 2 link over UDP to one vehicle, with a shared telemetry log (.tlog).

Built on tetherkite.common.endpoint (a plain socket and pymavlink's MAVLink 2 codec rather than
`mavutil.mavlink_connection`): the control loop needs non-blocking reads of every pending
datagram, hostile input handled per datagram, and both vehicles' traffic, sent and received, in
one tlog.

URLs follow mavutil's spelling: `udpin:HOST:PORT` listens there and answers whoever spoke last
(what PX4 SITL expects on 14540); `udpout:HOST:PORT` sends there first. On a
`tetherkite.common.transport.MemoryNetwork` (`network`) the same addresses live in memory, for
runs in one process.
"""

from __future__ import annotations

import math
import os
import struct
import threading
import time

from pymavlink.dialects.v20 import common as mavlink

from tetherkite.common.endpoint import LOOPBACK, MavlinkEndpoint, parse_url
from tetherkite.common.transport import UDP

_STAMP = struct.Struct(">Q").pack


class TlogWriter:
    """Writes MAVLink frames as a .tlog: per frame an 8-byte big-endian µs timestamp, then bytes.

    This is the format MAVProxy, MAVExplorer and QGroundControl read and write. The frames of
    one datagram (:meth:`write_frames`) share its arrival time and go in one write.
    """

    def __init__(self, path: str | os.PathLike[str]):
        self._file = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._lock = threading.Lock()

    def write(self, frame: bytes, when: float | None = None) -> None:
        stamp = _STAMP(int((time.time() if when is None else when) * 1e6))
        with self._lock:
            self._file.write(stamp + frame)

    def write_frames(self, frames: list, when: float | None = None) -> None:
        """``frames`` (bytes or bytearrays), each stamped with ``when`` (now if None)."""
        if not frames:
            return
        stamp = _STAMP(int((time.time() if when is None else when) * 1e6))
        # stamp f0 stamp f1 ... : join puts the stamp before every frame but the first
        data = stamp + stamp.join(frames)
        with self._lock:
            self._file.write(data)

    def close(self) -> None:
        with self._lock:
            if not self._file.closed:
                self._file.flush()
                self._file.close()


class MavLink(MavlinkEndpoint):
    """The ground client's end of the link to one vehicle.

    `poll()` returns the messages of every datagram waiting, parsed; bad bytes are dropped and
    counted, never raised. `send()` packs, signs when a key is set, and sends to the peer.

    The first address that sends a valid frame becomes the peer. Frames from any other address
    are dropped and counted in `foreign` while the peer is alive; once it has been silent for
    `takeover_after` wall seconds another sender may take its place (a restarted simulator or
    vehicle comes back from a new port). With a key, unsigned frames are refused: the vehicle
    signs its telemetry too.
    """

    takeover_after = 1.5

    def __init__(
        self,
        url: str,
        source_system: int = 255,
        source_component: int = 190,
        signing_key: bytes | None = None,
        tlog: TlogWriter | None = None,
        network=UDP,
    ):
        mode, host, port = parse_url(url)
        self.url = url
        self.peer: tuple[str, int] | None = None
        if mode == "udpout":
            self.peer = (host, port)
            host, port = (LOOPBACK if host.startswith("127.") else "0.0.0.0"), 0
        src = (source_system, source_component)
        super().__init__(host, port, *src, signing_key, rcvbuf=1 << 20, network=network)
        self.tlog = tlog
        self.foreign = 0
        self._peer_heard = -math.inf
        self.received = 0
        self.sent = 0

    def heard_ago(self) -> float:
        """Wall seconds since the peer's last valid frame (inf before the first)."""
        return time.monotonic() - self._peer_heard

    def poll(self, wanted=None) -> list[mavlink.MAVLink_message]:
        """The good messages of every datagram waiting (only those whose ids are in ``wanted``
        when given: a reader that looks at a few types never pays for the others). Every good
        frame, wanted or not, is counted in ``received``, makes its sender the peer and goes
        to the tlog as it arrived."""
        out: list[mavlink.MAVLink_message] = []
        while True:
            try:
                got = self.read()
            except OSError:
                # ICMP port-unreachable from a peer that went away surfaces here on Linux.
                return out
            if got is None:
                return out
            data, addr = got
            now = time.monotonic()
            if (
                self.peer is not None
                and addr != self.peer
                and now - self._peer_heard < self.takeover_after
            ):
                self.foreign += 1
                continue
            msgs, frames = self.parse_frames(data, wanted)
            if frames:
                self.peer, self._peer_heard = addr, now
                self.received += len(frames)
                if self.tlog is not None:
                    self.tlog.write_frames(frames)
                out.extend(msgs)

    def send(self, msg) -> None:
        """Pack the pymavlink message ``msg``, log it, send it."""
        frame = msg.pack(self.mav)
        # each frame its own sequence number, as mav.send would give it: PX4 counts lost
        # frames by the gaps (a constant 0 would read as heavy loss)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.write(frame)

    def write(self, frame: bytes) -> None:
        """Log the frame, then send it to the peer; a udpin end cannot speak before its peer
        has, and a peer gone is for the loop's telemetry timeout to judge."""
        if self.tlog is not None:
            self.tlog.write(frame)
        if self.peer is not None and self.send_frame(frame, self.peer):
            self.sent += 1
