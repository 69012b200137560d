"""MAVLink 2 fuzz inputs for the simulated vehicles' UDP input: structure-aware frames with valid
CRCs and random fields, mutated frames, and plain random bytes.

Two sources share one frame builder:

- hypothesis strategies (`frames()`), for a derandomised structure-aware campaign;
- `bulk_inputs(rng, n)`, a seeded numpy generator for the bulk of the volume (hypothesis costs
  about a millisecond an example; numpy a few microseconds).

A *safe* frame can never be a valid order to the vehicle under test: in the unsigned campaign a
correctly addressed intact frame that would legitimately arm, change mode, land or set a
parameter is re-addressed to a stranger (sysid 3..255), so any arm/mode change seen afterwards is
a bug. In the signed campaign (`safe=False`) nothing is re-addressed: without the key no frame
may act.
"""

from __future__ import annotations

import struct

import numpy as np
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

MESSAGE_CLASSES = sorted(mavlink2.mavlink_map.values(), key=lambda c: c.id)
VEHICLE_SYSIDS = (0, 1, 2)  # broadcast, drone, rover
# commands that change arming, mode or flight when correctly addressed and well formed
STATE_COMMANDS = frozenset(
    {
        mavlink2.MAV_CMD_COMPONENT_ARM_DISARM,
        mavlink2.MAV_CMD_DO_SET_MODE,
        mavlink2.MAV_CMD_NAV_LAND,
        mavlink2.MAV_CMD_NAV_TAKEOFF,
        mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        mavlink2.MAV_CMD_NAV_LOITER_UNLIM,
        mavlink2.MAV_CMD_MISSION_START,
        mavlink2.MAV_CMD_DO_REPOSITION,
        mavlink2.MAV_CMD_DO_FLIGHTTERMINATION,
        mavlink2.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN,
        mavlink2.MAV_CMD_DO_SET_PARAMETER,
    }
)
RETARGET_TYPES = frozenset({mavlink2.MAVLINK_MSG_ID_SET_MODE, mavlink2.MAVLINK_MSG_ID_PARAM_SET})
COMMAND_TYPES = frozenset(
    {mavlink2.MAVLINK_MSG_ID_COMMAND_LONG, mavlink2.MAVLINK_MSG_ID_COMMAND_INT}
)
MUTATIONS = (
    "intact",
    "intact",
    "truncate",
    "bad_crc",
    "bad_length",
    "signed_garbage",
    "unknown_flags",
    "v1_frame",
    "two_frames",
    "garbage_tail",
)
_INT_RANGES = {
    "uint8_t": (0, 2**8 - 1, "B"),
    "int8_t": (-(2**7), 2**7 - 1, "b"),
    "uint16_t": (0, 2**16 - 1, "H"),
    "int16_t": (-(2**15), 2**15 - 1, "h"),
    "uint32_t": (0, 2**32 - 1, "I"),
    "int32_t": (-(2**31), 2**31 - 1, "i"),
    "uint64_t": (0, 2**64 - 1, "Q"),
    "int64_t": (-(2**63), 2**63 - 1, "q"),
}


def field_specs(cls) -> list[tuple[str, int]]:
    """(type, array length) per constructor argument; pymavlink lists array lengths in wire
    order but types and constructor arguments in declaration order."""
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    return [(t, lengths[f]) for f, t in zip(cls.fieldnames, cls.fieldtypes, strict=True)]


class _Sink:
    def write(self, _buf: bytes) -> None:
        pass


def packer(sysid: int, compid: int, seq: int) -> mavlink2.MAVLink:
    mav = mavlink2.MAVLink(_Sink(), srcSystem=sysid, srcComponent=compid)
    mav.seq = seq
    return mav


def make_safe(msg, safe: bool):
    """Re-address a well-formed order so that it is not for our vehicles (see module doc)."""
    if not safe:
        return msg
    mid = msg.get_msgId()
    target = getattr(msg, "target_system", None)
    if target is None or target not in VEHICLE_SYSIDS:
        return msg
    stranger = 3 + (int(target) * 97 + mid) % 253
    if mid in RETARGET_TYPES or (mid in COMMAND_TYPES and int(msg.command) in STATE_COMMANDS):
        msg.target_system = stranger
    return msg


def crc_of(frame: bytes, crc_extra: int) -> int:
    crc = mavlink2.x25crc(frame[1:])
    crc.accumulate(struct.pack("B", crc_extra))
    return crc.crc


