"""MAVLink 2 signing on the vehicle's UDP link (issue 7 item 3, and the hardening of
docs/faults.md "Known faults"): unsigned and wrongly signed orders are refused; the signature
(spec: ``sha256(secret_key + header + payload + crc + link_id + timestamp)[:6]``) is verified
before any timestamp is compared or kept; timestamps may lie at most 60 s ahead of the link's
clock; the stream table holds real signers only and at most 256 of them; with a key the
telemetry follows only a correctly signed source.

Frames are signed here by an independent implementation of the spec formula (hashlib, not
pymavlink's signer) and sent over real loopback UDP sockets to a real ``UdpLink``.
"""

import hashlib
import select
import socket
import struct
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tetherkite.autopilot.link import UdpLink
from tetherkite.common.signing import MAX_SIGNED_STREAMS, SIGNING_WINDOW, parse_signing_key

pytestmark = pytest.mark.timeout(60)
KEY = bytes(range(32))
OTHER_KEY = bytes(32)
NOW = 35_000_000_000_000  # a fixed signing clock (10 us units, ~2026): runs are repeatable
ARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
GCS = (255, 190)  # the probe's / mission's source ids


class _Sink:
    def write(self, _b):
        pass


def _heartbeat():
    return mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)


def _arm():
    return mavlink2.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)


def sign_frame(msg, key=KEY, src=GCS, link_id=0, timestamp=NOW, seq=0) -> bytes:
    """``msg`` as a signed MAVLink 2 frame, signed by the spec's formula, independently of
    pymavlink's signer: set the signed flag, redo the CRC over the new header, then
    ``sha256(key + header + payload + crc + link_id + timestamp)[:6]``."""
    mav = mavlink2.MAVLink(_Sink(), srcSystem=src[0], srcComponent=src[1])
    mav.seq = seq
    frame = bytearray(msg.pack(mav))
    frame[2] |= mavlink2.MAVLINK_IFLAG_SIGNED
    body = frame[:-2]
    crc = mavlink2.x25crc(body[1:])
    crc.accumulate(struct.pack("B", msg.crc_extra))
    block = bytes(body) + struct.pack("<H", crc.crc) + bytes([link_id])
    block += timestamp.to_bytes(6, "little")
    return block + hashlib.sha256(key + block).digest()[:6]


class Rig:
    """A signed (or plain) vehicle link and ground-side sockets that write to it."""

    def __init__(self, key: bytes | None = KEY):
        self.sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the telemetry port
        self.sink.bind(("127.0.0.1", 0))
        self.link = UdpLink(self.sink.getsockname()[1], 1, 1, signing_key=key)
        if key is not None:
            self.link.mav.clock = lambda: NOW
            self.link.mav.signing.timestamp = NOW
        self.sockets = [self.sink]

    def ground_socket(self) -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        self.sockets.append(s)
        return s

    def exchange(self, frames, sock=None) -> list:
        """Send ``frames`` (one datagram each) from ``sock`` and return what the link accepts,
        after it has read every one of them."""
        sock = sock or self.sink
        target = self.link.datagrams + len(frames)
        for f in frames:
            sock.sendto(f, self.link.local_address)
        out, deadline = [], time.monotonic() + 2.0
        while self.link.datagrams < target and time.monotonic() < deadline:
            select.select([self.link.sock], [], [], 0.05)
            out += self.link.receive(max_datagrams=len(frames))
        assert self.link.datagrams == target, "the link did not read every datagram"
        return out

    def heard_by(self) -> list[socket.socket]:
        """Which of the ground sockets receive the link's next heartbeat."""
        self.link.send(_heartbeat())
        ready, _, _ = select.select(self.sockets, [], [], 0.3)
        for s in ready:
            s.recv(65535)
        return ready

    def close(self):
        self.link.close()
        for s in self.sockets:
            s.close()


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def _accepted_arms(msgs) -> int:
    return sum(m.get_type() == "COMMAND_LONG" and m.get_signed() for m in msgs)


