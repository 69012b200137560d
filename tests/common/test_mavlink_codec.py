"""tetherkite.common.mavlink_codec against pymavlink 2.4.50, its reference: the same frames, the
same message objects, the same counters, for every message of the common dialect (which holds
every message the simulator, the ground client, MAVSDK and MAVProxy exchange with us), and
every datagram that is not clean MAVLink 2 left to pymavlink exactly as before."""

from __future__ import annotations

import inspect
import math
import random
import struct

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.common.test_fuzz_frames import MESSAGE_CLASSES, bulk_inputs, crc_of, field_specs
from tetherkite.common import mavlink_codec
from tetherkite.common.endpoint import MavlinkEndpoint, batch_datagrams
from tetherkite.common.signing import VerifyingMAVLink
from tetherkite.common.transport import MemoryNetwork

# what our simulator and client build by class (autopilot/, mission/, common/); the test runs
# every class of the dialect, these by name so that a rename in pymavlink fails here first
OURS = (
    "HEARTBEAT SYS_STATUS SYSTEM_TIME PARAM_REQUEST_READ PARAM_VALUE GPS_RAW_INT ATTITUDE "
    "ATTITUDE_QUATERNION LOCAL_POSITION_NED GLOBAL_POSITION_INT MISSION_COUNT VFR_HUD "
    "COMMAND_LONG COMMAND_ACK SET_ATTITUDE_TARGET ATTITUDE_TARGET SET_POSITION_TARGET_LOCAL_NED "
    "TIMESYNC ALTITUDE EXTENDED_SYS_STATE HOME_POSITION MESSAGE_INTERVAL BATTERY_STATUS "
    "AUTOPILOT_VERSION STATUSTEXT DEBUG_VECT WINCH_STATUS"
).split()
_INT = {
    "uint8_t": (0, 2**8 - 1),
    "int8_t": (-(2**7), 2**7 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint64_t": (0, 2**64 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
}
_F32_MAX = struct.unpack("<f", b"\xff\xff\x7f\x7f")[0]
_SPECIAL_FLOATS = (math.nan, math.inf, -math.inf, -0.0, 1.4e-45, -_F32_MAX, _F32_MAX)


class _Record:
    """A MAVLink 'file' keeping what was written."""

    def __init__(self):
        self.frames: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.frames.append(buf)


def _mav(sysid: int = 1, compid: int = 1, seq: int = 0):
    mav = mavlink2.MAVLink(_Record(), srcSystem=sysid, srcComponent=compid)
    mav.robust_parsing = True
    mav.seq = seq
    return mav


def _scalar(rng: random.Random, ftype: str, profile: str):
    if ftype in ("float", "double"):
        if profile == "zeros":
            return 0.0
        if profile == "extremes":
            return rng.choice(_SPECIAL_FLOATS)
        # raw bit patterns: NaNs (with payloads), infinities, denormals as often as numbers
        fmt, size = ("<f", 4) if ftype == "float" else ("<d", 8)
        return struct.unpack(fmt, rng.getrandbits(8 * size).to_bytes(size, "little"))[0]
    lo, hi = _INT[ftype]
    if profile == "zeros":
        return 0
    if profile == "extremes":
        return rng.choice((lo, hi, 0))
    return rng.randint(lo, hi)


def _value(rng: random.Random, ftype: str, length: int, profile: str):
    if ftype == "char":
        if profile == "zeros":
            return b""
        if profile == "extremes":  # full length, no terminator, bytes that are not ASCII
            return bytes(rng.choice((0x41, 0xFF, 0x80)) for _ in range(length))
        # any bytes, NULs inside and non-ASCII included, up to the full length
        return bytes(rng.getrandbits(8) for _ in range(rng.randint(0, length)))
    if length:
        return [_scalar(rng, ftype, profile) for _ in range(length)]
    return _scalar(rng, ftype, profile)


def _args(rng: random.Random, cls, profile: str) -> list:
    values = [_value(rng, t, n, profile) for t, n in field_specs(cls)]
    if profile == "no_extensions":  # a sender of the base message: the extensions' defaults
        params = list(inspect.signature(cls.__init__).parameters.values())[1:]
        values = [v for v, p in zip(values, params, strict=True) if p.default is p.empty]
    return values


PROFILES = ("zeros", "random", "random", "random", "extremes", "no_extensions")


def _same(a, b) -> bool:
    """Equal and of the same type, NaN equal to NaN and -0.0 told from 0.0 (float bits)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        return struct.pack("<d", a) == struct.pack("<d", b) or (math.isnan(a) and math.isnan(b))
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, mavlink2.MAVLink_header):
        return _same_object(a, b)
    return a == b


def _same_object(a, b) -> bool:
    """Same class and the same attributes, created in the same order, with the same values."""
    va, vb = vars(a), vars(b)
    return type(a) is type(b) and list(va) == list(vb) and all(_same(va[k], vb[k]) for k in va)


def _pymavlink_parse(mav, data: bytes) -> tuple[list, int]:
    """What MavlinkEndpoint.parse did before the fast codec: a reset pymavlink parser over the
    whole datagram, (good messages, bad-data count)."""

    def reset():
        mav.buf, mav.buf_index = bytearray(), 0
        mav.expected_length, mav.have_prefix_error = mavlink2.HEADER_LEN_V1 + 2, False

    reset()
    try:
        msgs = mav.parse_buffer(data) or []
    except Exception:  # noqa: BLE001 - as the endpoint does
        return [], 1
    finally:
        reset()
    good = [m for m in msgs if m.get_type() != "BAD_DATA"]
    return good, len(msgs) - len(good)


def _counters(mav) -> tuple:
    s = mav.signing
    return (
        mav.total_packets_received,
        mav.total_bytes_received,
        mav.total_receive_errors,
        s.sig_count,
        s.goodsig_count,
        s.badsig_count,
        s.unsigned_count,
        s.reject_count,
    )


# -- encoding --------------------------------------------------------------------------------------


def test_our_messages_are_in_the_dialect_the_codec_is_built_from():
    names = {c.msgname for c in MESSAGE_CLASSES}
    assert set(OURS) <= names
    assert len(MESSAGE_CLASSES) == len(mavlink2.mavlink_map) > 200


@pytest.mark.parametrize("cls", MESSAGE_CLASSES, ids=lambda c: c.msgname)
def test_every_message_packs_to_pymavlinks_bytes_and_object_state(cls):
    rng = random.Random(cls.id)
    for i, profile in enumerate(PROFILES):
        args = _args(rng, cls, profile)
        ref, ours = cls(*args), cls(*args)
        sysid, compid, seq = rng.randrange(256), rng.randrange(256), (cls.id + 37 * i) % 256
        want = ref.pack(_mav(sysid, compid, seq))
        got = mavlink_codec.pack(ours, _mav(sysid, compid, seq))
        assert type(got) is bytes and got == want, (profile, args)
        assert _same_object(ours, ref), profile
    if cls.msgname in OURS:  # ... and the zeros profile really was truncated to one byte
        zero = cls(*_args(rng, cls, "zeros"))
        assert len(mavlink_codec.pack(zero, _mav())) == 13


def test_send_writes_counts_and_moves_the_sequence_on_as_mav_send():
    rng = np.random.default_rng(5)
    pyrng = random.Random(5)
    ref, ours = _mav(7, 9, 250), _mav(7, 9, 250)
    for _ in range(300):  # past a sequence wrap
        cls = MESSAGE_CLASSES[int(rng.integers(len(MESSAGE_CLASSES)))]
        args = _args(pyrng, cls, "random")
        ref.send(cls(*args))
        mavlink_codec.send(ours, cls(*args))
    assert ours.file.frames == ref.file.frames
    assert (ours.seq, ours.total_packets_sent, ours.total_bytes_sent) == (
        ref.seq,
        ref.total_packets_sent,
        ref.total_bytes_sent,
    )


def _signing_pair():
    """Two links signing alike (key, link id 3, one timestamp): pymavlink's and ours."""
    ref, ours = _mav(1, 1), _mav(1, 1)
    for mav in (ref, ours):
        s = mav.signing
        s.secret_key, s.sign_outgoing, s.link_id, s.timestamp = bytes(range(32)), True, 3, 123456789
    return ref, ours


def test_a_signing_link_sends_pymavlinks_signed_frames():
    ref, ours = _signing_pair()
    for i in range(5):
        msg = mavlink2.MAVLink_attitude_message(i, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0)
        ref.send(msg)
        mavlink_codec.send(ours, mavlink2.MAVLink_attitude_message(i, 0.1, 0.2, 0.3, 0, 0, 0))
    assert ours.file.frames == ref.file.frames
    assert all(f[2] & mavlink2.MAVLINK_IFLAG_SIGNED and len(f) > 13 + 12 for f in ours.file.frames)
    assert ours.signing.timestamp == ref.signing.timestamp == 123456794


def test_an_unpackable_value_raises_as_pymavlink_and_leaves_message_and_link_alone():
    ref_mav, ours_mav = _mav(), _mav()
    too_big = 1e39  # beyond float32
    ref = mavlink2.MAVLink_attitude_message(1, too_big, 0, 0, 0, 0, 0)
    ours = mavlink2.MAVLink_attitude_message(1, too_big, 0, 0, 0, 0, 0)
    with pytest.raises(OverflowError):
        ref_mav.send(ref)
    with pytest.raises(OverflowError):
        mavlink_codec.send(ours_mav, ours)
    assert _same_object(ours, ref) and ours.get_msgbuf() == bytearray()
    assert (ours_mav.seq, ours_mav.total_packets_sent, ours_mav.file.frames) == (0, 0, [])
    short = mavlink2.MAVLink_attitude_quaternion_message(1, 1, 0, 0, 0, 0, 0, 0, [0.0])
    with pytest.raises(IndexError):  # a short array fails as pymavlink's indexing fails
        mavlink_codec.pack(short, ours_mav)


@pytest.mark.parametrize("cls", MESSAGE_CLASSES, ids=lambda c: c.msgname)
def test_send_fields_writes_mav_sends_frames_without_the_message_object(cls):
    rng = random.Random(cls.id + 1)
    ref, ours = _mav(3, 4, 254), _mav(3, 4, 254)
    for profile in PROFILES * 2:  # past a sequence wrap; extension fields left out too
        args = _args(rng, cls, profile)
        ref.send(cls(*args))
        mavlink_codec.send_fields(ours, cls, args)
    assert ours.file.frames == ref.file.frames
    assert all(type(f) is bytes for f in ours.file.frames)
    assert (ours.seq, ours.total_packets_sent, ours.total_bytes_sent) == (
        ref.seq,
        ref.total_packets_sent,
        ref.total_bytes_sent,
    )


def test_send_fields_on_a_signing_link_or_with_a_callback_sends_pymavlinks_frames():
    ref, ours = _signing_pair()
    for i in range(3):
        fields = (i, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0)
        ref.send(mavlink2.MAVLink_attitude_message(*fields))
        mavlink_codec.send_fields(ours, mavlink2.MAVLink_attitude_message, fields)
    assert ours.file.frames == ref.file.frames and ours.signing.timestamp == 123456792
    seen = []
    cb = _mav()
    cb.set_send_callback(lambda m: seen.append(m))
    mavlink_codec.send_fields(cb, mavlink2.MAVLink_heartbeat_message, (2, 12, 0, 0, 3, 3))
    assert [m.get_type() for m in seen] == ["HEARTBEAT"] and len(cb.file.frames) == 1
    assert seen[0].get_msgbuf() == cb.file.frames[0]


def test_send_fields_raises_as_pymavlink_and_leaves_the_link_alone():
    mav = _mav()
    with pytest.raises(OverflowError):  # beyond float32
        mavlink_codec.send_fields(mav, mavlink2.MAVLink_attitude_message, (1, 1e39, 0, 0, 0, 0, 0))
    with pytest.raises(struct.error):  # beyond uint32
        mavlink_codec.send_fields(mav, mavlink2.MAVLink_system_time_message, (0, 2**32))
    with pytest.raises(IndexError):  # a short array fails as pymavlink's indexing fails
        mavlink_codec.send_fields(
            mav, mavlink2.MAVLink_attitude_quaternion_message, (1, 1, 0, 0, 0, 0, 0, 0, [0.0])
        )
    with pytest.raises(TypeError):  # a missing argument, as the constructor refuses it
        mavlink_codec.send_fields(mav, mavlink2.MAVLink_attitude_message, (1, 0.0))
    assert (mav.seq, mav.total_packets_sent, mav.total_bytes_sent, mav.file.frames) == (
        0,
        0,
        0,
        [],
    )


def test_a_message_class_of_someone_elses_goes_through_its_own_pack():
    class Custom(mavlink2.MAVLink_heartbeat_message):
        def pack(self, mav, force_mavlink1=False):
            return b"custom"

    assert mavlink_codec.pack(Custom(2, 12, 0, 0, 3, 3), _mav()) == b"custom"
    mav = _mav()
    mavlink_codec.send_fields(mav, Custom, (2, 12, 0, 0, 3, 3))
    assert mav.file.frames == [b"custom"] and mav.seq == 1


# -- decoding clean datagrams ----------------------------------------------------------------------


def _reframe(frame: bytes, payload: bytes, crc_extra: int) -> bytes:
    """``frame`` with its payload replaced (length byte and CRC made right again)."""
    body = frame[:1] + bytes([len(payload)]) + frame[2:10] + payload
    return body + struct.pack("<H", crc_of(body, crc_extra))


def _clean_frames(seed: int, n: int) -> list[bytes]:
    """n valid unsigned MAVLink 2 frames of random messages of the whole dialect: as pymavlink
    packs them, some cut shorter than the zero truncation (a sender without the extensions, or
    one that drops any tail: the receiver zero-fills), some longer than this dialect knows (a
    newer dialect's extensions: the receiver ignores the rest)."""
    rng = random.Random(seed)
    out = []
    for i in range(n):
        cls = MESSAGE_CLASSES[rng.randrange(len(MESSAGE_CLASSES))]
        msg = cls(*_args(rng, cls, rng.choice(PROFILES)))
        frame = msg.pack(_mav(rng.randrange(256), rng.randrange(256), i % 256))
        payload = frame[10:-2]
        u = rng.random()
        if u < 0.15:
            frame = _reframe(frame, payload[: rng.randint(0, len(payload))], cls.crc_extra)
        elif u < 0.25 and len(payload) < 255:
            extra = bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 255 - len(payload))))
            frame = _reframe(frame, payload + extra, cls.crc_extra)
        out.append(frame)
    return out


