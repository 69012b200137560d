"""MAVLink 2 signing for both ends of a link: the key, and a signature check that verifies before
it remembers.

pymavlink 2.4.50's own ``check_signature`` records a stream's timestamp before it has checked the
signature: one forged frame carrying a genuine sender's (link id, sysid, compid) and timestamp
2^48 - 1 then makes every later genuine frame look like a replay, and every forged stream key is
remembered. Every endpoint (tetherkite.common.endpoint: the vehicles', the ground client's, the
test probe's) parses with :class:`VerifyingMAVLink` instead.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import string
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


class SigningKeyError(ValueError):
    """A signing key that is not 64 hex digits; the message names the option."""


def parse_signing_key(text: str | None) -> bytes | None:
    """``--signing-key HEX``: the 32-byte MAVLink 2 secret from 64 hex digits, None for none.

    The key itself is never echoed in the error: a mistyped secret is still nearly the secret."""
    if text is None:
        return None
    if len(text) != 64:
        got = f"{len(text)} characters"
    elif not all(c in string.hexdigits for c in text):
        got = "a character that is not a hex digit"
    else:
        return bytes.fromhex(text)
    raise SigningKeyError(f"--signing-key: expected 64 hex digits (a 32-byte secret), got {got}")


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