def test_spec_signature_accepted_and_any_flipped_bit_refused(rig):
    good = sign_frame(_arm())
    assert _accepted_arms(rig.exchange([good])) == 1
    assert rig.link.mav.signing.stream_timestamps == {(0, *GCS): NOW}
    rejected = rig.link.rejected_unsigned
    # a bit flipped in the signature, in the timestamp or link id (CRC still good), or a key
    # that is not ours: each is refused and the command never reaches the vehicle
    later = [sign_frame(_arm(), timestamp=NOW + 1 + i, seq=i) for i in range(3)]
    bad = [bytearray(f) for f in later]
    bad[0][-1] ^= 0x01
    bad[1][-12] ^= 0x80
    bad[2][-13] ^= 0x01
    wrong_key = sign_frame(_arm(), key=OTHER_KEY, timestamp=NOW + 10)
    assert _accepted_arms(rig.exchange([bytes(b) for b in bad] + [wrong_key])) == 0
    assert rig.link.rejected_unsigned - rejected == 4
    assert rig.link.mav.signing.badsig_count == 4
    # none of them moved the stream's timestamp: the genuine frames behind them still pass
    assert rig.link.mav.signing.stream_timestamps == {(0, *GCS): NOW}
    assert _accepted_arms(rig.exchange(later)) == 3


def test_forged_max_timestamp_does_not_lock_out_the_signed_client(rig):
    assert _accepted_arms(rig.exchange([sign_frame(_arm())])) == 1
    forged = bytearray(sign_frame(_heartbeat(), timestamp=2**48 - 1))
    forged[-6:] = b"\x00" * 6  # the attacker has no key: signature garbage
    rig.exchange([bytes(forged)])
    assert rig.link.mav.signing.stream_timestamps[(0, *GCS)] == NOW, "forged timestamp kept"
    assert _accepted_arms(rig.exchange([sign_frame(_arm(), timestamp=NOW + 1)])) == 1
    # positive control: a genuine frame does move the stream's timestamp, and the check sees it
    assert rig.link.mav.signing.stream_timestamps[(0, *GCS)] == NOW + 1


def test_timestamps_at_most_60_s_ahead_of_the_link_clock(rig):
    # a genuinely signed but absurd timestamp (2^48 - 1, or 60 s + 10 us ahead) is refused and
    # not remembered, so it cannot make the genuine stream look like a replay
    absurd = [
        sign_frame(_arm(), timestamp=2**48 - 1),
        sign_frame(_arm(), timestamp=NOW + SIGNING_WINDOW + 1, seq=1),
    ]
    assert _accepted_arms(rig.exchange(absurd)) == 0
    assert rig.link.mav.future_timestamps == 2
    assert rig.link.mav.signing.stream_timestamps == {}
    assert rig.link.mav.signing.timestamp == NOW  # our own outgoing stamps were not dragged on
    assert _accepted_arms(rig.exchange([sign_frame(_arm())])) == 1
    # exactly 60 s ahead is still inside the spec's window
    edge = sign_frame(_arm(), timestamp=NOW + SIGNING_WINDOW, seq=2)
    assert _accepted_arms(rig.exchange([edge])) == 1
    assert rig.link.mav.signing.timestamp == NOW + SIGNING_WINDOW


def test_replays_and_stale_new_streams_are_refused(rig):
    first = sign_frame(_arm(), timestamp=NOW + 5)
    assert _accepted_arms(rig.exchange([first, first])) == 1  # the copy is a replay
    older = sign_frame(_arm(), timestamp=NOW + 4, seq=1)
    assert _accepted_arms(rig.exchange([older])) == 0
    assert rig.link.mav.replays == 2
    # a stream never heard before may start at most 60 s behind the link's timestamp
    stale = sign_frame(_arm(), src=(254, 1), timestamp=NOW + 5 - SIGNING_WINDOW - 1)
    fresh = sign_frame(_arm(), src=(253, 1), timestamp=NOW + 5 - SIGNING_WINDOW)
    assert _accepted_arms(rig.exchange([stale])) == 0
    assert _accepted_arms(rig.exchange([fresh])) == 1
    assert set(rig.link.mav.signing.stream_timestamps) == {(0, *GCS), (0, 253, 1)}