def test_clean_datagrams_decode_to_pymavlinks_messages():
    frames = _clean_frames(21, 3000)
    ref_mav, ours_mav = _mav(), _mav()
    decoded = 0
    for limit in (1, 300, 1400):  # one frame a datagram, a few, as many as fit
        for data in batch_datagrams(frames, limit):
            want, bad = _pymavlink_parse(ref_mav, data)
            got = mavlink_codec.parse_datagram(ours_mav, data)
            assert bad == 0 and got is not None  # clean: the fast path took it
            assert len(got) == len(want)
            for g, w in zip(got, want, strict=True):
                assert _same_object(g, w), w
                assert g.get_signed() is False and g.get_link_id() is None
                assert (g.get_type(), g.get_msgId(), g.get_seq(), g.get_crc()) == (
                    w.get_type(),
                    w.get_msgId(),
                    w.get_seq(),
                    w.get_crc(),
                )
                # decoded messages pack again (a relay) to pymavlink's bytes
                assert mavlink_codec.pack(g, _mav(4, 5, 6)) == w.pack(_mav(4, 5, 6))
            decoded += len(got)
    assert decoded == 3 * len(frames)
    assert _counters(ours_mav) == _counters(ref_mav)


def test_nan_and_strings_decode_as_pymavlink_gives_them():
    mav = _mav()
    nan = struct.unpack("<f", b"\x01\x00\xc0\x7f")[0]  # a NaN with a payload
    frames = [
        mavlink2.MAVLink_param_value_message(b"MPC_THR_HOVER", nan, 9, 1, 0).pack(mav),
        mavlink2.MAVLink_statustext_message(6, b"\xffok\x00hidden").pack(mav),
        mavlink2.MAVLink_param_value_message(b"X" * 16, 0.5, 9, 1, 0).pack(mav),
    ]
    got = mavlink_codec.parse_datagram(_mav(), b"".join(frames))
    want, _ = _pymavlink_parse(_mav(), b"".join(frames))
    assert all(_same_object(g, w) for g, w in zip(got, want, strict=True))
    assert math.isnan(got[0].param_value) and got[0].param_id == "MPC_THR_HOVER"
    assert got[1].text == "\ufffdok" and got[1]._text_raw == b"\xffok\x00hidden"
    assert got[2].param_id == "X" * 16


