"""One MAVLink 2 endpoint over UDP: what every socket of ours shares, and nothing of its policy.

- :func:`parse_url` / :func:`parse_address`: ``udpin:HOST:PORT`` / ``udpout:HOST:PORT`` (mavutil's
  spelling) and ``HOST:PORT`` (or a bare ``PORT`` on loopback), errors naming the field;
- :func:`udp_socket`, :func:`read_datagram` (from tetherkite.common.transport): an IPv4 UDP
  socket, bound, non-blocking; the next waiting datagram, or None when nothing is waiting;
- :class:`MavlinkEndpoint`: one transport (a UDP socket, or a memory one of
  tetherkite.common.transport for runs in one process) and one pymavlink MAVLink 2 codec, signing
  optional (incoming signatures checked by tetherkite.common.signing's VerifyingMAVLink), each
  datagram parsed on its own (garbage counted, never raised), frames sent one a datagram or
  batched.

Who is answered, what must be signed and what is logged is the users' policy: the vehicle side
(tetherkite.autopilot.link), the ground client (tetherkite.mission.link), the test probe
(tests.helpers.probe). The impairment proxy (tetherkite.app.proxy) relays raw datagrams and
shares only the sockets, :func:`read_datagram` and the address parsing.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.common.signing import VerifyingMAVLink, signing_clock
from tetherkite.common.transport import (  # noqa: F401 - udp_socket, read_datagram: re-exported
    MAX_DATAGRAM,
    UDP,
    read_datagram,
    udp_socket,
)

LOOPBACK = "127.0.0.1"
# Batched datagrams stay under a typical Ethernet MTU so they are never fragmented on a real link.
MAX_BATCH_DATAGRAM = 1400

Address = tuple[str, int]


class LinkError(ValueError):
    """A link URL or address that cannot be used; the message names what was expected."""


def _port(text: str, field: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise LinkError(f"{field}: port must be an integer, got {text!r}") from None
    if not 0 <= port <= 65535:
        raise LinkError(f"{field}: port must be 0..65535, got {port}")
    return port


def parse_url(url: str) -> tuple[str, str, int]:
    """'udpin:127.0.0.1:14540' -> ('udpin', '127.0.0.1', 14540).

    ``udpin`` listens on HOST:PORT and answers whoever spoke; ``udpout`` sends to HOST:PORT first.
    """
    parts = url.split(":")
    if len(parts) != 3 or parts[0] not in ("udpin", "udpout"):
        raise LinkError(f"link url: expected udpin:HOST:PORT or udpout:HOST:PORT, got {url!r}")
    return parts[0], parts[1], _port(parts[2], "link url")


def parse_address(text: str, field: str = "address") -> Address:
    """'HOST:PORT' or 'PORT' (loopback) -> (host, port), with an error naming ``field``."""
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = LOOPBACK, text
    if not host:
        raise LinkError(f"{field}: expected HOST:PORT, got {text!r}")
    return host, _port(port_text, field)


def batch_datagrams(frames: Iterable[bytes], limit: int = MAX_BATCH_DATAGRAM) -> list[bytes]:
    """``frames`` joined in order into as few datagrams as fit under ``limit`` bytes (a frame
    longer than that goes alone). MAVLink over UDP may carry several frames in one datagram:
    every parser reads a byte stream."""
    out: list[bytes] = []
    group: list[bytes] = []
    size = 0
    for frame in frames:
        n = len(frame)
        if size and size + n > limit:
            out.append(b"".join(group))
            group = []
            size = 0
        group.append(frame)
        size += n
    if size:
        out.append(b"".join(group))
    return out


def _reset_parser(mav: mavlink2.MAVLink) -> None:
    """pymavlink's parser state back to "nothing read yet" (MAVLink.__init__'s values)."""
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = mavlink2.HEADER_LEN_V1 + 2
    mav.have_prefix_error = False


class MavlinkEndpoint:
    """A MAVLink 2 endpoint: one transport bound to (``host``, ``port``) on ``network`` (a
    non-blocking UDP socket unless a :class:`tetherkite.common.transport.MemoryNetwork` is
    given; ``sock`` is that socket, None in memory) and one pymavlink codec sending as
    ``sysid``/``compid``.

    With a 32-byte ``signing_key`` everything sent is signed (stream ``link_id``, timestamps
    from the wall clock) and an incoming frame without a good signature is kept only when
    ``allow_unsigned(msg_id)`` says so (by default never). Counters: ``datagrams`` read,
    ``bad_data`` (datagrams pymavlink chokes on and each BAD_DATA piece), ``send_errors``.

    ``self.mav.send(msg)`` packs a message (sequence number and signature added) and hands the
    frame to :meth:`write`, the user's send policy.
    """

    def __init__(
        self,
        host: str,
        port: int,
        sysid: int,
        compid: int,
        signing_key: bytes | None = None,
        link_id: int = 0,
        allow_unsigned: Callable[[int], bool] = lambda _msg_id: False,
        rcvbuf: int | None = None,
        network=UDP,
    ):
        self.transport = network.open(host, port, rcvbuf)
        self.sock = self.transport.sock
        self.mav = VerifyingMAVLink(self, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.datagrams = 0
        self.bad_data = 0
        self.send_errors = 0
        self.signed = signing_key is not None
        if signing_key is not None:
            s = self.mav.signing
            s.secret_key = signing_key
            s.link_id = link_id
            s.sign_outgoing = True
            s.timestamp = signing_clock()
            s.allow_unsigned_callback = lambda _mav, msg_id: allow_unsigned(msg_id)

    @property
    def local_address(self) -> Address:
        return self.transport.address

    def fileno(self) -> int:
        return self.transport.fileno()

    def read(self) -> tuple[bytes, Address] | None:
        """The next datagram waiting on this endpoint's transport and its source (None when
        none), counted in ``datagrams``."""
        got = self.transport.receive()
        if got is not None:
            self.datagrams += 1
        return got

    def parse(self, data: bytes) -> list[mavlink2.MAVLink_message]:
        """The good messages of one datagram; everything else is counted in ``bad_data``.

        pymavlink parses a byte stream: a frame cut short at the end of one datagram would stay in
        its buffer and swallow the first frames of the next datagram, so one hostile or truncated
        datagram could make the vehicle (or the ground client) lose the valid command after it.
        Over UDP each datagram stands alone: pymavlink's parser starts from a clean state on
        each one, and nothing is carried over."""
        _reset_parser(self.mav)
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - hostile bytes: pymavlink raises several kinds
            self.bad_data += 1
            return []
        finally:
            _reset_parser(self.mav)
        good = [m for m in msgs if m.get_type() != "BAD_DATA"]
        self.bad_data += len(msgs) - len(good)
        return good

    def parse_frames(self, data: bytes, wanted) -> tuple[list[mavlink2.MAVLink_message], list]:
        """(the good messages of one datagram whose ids are in ``wanted`` (all when None), the
        frames of all its good messages): :meth:`parse` for a reader that looks at those ids
        only and logs every good frame (what each message's ``get_msgbuf()`` holds)."""
        good = self.parse(data)
        frames = [m.get_msgbuf() for m in good]
        if wanted is not None:
            good = [m for m in good if m.get_msgId() in wanted]
        return good, frames

    def write(self, frame: bytes) -> None:
        """Where ``self.mav.send`` puts each packed frame: the user's send policy."""
        raise NotImplementedError

    def send_frame(self, frame: bytes, addr: Address) -> bool:
        """One datagram to ``addr``; False (counted in ``send_errors``) when the socket refuses:
        nobody listening (ICMP unreachable) or a full buffer is loss, as on any UDP link."""
        try:
            self.transport.send(frame, addr)
        except OSError:
            self.send_errors += 1
            return False
        return True

    def send_frames(self, frames: Iterable[bytes], addr: Address) -> None:
        """``frames`` to ``addr`` in as few datagrams as :func:`batch_datagrams` makes."""
        for datagram in batch_datagrams(frames):
            self.send_frame(datagram, addr)

    def close(self) -> None:
        self.transport.close()