def test_stream_table_holds_only_signers_and_at_most_256(rig):
    forged = []
    for i in range(3000):
        f = bytearray(sign_frame(_heartbeat(), src=(i % 256, i // 256), link_id=7))
        f[-6:] = (i * 2654435761 % 2**48).to_bytes(6, "little")  # not the key's signature
        forged.append(bytes(f))
    for k in range(0, len(forged), 200):
        rig.exchange(forged[k : k + 200])
    table = rig.link.mav.signing.stream_timestamps
    assert len(table) == 0, f"{len(table)} stream keys kept from forged frames"
    assert rig.link.mav.signing.badsig_count == 3000
    # 300 genuine signers: the table stops at 256, the least recently heard going first, and a
    # stream heard again counts as recent
    signers = [(1 + i // 200, 1 + i % 200) for i in range(300)]
    frames = [sign_frame(_heartbeat(), src=s, timestamp=NOW + i) for i, s in enumerate(signers)]
    rig.exchange(frames[:100])
    rig.exchange([sign_frame(_heartbeat(), src=signers[0], timestamp=NOW + 1000)])
    rig.exchange(frames[100:])
    assert len(table) == MAX_SIGNED_STREAMS == 256
    kept = {s[1:] for s in table}
    assert signers[0] in kept
    assert not kept & set(signers[1:45])
    assert set(signers[45:]) <= kept


def test_with_a_key_only_a_signed_source_takes_the_telemetry(rig):
    assert rig.heard_by() == [rig.sink]  # before anyone speaks: the destination port
    stranger, client = rig.ground_socket(), rig.ground_socket()
    hb = _heartbeat()
    assert len(rig.exchange([hb.pack(mavlink2.MAVLink(_Sink(), 255, 190))], stranger)) == 1
    wrong = sign_frame(_heartbeat(), key=OTHER_KEY)
    assert len(rig.exchange([wrong], stranger)) == 1  # a heartbeat may pass unsigned...
    assert rig.heard_by() == [rig.sink]  # ...but does not redirect the telemetry
    assert _accepted_arms(rig.exchange([sign_frame(_arm())], client)) == 1
    assert rig.heard_by() == [client]
    rig.exchange([hb.pack(mavlink2.MAVLink(_Sink(), 255, 190))], stranger)
    assert rig.heard_by() == [client]


def test_without_a_key_the_link_answers_whoever_speaks():
    r = Rig(key=None)
    try:
        other = r.ground_socket()
        assert len(r.exchange([_heartbeat().pack(mavlink2.MAVLink(_Sink(), 255, 190))], other))
        assert r.heard_by() == [other]  # PX4 SITL behaviour, unchanged
    finally:
        r.close()


def test_signed_link_rejects_unsigned_and_wrongly_signed_commands(sim_rig):
    from tetherkite.sim.params import WorldParams

    with pytest.raises(ValueError, match="--signing-key: expected 64 hex digits"):
        parse_signing_key("abcd")
    assert parse_signing_key(KEY.hex()) == KEY
    plain, wrong = sim_rig.probe(), sim_rig.probe(signing_key=bytes(32))
    signed = sim_rig.probe(signing_key=KEY)
    sim = sim_rig.simulator(
        WorldParams(),
        drone_ports=(plain.port, wrong.port),
        rover_ports=(sim_rig.probe().port, sim_rig.probe().port),
        signing_key=KEY,
    )
    sim.drone_mavlink.add_link(signed.port, link_id=2)
    sim_rig.start(sim)
    for p in (plain, wrong, signed):
        assert p.wait("HEARTBEAT", 3.0) is not None  # telemetry still flows to everyone
    arm = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
    assert plain.command(1, arm, 1, timeout=1.0) is None
    assert wrong.command(1, arm, 1, timeout=1.0) is None
    assert not sim.drone.commander.armed
    assert sum(lk.rejected_unsigned for lk in sim.drone_mavlink.links) >= 2
    # the signed probe read nothing while the others waited: its socket's buffer (the kernel's
    # default holds ~270 one-frame datagrams, under 2 s of telemetry) is full, and a datagram
    # that meets a full buffer is dropped, the COMMAND_ACK too; so it is read empty first
    signed.recv(0.2)
    ack = signed.command(1, arm, 1)
    assert ack is not None and ack.result == 0 and sim.drone.commander.armed