# -- everything else stays pymavlink's -------------------------------------------------------------


class _Endpoint(MavlinkEndpoint):
    def write(self, frame: bytes) -> None:
        pass


def _hostile_datagrams() -> list[bytes]:
    """The fuzz campaign's datagrams (truncated, bad CRC, bad length, signed garbage, unknown
    flags, MAVLink 1, doubled, garbage tails, random bytes), each also behind and before a clean
    frame, and clean frames of unknown ids, signed frames and cut frames."""
    rng = np.random.default_rng(31)
    clean = _clean_frames(32, 50)
    out = []
    for i, data in enumerate(bulk_inputs(rng, 1500)):
        c = clean[i % len(clean)]
        out += [data, c + data, data + c]
    unknown = bytes([0xFD, 1, 0, 0, 0, 1, 1, 0x0F, 0x27, 0, 7])  # id 9999, no such message
    out.append(unknown + struct.pack("<H", crc_of(unknown, 0)) + clean[0])
    signer = _mav()
    signer.signing.secret_key, signer.signing.sign_outgoing = bytes(32), True
    signed = mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(signer)
    out += [signed, clean[1] + signed, signed + clean[2]]
    out += [c[:k] for c in clean[:5] for k in range(len(c))]
    out += [clean[3] + c[:k] for c in clean[:5] for k in range(1, len(c))]
    return out