def mutate(frame: bytes, kind: str, r: bytes, crc_extra: int) -> bytes:
    """Apply mutation `kind`, drawing what it needs from the random bytes `r` (>= 16 bytes)."""
    if kind == "intact":
        return frame
    if kind == "truncate":
        return frame[: r[0] % max(1, len(frame))]
    if kind == "bad_crc":
        return frame[:-2] + bytes([frame[-2] ^ (r[0] | 1), frame[-1]])
    if kind == "bad_length":
        delta = (r[0] % 7) + 1
        return frame[:1] + bytes([(frame[1] + delta) % 256]) + frame[2:]
    if kind == "signed_garbage":
        # incompat flag SIGNED set, CRC made right again, then a signature of random bytes
        body = bytearray(frame[:-2])
        body[2] |= mavlink2.MAVLINK_IFLAG_SIGNED
        return bytes(body) + struct.pack("<H", crc_of(body, crc_extra)) + r[:13]
    if kind == "unknown_flags":
        body = bytearray(frame[:-2])
        body[2] |= 0x02 << (r[0] % 7)
        return bytes(body) + struct.pack("<H", crc_of(body, crc_extra))
    if kind == "two_frames":
        return frame + frame
    if kind == "garbage_tail":
        return frame + r[: 1 + r[0] % 15]
    raise ValueError(f"mutation: expected one of {MUTATIONS}, got {kind!r}")


def pack_message(msg, sysid: int, compid: int, seq: int, kind: str, r: bytes) -> bytes:
    mav = packer(sysid, compid, seq)
    if kind == "v1_frame" and msg.get_msgId() < 256:  # MAVLink 1 has one-byte message ids
        return msg.pack(mav, force_mavlink1=True)
    frame = msg.pack(mav)
    if kind == "v1_frame":
        return frame
    return mutate(frame, kind, r, msg.crc_extra)


# -- hypothesis ----------------------------------------------------------------------------------


def _field_strategy(ftype: str, length: int):
    if ftype == "char":
        return st.binary(max_size=max(1, length))
    if ftype in ("float", "double"):
        scalar = st.floats(width=32 if ftype == "float" else 64)
    else:
        lo, hi, _ = _INT_RANGES[ftype]
        scalar = st.integers(lo, hi)
    if length:
        return st.lists(scalar, min_size=length, max_size=length)
    return scalar


@st.composite
def messages(draw, classes=MESSAGE_CLASSES):
    """A real message of the common dialect with every field drawn from its type."""
    cls = draw(st.sampled_from(classes))
    values = [draw(_field_strategy(t, n)) for t, n in field_specs(cls)]
    return cls(*values)


@st.composite
def frames(draw, safe: bool = True, classes=MESSAGE_CLASSES):
    """One datagram: a packed, possibly mutated message from a random source."""
    msg = make_safe(draw(messages(classes)), safe)
    kind = draw(st.sampled_from(MUTATIONS))
    sysid = draw(st.integers(0, 255))
    compid = draw(st.integers(0, 255))
    seq = draw(st.integers(0, 255))
    r = draw(st.binary(min_size=16, max_size=16))
    return pack_message(msg, sysid, compid, seq, kind, r)


# -- seeded bulk ---------------------------------------------------------------------------------


def _random_field(rng: np.random.Generator, ftype: str, length: int):
    n = max(1, length)
    if ftype == "char":
        return rng.bytes(int(rng.integers(0, n + 1)))
    if ftype in ("float", "double"):
        # raw bit patterns: NaNs, infinities and denormals as often as ordinary numbers
        fmt, size = ("<f", 4) if ftype == "float" else ("<d", 8)
        vals = [struct.unpack(fmt, rng.bytes(size))[0] for _ in range(n)]
    else:
        lo, hi, code = _INT_RANGES[ftype]
        raw = rng.bytes(struct.calcsize(code) * n)
        vals = list(struct.unpack(f"<{n}{code}", raw))
        assert all(lo <= v <= hi for v in vals)
    return vals if length else vals[0]


def random_message(rng: np.random.Generator, classes=MESSAGE_CLASSES):
    cls = classes[int(rng.integers(len(classes)))]
    values = [_random_field(rng, t, n) for t, n in field_specs(cls)]
    return cls(*values)


ORDER_CLASSES = [
    c for c in MESSAGE_CLASSES if c.id in COMMAND_TYPES | RETARGET_TYPES
]  # built field by field so that make_safe can read and re-address them
_CRC_TABLE = []
for _b in range(256):
    _t = _b
    for _ in range(8):
        _t = (_t >> 1) ^ 0x8408 if _t & 1 else _t >> 1
    _CRC_TABLE.append(_t)


def x25(data: bytes) -> int:
    """MAVLink's CRC-16/MCRF4XX (pymavlink's x25crc), table-driven: the bulk's hot loop."""
    crc = 0xFFFF
    for b in data:
        crc = (crc >> 8) ^ _CRC_TABLE[(crc ^ b) & 0xFF]
    return crc


def raw_frame(rng: np.random.Generator, cls, r: bytes) -> bytes:
    """A MAVLink 2 frame of message `cls` whose payload is random bytes (so every field holds a
    random bit pattern of its type), zero-truncated as MAVLink 2 senders do, with a valid CRC."""
    size = cls.unpacker.size
    payload = rng.bytes(size).rstrip(b"\0") or b"\0"
    if r[1] < 64:  # a quarter keep the full length, some trailing zero fields included
        payload = payload.ljust(size, b"\0")
    mid = cls.id
    header = bytes([0xFD, len(payload), 0, 0, r[2], r[3], r[4], mid & 0xFF, (mid >> 8) & 0xFF,
                    mid >> 16])  # fmt: skip
    body = header + payload
    crc = x25(body[1:] + bytes([cls.crc_extra]))
    return body + struct.pack("<H", crc)


