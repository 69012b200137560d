"""A fast MAVLink 2 codec for the closed loop's hot path, byte for byte pymavlink 2.4.50's.

pymavlink's generated dialect (``pymavlink.dialects.v20.common``) spends most of a frame's cost
around ``struct``: ``MAVLink_message._pack`` builds a ``MAVLink_header``, a header struct from a
format string, two ``x25crc`` objects and three bytearrays per frame; ``MAVLink.parse_char`` /
``__parse_char_legacy`` / ``decode`` walk a datagram through a byte-stream state machine, copy
each frame three times and build the message through its ``__init__``. This module does the
same work once per frame, from per-message code compiled (lazily, on first use of a message id)
out of the dialect's own class tables (``ordered_fieldnames``, ``orders``, ``lengths``,
``array_lengths``, ``unpacker``, ``crc_extra``), so nothing here is a hand-written table.

- :func:`pack` (= ``msg.pack(mav)``) and :func:`send` (= ``mav.send(msg)``): the frame
  pymavlink makes, MAVLink 2 trailing-zero truncation of the payload, incompat/compat flags 0,
  CRC-16/MCRF4XX (the MAVLink X.25 CRC) over header + payload + ``crc_extra`` with fastcrc, and
  the message's ``_header``, ``_payload``, ``_msgbuf``, ``_crc`` and the link's ``seq`` and
  ``total_*_sent`` counters left as pymavlink leaves them. A signing link
  (``mav.signing.sign_outgoing``), a ``send_callback``, or a message class of anyone else's goes
  through pymavlink unchanged.
- :func:`send_fields` (= ``mav.send(cls(*fields))``): the same frame and counters straight from
  the constructor's arguments, without the message object (the simulator's telemetry streams,
  which need only the bytes): no ``MAVLink_message.__init__``, no ``_header``/``_msgbuf``
  bookkeeping. A signing link, a ``send_callback`` or a class of anyone else's builds the message
  and goes through :func:`send`. :func:`pack_fields` (= ``cls(*fields).pack(mav)``) is its frame
  alone, for a :class:`FieldMessage` (the ground client's setpoints, logged then sent).
- :func:`parse_datagram`: the messages pymavlink would give for one UDP datagram (same classes,
  same ``__dict__`` in the same order, ``_msgbuf``, ``_payload`` (pymavlink's, from byte 6),
  header, ``_crc``), or None, the caller then parsing the datagram with pymavlink. Only a
  datagram made entirely of clean unsigned MAVLink 2 frames (0xFD, incompat_flags 0) of known
  ids with a good CRC is parsed here, on a link without a signing key or a parser callback;
  everything else (signed or MAVLink 1 frames, bad CRC, unknown ids, garbage, truncation) is
  pymavlink's, so bad-data counting and signature checks stay exactly pymavlink's (and
  tetherkite.common.signing's).
"""

from __future__ import annotations

import inspect
import os
import struct

from fastcrc.crc16 import mcrf4xx

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

__all__ = ["FieldMessage", "pack", "pack_fields", "parse_datagram", "send", "send_fields"]

_new = object.__new__
_Header = mavlink2.MAVLink_header
# header after the 0xFD magic: len, incompat, compat, seq, sys, comp and the 24-bit message id
# (its 3 little-endian bytes), one pack a frame
_H9 = struct.Struct("<BBBBBB3s")
# the whole MAVLink 2 header: magic, len, incompat, compat, seq, sys, comp, msgid low 16, high 8
_H10 = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_MAGIC = b"\xfd"
# pymavlink skips the CRC check when MAV_IGNORE_CRC is set: then every frame is its to parse
_IGNORE_CRC = bool(mavlink2.MAVLINK_IGNORE_CRC)
# the base attributes pymavlink's MAVLink_message.__init__ and the subclass' __init__ create, in
# creation order (a decoded message's __dict__ is built in this order, then the fields)
_BASE_KEYS = (
    "_header",
    "_payload",
    "_msgbuf",
    "_crc",
    "_fieldnames",
    "_type",
    "_signed",
    "_link_id",
    "_instances",
    "_instance_field",
    "_instance_offset",
)