@pytest.mark.parametrize("key", [None, bytes(range(32))], ids=["unsigned", "signed-link"])
def test_hostile_datagrams_give_the_same_messages_and_bad_data_counts_as_before(key):
    ep = _Endpoint("127.0.0.1", 0, 1, 1, signing_key=key, network=MemoryNetwork())
    ref = VerifyingMAVLink(_Record(), srcSystem=1, srcComponent=1)
    ref.robust_parsing = True
    if key is not None:
        ep.mav.signing.timestamp = 0
        s = ref.signing
        s.secret_key, s.link_id, s.sign_outgoing, s.timestamp = key, 0, True, 0
        s.allow_unsigned_callback = lambda _mav, _msg_id: False
    bad = fast = 0
    try:
        for data in _hostile_datagrams():
            fast += mavlink_codec.parse_datagram(_mav(), data) is not None
            want, want_bad = _pymavlink_parse(ref, data)
            got = ep.parse(data)
            bad += want_bad
            assert len(got) == len(want) and ep.bad_data == bad, data.hex()
            assert all(_same_object(g, w) for g, w in zip(got, want, strict=True)), data.hex()
        assert _counters(ep.mav) == _counters(ref)
        assert bad > 1000 and 0 < fast  # both paths exercised: hostile bytes and clean mixes
    finally:
        ep.close()