def bulk_inputs(rng: np.random.Generator, n: int, safe: bool = True, classes=MESSAGE_CLASSES):
    """n datagrams: 80 % structure-aware (a random message of `classes` with random field
    values, source and mutation), 20 % plain random bytes (a third of them starting with the
    MAVLink 2 magic 0xFD). Orders (COMMAND_*, SET_MODE, PARAM_SET) go through pymavlink's own
    classes so that `make_safe` can re-address them; the rest is packed from random payloads."""
    out = []
    orders = [c for c in classes if c in ORDER_CLASSES]
    others = [c for c in classes if c not in ORDER_CLASSES]
    p_order = len(orders) / len(classes)
    for _ in range(n):
        u = rng.random()
        if u < 0.8:
            kind = MUTATIONS[int(rng.integers(len(MUTATIONS)))]
            r = rng.bytes(16)
            if rng.random() < p_order or not others:
                msg = make_safe(random_message(rng, orders), safe)
                out.append(pack_message(msg, r[2], r[3], r[4], kind, r))
            else:
                cls = others[int(rng.integers(len(others)))]
                if kind == "v1_frame":
                    kind = "intact"
                out.append(mutate(raw_frame(rng, cls, r), kind, r, cls.crc_extra))
        else:
            data = rng.bytes(int(rng.integers(1, 300)))
            if u < 0.8 + 0.2 / 3:
                data = b"\xfd" + data
            out.append(data)
    return out


# -- the generator does what it says (checked with pymavlink's own parser) ------------------------


def _parse(data: bytes) -> list:
    mav = mavlink2.MAVLink(_Sink())
    mav.robust_parsing = True
    return [m for m in (mav.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]


def test_intact_frames_carry_valid_crcs_and_the_drawn_fields():
    rng = np.random.default_rng(11)
    for _ in range(2000):
        msg = random_message(rng)
        data = pack_message(msg, 7, 8, 9, "intact", rng.bytes(16))
        got = _parse(data)
        assert len(got) == 1 and got[0].get_msgId() == msg.get_msgId()
        assert got[0].get_srcSystem() == 7 and got[0].get_crc() == crc_of(data[:-2], msg.crc_extra)


def test_broken_frames_are_refused_by_a_reference_parser():
    rng = np.random.default_rng(12)
    for kind in ("bad_crc", "bad_length", "unknown_flags"):
        accepted = intact = 0
        for _ in range(500):
            msg = random_message(rng)
            accepted += len(_parse(pack_message(msg, 1, 1, 0, kind, rng.bytes(16))))
            intact += len(_parse(pack_message(msg, 1, 1, 0, "intact", bytes(16))))
        # a longer length byte can land on a shorter message's CRC by chance: rare, not never
        assert accepted <= (5 if kind == "bad_length" else 0), (kind, accepted)
        assert intact == 500  # positive control: the same messages unbroken all parse


def _orders_for_our_vehicles(safe: bool) -> int:
    """How many of 3000 bulk frames of the order messages parse as an order to our vehicles."""
    rng = np.random.default_rng(13)
    classes = [
        mavlink2.MAVLink_command_long_message,
        mavlink2.MAVLink_command_int_message,
        mavlink2.MAVLink_set_mode_message,
        mavlink2.MAVLink_param_set_message,
    ]
    orders = 0
    for data in bulk_inputs(rng, 3000, safe=safe, classes=classes):
        for m in _parse(data):
            if m.get_msgId() not in COMMAND_TYPES | RETARGET_TYPES:
                continue  # random bytes may parse as an id pymavlink does not know
            ours = m.target_system in VEHICLE_SYSIDS
            if m.get_msgId() in COMMAND_TYPES:
                orders += ours and m.command in STATE_COMMANDS
            else:
                orders += ours
    return orders


def test_safe_frames_never_carry_an_order_for_our_vehicles():
    assert _orders_for_our_vehicles(safe=True) == 0
    assert _orders_for_our_vehicles(safe=False) > 0  # positive control: the count sees them


def test_bulk_is_deterministic_from_the_seed():
    a = bulk_inputs(np.random.default_rng(5), 300)
    b = bulk_inputs(np.random.default_rng(5), 300)
    c = bulk_inputs(np.random.default_rng(6), 300)
    assert a == b and a != c


def test_raw_frames_are_accepted_by_pymavlink_as_the_drawn_message():
    rng = np.random.default_rng(14)
    others = [c for c in MESSAGE_CLASSES if c not in ORDER_CLASSES]
    parsed = 0
    for k in range(3000):
        cls = others[k % len(others)]
        got = _parse(raw_frame(rng, cls, rng.bytes(16)))
        assert len(got) == 1 and got[0].get_msgId() == cls.id
        parsed += 1
    assert parsed == 3000
