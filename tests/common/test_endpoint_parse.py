"""MavlinkEndpoint.parse, datagram by datagram: every message of the common dialect (which holds
every message the simulator, the ground client, MAVSDK and MAVProxy exchange with us) parses back
to what was sent, as pymavlink 2.4.50's own parser over a continuous stream gives it; batches of
frames, signed links and hostile datagrams (counted, never raised) alike."""

from __future__ import annotations

import inspect
import math
import random
import struct

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from tests.common.test_fuzz_frames import MESSAGE_CLASSES, bulk_inputs, crc_of, field_specs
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
    """pymavlink's parser, reset, over the whole datagram: (good messages, bad-data count)."""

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


class _Endpoint(MavlinkEndpoint):
    def write(self, frame: bytes) -> None:
        pass


def _endpoint(key: bytes | None = None) -> _Endpoint:
    ep = _Endpoint("127.0.0.1", 0, 1, 1, signing_key=key, network=MemoryNetwork())
    if key is not None:
        ep.mav.signing.timestamp = 0
    return ep


def test_our_messages_are_in_the_dialect():
    names = {c.msgname for c in MESSAGE_CLASSES}
    assert set(OURS) <= names
    assert len(MESSAGE_CLASSES) == len(mavlink2.mavlink_map) > 200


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


def test_batched_datagrams_give_what_one_continuous_stream_gives():
    frames = _clean_frames(21, 3000)
    for limit in (1, 300, 1400):  # one frame a datagram, a few, as many as fit
        stream = _mav()
        want = stream.parse_buffer(b"".join(frames))
        assert len(want) == len(frames) and all(m.get_type() != "BAD_DATA" for m in want)
        ep = _endpoint()
        try:
            got = [m for data in batch_datagrams(frames, limit) for m in ep.parse(data)]
            assert ep.bad_data == 0 and len(got) == len(want)
            for g, w in zip(got, want, strict=True):
                assert _same_object(g, w), w
                assert g.get_signed() is False and g.get_link_id() is None
                # decoded messages pack again (a relay) to the bytes they came in
                assert g.pack(_mav(4, 5, 6)) == w.pack(_mav(4, 5, 6))
            assert _counters(ep.mav) == _counters(stream)
        finally:
            ep.close()


@pytest.mark.parametrize("cls", MESSAGE_CLASSES, ids=lambda c: c.msgname)
def test_every_message_we_send_parses_back_to_its_fields(cls):
    rng = random.Random(cls.id)
    ep = _endpoint()
    try:
        for profile in PROFILES:
            msg = cls(*_args(rng, cls, profile))
            sysid, seq = rng.randrange(256), rng.randrange(256)
            sender = _mav(sysid, 1, seq)
            sender.send(msg)
            (frame,) = sender.file.frames
            (got,) = ep.parse(frame)
            want, _ = _pymavlink_parse(_mav(), frame)
            assert _same_object(got, want[0]), profile
            assert (got.get_srcSystem(), got.get_seq()) == (sysid, seq)
            # the fields as sent (a char array right-stripped of NULs, as pymavlink gives it)
            for name, value in msg.to_dict().items():
                if name != "mavpackettype" and isinstance(value, int):
                    assert getattr(got, name) == value, (profile, name)
    finally:
        ep.close()


def test_nan_and_strings_decode_as_pymavlink_gives_them():
    mav = _mav()
    nan = struct.unpack("<f", b"\x01\x00\xc0\x7f")[0]  # a NaN with a payload
    frames = [
        mavlink2.MAVLink_param_value_message(b"MPC_THR_HOVER", nan, 9, 1, 0).pack(mav),
        mavlink2.MAVLink_statustext_message(6, b"\xffok\x00hidden").pack(mav),
        mavlink2.MAVLink_param_value_message(b"X" * 16, 0.5, 9, 1, 0).pack(mav),
    ]
    ep = _endpoint()
    try:
        got = ep.parse(b"".join(frames))
    finally:
        ep.close()
    want, _ = _pymavlink_parse(_mav(), b"".join(frames))
    assert all(_same_object(g, w) for g, w in zip(got, want, strict=True))
    assert math.isnan(got[0].param_value) and got[0].param_id == "MPC_THR_HOVER"
    assert got[1].text == "\ufffdok" and got[1]._text_raw == b"\xffok\x00hidden"
    assert got[2].param_id == "X" * 16


# -- everything else stays pymavlink's -------------------------------------------------------------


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
def test_hostile_datagrams_give_pymavlinks_messages_and_bad_data_counts(key):
    ep = _endpoint(key)
    ref = VerifyingMAVLink(_Record(), srcSystem=1, srcComponent=1)
    ref.robust_parsing = True
    if key is not None:
        s = ref.signing
        s.secret_key, s.link_id, s.sign_outgoing, s.timestamp = key, 0, True, 0
        s.allow_unsigned_callback = lambda _mav, _msg_id: False
    bad = 0
    try:
        for data in _hostile_datagrams():
            want, want_bad = _pymavlink_parse(ref, data)
            got = ep.parse(data)
            bad += want_bad
            assert len(got) == len(want) and ep.bad_data == bad, data.hex()
            assert all(_same_object(g, w) for g, w in zip(got, want, strict=True)), data.hex()
        assert _counters(ep.mav) == _counters(ref)
        assert bad > 1000
    finally:
        ep.close()


# -- a reader that looks at a few message ids --------------------------------------------------


@pytest.mark.parametrize("key", [None, bytes(range(32))], ids=["unsigned", "signed-link"])
def test_parse_frames_of_hostile_datagrams_counts_as_parse_and_keeps_the_wanted(key):
    wanted = frozenset({0, 30, 32, 253, 250})  # what a ground client reads, say
    full, lazy = _endpoint(key), _endpoint(key)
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
