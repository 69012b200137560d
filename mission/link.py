"""One MAVLink 2 link over UDP to one vehicle, with a shared telemetry log (.tlog).

A plain socket and pymavlink's MAVLink 2 codec rather than `mavutil.mavlink_connection`: the
control loop needs non-blocking reads of every pending datagram, hostile input handled per
datagram, and both vehicles' traffic, sent and received, in one tlog.

URLs follow mavutil's spelling: `udpin:HOST:PORT` listens there and answers whoever spoke last
(what PX4 SITL expects on 14540); `udpout:HOST:PORT` sends there first.
"""

from __future__ import annotations

import math
import os
import socket
import struct
import threading
import time
from collections.abc import Iterable

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from tetherkite.common.signing import VerifyingMAVLink, signing_clock  # noqa: E402

MAX_DATAGRAM = 65535


class LinkError(ValueError):
    """A link URL or key that cannot be used; the message names what was expected."""


def parse_url(url: str) -> tuple[str, str, int]:
    """'udpin:127.0.0.1:14540' -> ('udpin', '127.0.0.1', 14540)."""
    parts = url.split(":")
    if len(parts) != 3 or parts[0] not in ("udpin", "udpout"):
        raise LinkError(f"link url: expected udpin:HOST:PORT or udpout:HOST:PORT, got {url!r}")
    try:
        port = int(parts[2])
    except ValueError:
        raise LinkError(f"link url: port must be an integer, got {parts[2]!r}") from None
    if not 0 <= port <= 65535:
        raise LinkError(f"link url: port must be 0..65535, got {port}")
    return parts[0], parts[1], port


def parse_signing_key(key: str | None) -> bytes | None:
    """A 32-byte MAVLink 2 signing secret from 64 hex characters (None: no signing)."""
    if key is None:
        return None
    try:
        raw = bytes.fromhex(key)
    except ValueError:
        raise LinkError("signing key: expected 64 hex characters, got non-hex text") from None
    if len(raw) != 32:
        raise LinkError(f"signing key: expected 64 hex characters (32 bytes), got {len(raw)} bytes")
    return raw


class TlogWriter:
    """Writes MAVLink frames as a .tlog: per frame an 8-byte big-endian µs timestamp, then bytes.

    This is the format MAVProxy, MAVExplorer and QGroundControl read and write.
    """

    def __init__(self, path: str | os.PathLike[str]):
        self._file = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._lock = threading.Lock()

    def write(self, frame: bytes, when: float | None = None) -> None:
        stamp = int((time.time() if when is None else when) * 1e6)
        with self._lock:
            self._file.write(struct.pack(">Q", stamp) + frame)

    def close(self) -> None:
        with self._lock:
            if not self._file.closed:
                self._file.flush()
                self._file.close()


class MavLink:
    """A MAVLink 2 endpoint on one UDP socket.

    `poll()` returns the messages of every datagram waiting, parsed; bad bytes are dropped and
    counted, never raised. `send()` packs, signs when a key is set, and sends to the peer.

    The first address that sends a valid frame becomes the peer. Frames from any other address
    are dropped and counted in `foreign` while the peer is alive; once it has been silent for
    `takeover_after` wall seconds another sender may take its place (a restarted simulator or
    vehicle comes back from a new port).
    """

    takeover_after = 1.5

    def __init__(
        self,
        url: str,
        source_system: int = 255,
        source_component: int = 190,
        signing_key: bytes | None = None,
        tlog: TlogWriter | None = None,
    ):
        mode, host, port = parse_url(url)
        self.url = url
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        if mode == "udpin":
            self._sock.bind((host, port))
            self.peer: tuple[str, int] | None = None
        else:
            self._sock.bind(("127.0.0.1" if host.startswith("127.") else "0.0.0.0", 0))
            self.peer = (host, port)
        self._sock.setblocking(False)
        # signatures verified before any timestamp is kept (tetherkite.common.signing)
        self._mav = VerifyingMAVLink(None, srcSystem=source_system, srcComponent=source_component)
        self._mav.robust_parsing = True
        self.tlog = tlog
        self.bad_frames = 0
        self.foreign = 0
        self._peer_heard = -math.inf
        self.received = 0
        self.sent = 0
        if signing_key is not None:
            sig = self._mav.signing
            sig.secret_key = signing_key
            sig.link_id = 0
            sig.sign_outgoing = True
            sig.timestamp = signing_clock()
            # The vehicle signs its telemetry too; unsigned frames from it are not trusted.
            sig.allow_unsigned_callback = lambda _mav, _msgid: False

    def heard_ago(self) -> float:
        """Wall seconds since the peer's last valid frame (inf before the first)."""
        return time.monotonic() - self._peer_heard

    def fileno(self) -> int:
        return self._sock.fileno()

    @property
    def local_port(self) -> int:
        return self._sock.getsockname()[1]

    def poll(self) -> list[mavlink.MAVLink_message]:
        out: list[mavlink.MAVLink_message] = []
        while True:
            try:
                data, addr = self._sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:
                # ICMP port-unreachable from a peer that went away surfaces here on Linux.
                return out
            now = time.monotonic()
            if (
                self.peer is not None
                and addr != self.peer
                and now - self._peer_heard < self.takeover_after
            ):
                self.foreign += 1
                continue
            msgs = self._parse(data)
            if msgs:
                self.peer, self._peer_heard = addr, now
                out.extend(msgs)

    def _parse(self, data: bytes) -> list[mavlink.MAVLink_message]:
        try:
            msgs = self._mav.parse_datagram(data)  # a datagram stands alone: nothing carried over
        except Exception:  # hostile bytes: pymavlink raises several kinds
            self.bad_frames += 1
            return []
        good = []
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                self.bad_frames += 1
                continue
            good.append(m)
            self.received += 1
            if self.tlog is not None:
                self.tlog.write(m.get_msgbuf())
        return good

    def send(self, msg: mavlink.MAVLink_message) -> None:
        frame = msg.pack(self._mav)
        if self.tlog is not None:
            self.tlog.write(frame)
        if self.peer is None:
            return  # a udpin end cannot speak before its peer has
        try:
            self._sock.sendto(frame, self.peer)
            self.sent += 1
        except OSError:
            pass  # peer gone; the loop's telemetry timeout decides what that means

    def send_all(self, msgs: Iterable[mavlink.MAVLink_message]) -> None:
        for m in msgs:
            self.send(m)

    def close(self) -> None:
        self._sock.close()