def _char_fields(cls) -> set[str]:
    return {n for n, t in zip(cls.fieldnames, cls.fieldtypes, strict=True) if t == "char"}


def _compile_encoder(cls):
    """``lambda m: payload`` packing ``m``'s fields in wire order with the class' ``unpacker``
    exactly as the class' generated ``pack`` does (char arrays from ``_<name>_raw``, each array
    element indexed, so a short array fails as pymavlink's fails)."""
    chars = _char_fields(cls)
    args = []
    for name, alen in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True):
        if name in chars:
            args.append(f"m._{name}_raw")
        elif alen:
            args.extend(f"m.{name}[{i}]" for i in range(alen))
        else:
            args.append(f"m.{name}")
    src = f"lambda m: _pack({', '.join(args)})"
    return eval(src, {"_pack": cls.unpacker.pack})  # noqa: S307 - source built from the dialect


def _compile_field_encoder(cls):
    """``payload(*args)``: the payload ``cls(*args)`` packs to, from the constructor's own
    arguments (its parameter names and defaults, so an omitted extension field packs as its
    default), in wire order with the class' ``unpacker``: a char array as given (the
    constructor keeps it as ``_<name>_raw``, which ``pack`` packs), each array element indexed."""
    chars = _char_fields(cls)
    params = list(inspect.signature(cls.__init__).parameters.values())[1:]
    scope = {"_pack": cls.unpacker.pack}
    heads = []
    for i, prm in enumerate(params):
        if prm.default is prm.empty:
            heads.append(prm.name)
        else:
            scope[f"_default{i}"] = prm.default
            heads.append(f"{prm.name}=_default{i}")
    args = []
    for name, alen in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True):
        if alen and name not in chars:
            args.extend(f"{name}[{i}]" for i in range(alen))
        else:
            args.append(name)
    src = f"def payload({', '.join(heads)}):\n    return _pack({', '.join(args)})"
    exec(src, scope)  # noqa: S102 - source built from the dialect's class tables
    return scope["payload"]


def _compile_decoder(cls):
    """``build(t, header, msgbuf, crc)``: the message pymavlink's ``decode`` makes from the
    unpacked wire tuple ``t`` (fields reordered by ``orders``, arrays as lists, char arrays
    right-stripped of NULs and kept raw and decoded as the class' ``__init__`` keeps them).

    The object's ``__dict__`` is a copy of a per-class template holding every attribute in the
    order pymavlink's ``__init__`` and ``decode`` create them (so even ``vars(msg)`` lists the
    same), the constant ones already set: copying and filling is half the cost of a literal."""
    chars = _char_fields(cls)
    wire_is_bytes = [isinstance(v, bytes) for v in cls.unpacker.unpack(bytes(cls.unpacker.size))]
    lengths = cls.lengths
    template = dict.fromkeys(_BASE_KEYS)
    template.update(
        _fieldnames=cls.fieldnames,
        _type=cls.msgname,
        _signed=False,
        _link_id=None,
        _instances=None,
        _instance_field=cls.instance_field,
        _instance_offset=cls.instance_offset,
    )
    lines = [
        "def build(t, header, msgbuf, crc):",
        "    d = _template.copy()",
        "    d['_header'] = header",
        "    d['_payload'] = msgbuf[6:-2]",  # pymavlink's decode slices from 6 on MAVLink 2 too
        "    d['_msgbuf'] = msgbuf",
        "    d['_crc'] = crc",
    ]
    for i, name in enumerate(cls.fieldnames):
        order = cls.orders[i]
        n = lengths[order]
        tip = sum(lengths[:order])
        if wire_is_bytes[tip]:
            value = f"t[{tip}].rstrip(b'\\x00')"
        elif n == 1:
            value = f"t[{tip}]"
        else:
            value = f"list(t[{tip}:{tip + n}])"
        if name in chars:
            template[f"_{name}_raw"] = None
            template[name] = None
            lines.append(f"    d['_{name}_raw'] = raw = {value}")
            lines.append(
                f"    d[{name!r}] = raw.split(b'\\x00', 1)[0].decode('ascii', errors='replace')"
            )
        else:
            template[name] = None
            lines.append(f"    d[{name!r}] = {value}")
    lines += ["    m = _new(_cls)", "    m.__dict__ = d", "    return m"]
    scope = {"_new": _new, "_cls": cls, "_template": template}
    exec("\n".join(lines), scope)  # noqa: S102 - source built from the dialect's class tables
    return scope["build"]


