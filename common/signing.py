"""MAVLink 2 signature checking that verifies before it remembers (both ends of a link).

pymavlink 2.4.50's own ``check_signature`` records a stream's timestamp before it has checked the
signature: one forged frame carrying a genuine sender's (link id, sysid, compid) and timestamp
2^48 - 1 then makes every later genuine frame look like a replay, and every forged stream key is
remembered. The vehicles' links (``autopilot.link``) and the ground client's (``mission.link``)
both parse with :class:`VerifyingMAVLink` instead; it lives here, outside both, because the
ground client must not import the vehicle firmware.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import time
from collections.abc import Callable

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

# signing timestamps count 10 us units since 2015-01-01 (MAVLink spec)
_SIGNING_EPOCH = 1420070400
SIGNING_UNITS_PER_S = 100_000
# The signing spec's one-minute window, in 10 us units: a new stream may start this far behind
# the link's timestamp, and no timestamp may lie further than this ahead of the link's clock.
SIGNING_WINDOW = 60 * SIGNING_UNITS_PER_S
# Streams remembered per link; only correctly signed frames create one, so this is a backstop.
MAX_SIGNED_STREAMS = 256
# signature block: link_id (1), timestamp (6, little endian), signature (6)
_SIG_LEN = 6


def signing_clock() -> int:
    """Wall clock in MAVLink signing units (10 us since 2015-01-01 00:00 UTC)."""
    return int((time.time() - _SIGNING_EPOCH) * SIGNING_UNITS_PER_S)


class VerifyingMAVLink(mavlink2.MAVLink):
    """pymavlink's MAVLink 2 parser with a signature check that verifies before it remembers.

    MAVLink 2 signing spec: ``signature = sha256(secret_key + header + payload + crc + link_id +
    timestamp)[:6]``. Only after the signature matches are the timestamp rules applied, per
    stream ``(link_id, sysid, compid)``:

    - not more than :data:`SIGNING_WINDOW` (60 s) ahead of the link's own clock, so that even a
      correctly signed but absurd timestamp cannot make every later frame of its stream a replay;
    - a known stream's timestamp must grow (replay protection);
    - a new stream may start at most 60 s behind the link's signing timestamp.

    Only frames that pass all of this are remembered, so the stream table holds real signers
    only; it is capped at ``max_streams`` anyway, the least recently heard stream going first.
    """

    max_streams = MAX_SIGNED_STREAMS

    def __init__(self, *args, clock: Callable[[], int] = signing_clock, **kwargs):
        super().__init__(*args, **kwargs)
        self.clock = clock
        self.future_timestamps = 0
        self.replays = 0

    def parse_datagram(self, data: bytes) -> list:
        """Every frame of one UDP datagram, parsed from a clean parser state.

        pymavlink parses a byte stream: a frame cut short at the end of one datagram would stay in
        its buffer and swallow the first frames of the next datagram, so one hostile or truncated
        datagram could make the vehicle (or the ground client) lose the valid command after it.
        Over UDP each datagram stands alone, so nothing is carried over."""
        self._reset_parser()
        try:
            return self.parse_buffer(data) or []
        finally:
            self._reset_parser()

    def _reset_parser(self) -> None:
        self.buf = bytearray()
        self.buf_index = 0
        self.expected_length = mavlink2.HEADER_LEN_V1 + 2
        self.have_prefix_error = False

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        s = self.signing
        digest = hashlib.sha256(s.secret_key)
        digest.update(msgbuf[:-_SIG_LEN])
        # constant time, so the comparison leaks nothing about how many bytes matched
        if not hmac.compare_digest(digest.digest()[:_SIG_LEN], msgbuf[-_SIG_LEN:]):
            return False
        timestamp = int.from_bytes(msgbuf[-12:-6], "little")
        if timestamp > self.clock() + SIGNING_WINDOW:
            self.future_timestamps += 1
            return False
        stream = (msgbuf[-13], srcSystem, srcComponent)
        table = s.stream_timestamps
        last = table.pop(stream, None)
        if last is not None and timestamp <= last:
            table[stream] = last  # keep it, now as the most recently heard
            self.replays += 1
            return False
        if last is None and timestamp + SIGNING_WINDOW < s.timestamp:
            self.replays += 1
            return False
        table[stream] = timestamp
        if len(table) > self.max_streams:
            del table[next(iter(table))]  # dicts keep insertion order: the first is the oldest
        # what we send next is stamped no earlier than anything accepted (spec)
        s.timestamp = max(s.timestamp, timestamp)
        return True
