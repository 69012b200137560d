"""PX4's parameter value encoding on the wire: an INT32's four bytes in PARAM_VALUE's float field.

PARAM_VALUE and PARAM_SET carry every value in a float32 field. PX4 puts an int32 parameter's
bytes there unchanged ("byte-wise", MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE:
``src/modules/mavlink/mavlink_parameters.cpp`` reads the parameter with ``param_get`` into the
float) and marks it MAV_PARAM_TYPE_INT32; a float parameter travels as itself, REAL32. MAVSDK
decodes that way for every autopilot but ArduPilot (``core/param_value.cpp``).

Python floats are doubles: an int's bytes read as float32, widened and packed back by pymavlink
keep their bits (widening and narrowing a float32 is exact, quiet NaN payloads included), except
the signalling-NaN patterns, which the widening quiets: int32 values 2139095041..2143289343 and
-8388607..-4194305. No parameter here takes such a value (PX4's int32 parameters are enums,
bitmasks and small counts); C clients that keep the bytes in a union have no such gap.
"""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common as mavlink2

INT32 = mavlink2.MAV_PARAM_TYPE_INT32
REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32
_I32, _F32 = struct.Struct("<i"), struct.Struct("<f")


def to_wire(value, param_type: int) -> float:
    """PARAM_VALUE's ``param_value`` for ``value`` of ``param_type``."""
    if param_type == INT32:
        return _F32.unpack(_I32.pack(int(value)))[0]
    return float(value)


def from_wire(param_value: float, param_type: int) -> int | float:
    """The value a PARAM_SET / PARAM_VALUE of ``param_type`` carries in ``param_value``."""
    if param_type == INT32:
        return _I32.unpack(_F32.pack(param_value))[0]
    return float(param_value)