class _Encoders(dict):
    """message class -> (payload function, msgid, 3 msgid bytes, crc_extra byte), compiled on
    first use; None for a class that is not exactly one of the dialect's (pymavlink packs it)."""

    def __missing__(self, cls):
        entry = None
        if mavlink2.mavlink_map.get(getattr(cls, "id", None)) is cls:
            entry = (
                _compile_encoder(cls),
                cls.id,
                cls.id.to_bytes(3, "little"),
                bytes((cls.crc_extra,)),
            )
        self[cls] = entry
        return entry


class _FieldEncoders(dict):
    """message class -> (payload function of the constructor's arguments, 3 msgid bytes,
    crc_extra byte), compiled on first use; None for a class that is not exactly one of the
    dialect's (it is built and packed by its own code)."""

    def __missing__(self, cls):
        entry = None
        if mavlink2.mavlink_map.get(getattr(cls, "id", None)) is cls:
            entry = (
                _compile_field_encoder(cls),
                cls.id.to_bytes(3, "little"),
                bytes((cls.crc_extra,)),
            )
        self[cls] = entry
        return entry


class _Decoders(dict):
    """message id -> (crc_extra byte, unpacker, size, build), compiled on first use; None for an
    id the dialect does not know (pymavlink makes it a MAVLink_unknown)."""

    def __missing__(self, msg_id):
        cls = mavlink2.mavlink_map.get(msg_id)
        entry = None
        if cls is not None:
            s = cls.unpacker
            entry = (bytes((cls.crc_extra,)), s, s.size, _compile_decoder(cls))
        self[msg_id] = entry
        return entry


_ENCODERS = _Encoders()
_FIELD_ENCODERS = _FieldEncoders()
_DECODERS = _Decoders()


def pack(msg, mav) -> bytes:
    """``msg.pack(mav)``: the MAVLink 2 frame of ``msg`` with ``mav``'s seq, srcSystem and
    srcComponent, the message object left as pymavlink's ``_pack`` leaves it."""
    enc = _ENCODERS[type(msg)]
    if enc is None or mav.signing.sign_outgoing:
        return msg.pack(mav)
    payload_of, msg_id, id_bytes, extra = enc
    header = msg._header
    if header.msgId != msg_id:
        return msg.pack(mav)
    seq, src, comp = mav.seq, mav.srcSystem, mav.srcComponent
    frame, p, crc = _frame(payload_of(msg), id_bytes, extra, seq, src, comp)
    msg._payload = p
    msg._header = _Header(msg_id, 0, 0, len(p), seq, src, comp)
    msg._msgbuf = bytearray(frame)
    msg._crc = crc
    return frame


def _frame(payload: bytes, id_bytes: bytes, extra: bytes, seq: int, src: int, comp: int):
    """(frame, the payload as sent, CRC): MAVLink 2 drops the payload's trailing zeros, keeping
    at least one byte (pymavlink's rule); header, message id, CRC-16/MCRF4XX over all after the
    magic and the message's ``crc_extra``."""
    p = payload.rstrip(b"\x00") or payload[:1]
    body = _H9.pack(len(p), 0, 0, seq, src, comp, id_bytes) + p
    crc = mcrf4xx(extra, mcrf4xx(body))
    return _MAGIC + body + _CRC.pack(crc), p, crc


def _sent(mav, frame: bytes) -> None:
    """Hand ``frame`` to ``mav.file.write``, then count it and move the sequence number on, as
    pymavlink's ``MAVLink.send`` does."""
    mav.file.write(frame)
    mav.seq = (mav.seq + 1) % 256
    mav.total_packets_sent += 1
    mav.total_bytes_sent += len(frame)


def send(mav, msg) -> None:
    """``mav.send(msg)``: pack, write, count (pymavlink's ``MAVLink.send``)."""
    if mav.send_callback is not None:
        mav.send(msg)
        return
    _sent(mav, pack(msg, mav))


