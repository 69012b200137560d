"""One MAVLink 2 link over UDP, PX4 SITL style.

The link owns a socket bound to an ephemeral port on ``bind`` (loopback unless asked), sends to
its destination port, and once somebody writes to the socket answers that address instead.
Parsing is robust: garbage becomes counted bad data, never an exception.

Signing (MAVLink 2, optional): with a 32-byte key the link signs what it sends, and unsigned or
wrongly signed messages that act on the vehicle (COMMAND_LONG, COMMAND_INT, SET_*, PARAM_SET)
are rejected and counted; other unsigned traffic (heartbeats, requests for data) passes, as
the MAVLink signing guide suggests. With a key the link answers only the source of a correctly
signed message: an unsigned heartbeat must not be able to redirect the telemetry.

Incoming signatures are checked by :class:`VerifyingMAVLink`, not by pymavlink 2.4.50's own
``check_signature``, which records a stream's timestamp before it has checked the signature (one
forged frame with timestamp 2^48 - 1 then locks the genuine sender out, and every forged stream
key is remembered).
"""

from __future__ import annotations

import socket
import struct

from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.common.signing import (  # noqa: F401 - re-exported for the vehicles' tests
    MAX_SIGNED_STREAMS,
    SIGNING_UNITS_PER_S,
    SIGNING_WINDOW,
    VerifyingMAVLink,
    signing_clock,
)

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


def parse_signing_key(text: str | None) -> bytes | None:
    """``--signing-key HEX``: 64 hex digits (32 bytes), or None for no signing."""
    if text is None or text == "":
        return None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise ValueError(f"signing-key: expected 64 hex digits, got {text!r}") from None
    if len(key) != 32:
        raise ValueError(f"signing-key: expected 32 bytes (64 hex digits), got {len(key)} bytes")
    return key


# Batched datagrams stay under a typical Ethernet MTU so they are never fragmented on a real link.
MAX_BATCH_DATAGRAM = 1400


class _SocketWriter:
    """The file object pymavlink writes packed messages to."""

    def __init__(self, link: UdpLink):
        self.link = link

    def write(self, buf: bytes) -> None:
        self.link.send_raw(buf)


class UdpLink:
    """A MAVLink 2 endpoint on one UDP socket."""

    def __init__(
        self,
        dest_port: int,
        sysid: int,
        compid: int = 1,
        bind: str = "127.0.0.1",
        dest_host: str = "127.0.0.1",
        signing_key: bytes | None = None,
        link_id: int = 0,
    ):
        if not 0 < int(dest_port) < 65536:
            raise ValueError(f"port: expected 1..65535, got {dest_port}")
        self.dest = (dest_host, int(dest_port))
        self.peer: tuple[str, int] | None = None
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((bind, 0))
        self.sock.setblocking(False)
        self.mav = VerifyingMAVLink(_SocketWriter(self), srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.bad_data = 0
        self.rejected_unsigned = 0
        self.send_errors = 0
        self.datagrams = 0
        self.signed = signing_key is not None
        self._batch: list[bytes] | None = None
        if signing_key is not None:
            s = self.mav.signing
            s.secret_key = signing_key
            s.link_id = link_id
            s.sign_outgoing = True
            s.timestamp = signing_clock()
            s.allow_unsigned_callback = self._allow_unsigned

    @property
    def local_address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def _allow_unsigned(self, _mav, msg_id: int) -> bool:
        if msg_id in SIGNED_ONLY:
            self.rejected_unsigned += 1
            return False
        return True

    def fileno(self) -> int:
        return self.sock.fileno()

    def send_raw(self, buf: bytes) -> None:
        if self._batch is not None:
            self._batch.append(bytes(buf))
            return
        self._sendto(buf)

    def _sendto(self, buf: bytes) -> None:
        try:
            self.sock.sendto(buf, self.peer or self.dest)
        except OSError:
            # nobody listening (ICMP unreachable) is normal for a UDP autopilot
            self.send_errors += 1

    def begin_batch(self) -> None:
        """Collect what is sent until :meth:`flush`, which sends it in as few datagrams as fit.

        MAVLink over UDP may carry several frames in one datagram (every parser reads a byte
        stream). The lockstep clock sends a tick's telemetry this way: one wake-up of the client
        per link and tick instead of one per message. Real time sends each frame at once."""
        if self._batch is None:
            self._batch = []

    def flush(self) -> None:
        frames, self._batch = self._batch, None
        buf = b""
        for frame in frames or ():
            if buf and len(buf) + len(frame) > MAX_BATCH_DATAGRAM:
                self._sendto(buf)
                buf = b""
            buf += frame
        if buf:
            self._sendto(buf)

    def send(self, msg) -> None:
        """Pack and send one pymavlink message object (sequence and signature added here).

        A value that cannot be packed (e.g. a float beyond float32) is counted, not raised: the
        simulation must not stop because one telemetry message is unsendable."""
        try:
            self.mav.send(msg)
        except (OverflowError, ValueError, TypeError, struct.error):
            self.send_errors += 1

    def receive(self, max_datagrams: int = 256) -> list:
        """Read waiting datagrams; return the good messages, counting everything else."""
        out = []
        for _ in range(max_datagrams):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                # e.g. ECONNREFUSED reported for an earlier send on Linux
                continue
            self.datagrams += 1
            try:
                msgs = self.mav.parse_datagram(data)
            except Exception:  # noqa: BLE001 - a hostile datagram must never escape
                self.bad_data += 1
                continue
            follow = False
            for m in msgs:
                if m.get_type() == "BAD_DATA":
                    self.bad_data += 1
                else:
                    # with a key only a proven signer may redirect the telemetry (PX4-like
                    # "answer whoever speaks" without one)
                    follow = follow or not self.signed or m.get_signed()
                    out.append(m)
            if follow:
                self.peer = addr
        return out

    def close(self) -> None:
        self.sock.close()