def test_a_link_with_a_parser_callback_keeps_pymavlinks_parser():
    seen = []
    mav = _mav()
    mav.set_callback(lambda m: seen.append(m.get_type()))
    frame = mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(_mav())
    assert mavlink_codec.parse_datagram(mav, frame) is None and seen == []
    assert mavlink_codec.parse_datagram(_mav(), frame) is not None


# -- a reader that looks at a few message ids --------------------------------------------------


def test_wanted_ids_build_only_those_and_count_and_frame_every_message():
    frames = _clean_frames(41, 1500)
    rng = random.Random(42)
    wanted = frozenset(c.id for c in MESSAGE_CLASSES if rng.random() < 0.3)
    full_mav, lazy_mav = _mav(), _mav()
    skipped = 0
    for limit in (1, 300, 1400):
        for data in batch_datagrams(frames, limit):
            want = mavlink_codec.parse_datagram(full_mav, data)
            got_frames: list = []
            got = mavlink_codec.parse_datagram(lazy_mav, data, wanted, got_frames)
            kept = [m for m in want if m.get_msgId() in wanted]
            assert len(got) == len(kept)
            assert all(_same_object(g, w) for g, w in zip(got, kept, strict=True))
            # every frame, built or not, as its message's get_msgbuf() holds it
            assert got_frames == [bytes(m.get_msgbuf()) for m in want]
            assert all(type(f) is bytes for f in got_frames)
            skipped += len(want) - len(kept)
    assert skipped > 1000 and _counters(lazy_mav) == _counters(full_mav)


@pytest.mark.parametrize("key", [None, bytes(range(32))], ids=["unsigned", "signed-link"])
def test_parse_frames_of_hostile_datagrams_counts_as_parse_and_keeps_the_wanted(key):
    def endpoint():
        ep = _Endpoint("127.0.0.1", 0, 1, 1, signing_key=key, network=MemoryNetwork())
        if key is not None:
            ep.mav.signing.timestamp = 0
        return ep

    wanted = frozenset({0, 30, 32, 253, 250})  # what a ground client reads, say
    full, lazy = endpoint(), endpoint()
    try:
        for data in _hostile_datagrams():
            want = full.parse(data)
            got, frames = lazy.parse_frames(data, wanted)
            kept = [m for m in want if m.get_msgId() in wanted]
            assert len(got) == len(kept) and lazy.bad_data == full.bad_data, data.hex()
            assert all(_same_object(g, w) for g, w in zip(got, kept, strict=True)), data.hex()
            assert [bytes(f) for f in frames] == [bytes(m.get_msgbuf()) for m in want]
        assert _counters(lazy.mav) == _counters(full.mav) and full.bad_data > 1000
        # no ids given: every message, as parse gives them
        data = b"".join(_clean_frames(43, 20))
        got, frames = lazy.parse_frames(data, None)
        want = full.parse(data)
        assert all(_same_object(g, w) for g, w in zip(got, want, strict=True))
        # a signed link refuses unsigned frames
        assert len(got) == len(frames) == len(want) == (20 if key is None else 0)
    finally:
        full.close()
        lazy.close()