class FieldMessage(tuple):
    """A message to send as its class and constructor arguments, ``(cls, fields)``: what
    :func:`pack_fields` packs without building ``cls(*fields)`` (the ground client's setpoints).
    :meth:`message` builds the pymavlink message, :meth:`pack` is its ``pack``."""

    __slots__ = ()

    def message(self):
        """The pymavlink message ``cls(*fields)``."""
        return self[0](*self[1])

    def pack(self, mav) -> bytes:
        """``cls(*fields).pack(mav)``'s frame."""
        return pack_fields(mav, self[0], self[1])


def pack_fields(mav, cls, fields) -> bytes:
    """``cls(*fields).pack(mav)``'s frame without building the message: MAVLink 2 truncation,
    ``mav``'s seq, srcSystem and srcComponent, the CRC; nothing on ``mav`` moves (as ``pack``).
    A signing link or a class of anyone else's builds the message and packs it by :func:`pack`.
    A value that cannot be packed raises as pymavlink's ``pack`` raises."""
    enc = _FIELD_ENCODERS[cls]
    if enc is None or mav.signing.sign_outgoing:
        return pack(cls(*fields), mav)
    payload_of, id_bytes, extra = enc
    return _frame(payload_of(*fields), id_bytes, extra, mav.seq, mav.srcSystem, mav.srcComponent)[0]


def send_fields(mav, cls, fields) -> None:
    """``mav.send(cls(*fields))`` without building the message: the same frame (MAVLink 2
    truncation, seq, srcSystem, srcComponent, CRC) handed to ``mav.file.write``, the same
    counters; ``fields`` are the constructor's arguments (trailing extension fields may be left
    out). A value that cannot be packed raises as pymavlink's ``pack`` raises, before anything
    is written or counted."""
    if mav.send_callback is not None:
        mav.send(cls(*fields))
        return
    _sent(mav, pack_fields(mav, cls, fields))


def parse_datagram(mav, data: bytes, wanted=None, frames: list | None = None) -> list | None:
    """The messages of one datagram made only of clean unsigned MAVLink 2 frames, as ``mav``'s
    pymavlink parser (reset, robust) would return them, its receive counters moved on likewise;
    None for any other datagram, leaving ``mav`` untouched for pymavlink to parse it.

    With ``wanted`` (a set of message ids) only those messages are built: a frame of any other
    id is still checked (CRC, length) and counted, but no reader of this link looks at it, so
    it costs no message object. With ``frames`` each frame's bytes (what the message's
    ``get_msgbuf()`` holds, built or not) are appended to it, in order; on None it may hold a
    prefix of the datagram's frames, to be discarded."""
    if mav.signing.secret_key is not None or mav.callback is not None or _IGNORE_CRC:
        return None
    n = len(data)
    pos = 0
    count = 0
    out = []
    decoders = _DECODERS
    while pos < n:
        if n - pos < 12:
            return None
        magic, mlen, incompat, compat, seq, src, comp, lo, hi = _H10.unpack_from(data, pos)
        end = pos + 12 + mlen
        if magic != 0xFD or incompat or end > n:
            return None
        msg_id = lo | hi << 16
        dec = decoders[msg_id]
        if dec is None:
            return None
        extra, unpacker, size, build = dec
        crc = data[end - 2] | data[end - 1] << 8
        if mcrf4xx(extra, mcrf4xx(data[pos + 1 : end - 2])) != crc:
            return None
        count += 1
        frame = data[pos:end]
        if frames is not None:
            frames.append(frame)
        if wanted is not None and msg_id not in wanted:
            pos = end
            continue
        if mlen >= size:
            t = unpacker.unpack_from(data, pos + 10)
        else:  # a truncated payload: its trailing zeros (and extension fields) restored
            t = unpacker.unpack(data[pos + 10 : end - 2] + bytes(size - mlen))
        h = _Header(msg_id, 0, compat, mlen, seq, src, comp)
        out.append(build(t, h, bytearray(frame), crc))
        pos = end
    mav.total_bytes_received += n
    mav.total_packets_received += count
    return out
