"""Offboard setpoints read from MAVLink the way PX4 reads them, checked before use.

Nothing invalid passes: a bad field raises :class:`InvalidSetpoint` naming the field and the
expected value; the vehicle counts it, says so in STATUSTEXT, and keeps its last good setpoint.

SET_ATTITUDE_TARGET (PX4 semantics): ``q`` (w, x, y, z) rotates LOCAL_NED into body FRD;
``thrust`` is normalised 0..1, linear in collective force ``F = thrust * max_thrust``;
type_mask bits: 1/2/4 body roll/pitch/yaw rate ignore, 32 thrust_body set (accepted, unused),
64 THROTTLE_IGNORE, 128 ATTITUDE_IGNORE. Other bits are unknown and rejected.

SET_POSITION_TARGET_LOCAL_NED (ArduPilot-style masks, rover): frame MAV_FRAME_LOCAL_NED (1);
bits 1/2/4 x/y/z ignore, 8/16/32 vx/vy/vz ignore, 64/128/256 acceleration ignore, 512 force,
1024 yaw ignore, 2048 yaw rate ignore. The rover uses x, y and vx, vy; a target with neither
position nor velocity in the plane is rejected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import reduce
from operator import or_

from pymavlink.dialects.v20 import common as mavlink2

# common.xml's ATTITUDE_TARGET_TYPEMASK bit 5 (THRUST_BODY_SET), absent from pymavlink 2.4.50
ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET = 32


def _defined_bits(enum: str) -> int:
    """Every bit pymavlink's common.xml defines for the type_mask enum ``enum``."""
    entries = mavlink2.enums[enum].items()
    return reduce(or_, (bit for bit, e in entries if not e.name.endswith("_ENUM_END")), 0)


ATT_KNOWN_BITS = (
    _defined_bits("ATTITUDE_TARGET_TYPEMASK") | ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET
)
POS_KNOWN_BITS = _defined_bits("POSITION_TARGET_TYPEMASK")
# the rover's plane: either of a pair ignored leaves the pair unused
XY_IGNORE = mavlink2.POSITION_TARGET_TYPEMASK_X_IGNORE | mavlink2.POSITION_TARGET_TYPEMASK_Y_IGNORE
VXY_IGNORE = (
    mavlink2.POSITION_TARGET_TYPEMASK_VX_IGNORE | mavlink2.POSITION_TARGET_TYPEMASK_VY_IGNORE
)

QUAT_NORM_TOLERANCE = 1e-2
MAX_RATE = 20.0  # rad/s; beyond this a body rate is a corrupt value, not a command
MAX_COORD = 1.0e4  # m
MAX_SPEED = 50.0  # m/s


class InvalidSetpoint(ValueError):
    """A setpoint field is out of range; the message names the field and the expected value."""

    def __init__(self, message: str, field: str, expected: str, got):
        super().__init__(f"{message}.{field}: expected {expected}, got {got!r}")
        self.field = field


@dataclass(frozen=True)
class AttitudeSetpoint:
    """A checked SET_ATTITUDE_TARGET. ``None`` fields were ignored by the type_mask.

    ``q`` is (w, x, y, z), LOCAL_NED -> FRD, normalised. Rates are FRD body rates [rad/s].
    """

    q: tuple[float, float, float, float] | None
    body_rates: tuple[float | None, float | None, float | None]
    thrust: float | None
    time_boot_ms: int


@dataclass(frozen=True)
class PositionSetpoint:
    """A checked SET_POSITION_TARGET_LOCAL_NED (NED): position and/or velocity in the plane."""

    position: tuple[float, float] | None
    velocity: tuple[float, float] | None
    time_boot_ms: int


def _finite(name: str, field: str, value, limit: float) -> float:
    v = float(value)
    if not math.isfinite(v) or abs(v) > limit:
        raise InvalidSetpoint(name, field, f"a finite number within +-{limit:g}", value)
    return v


def parse_attitude_target(msg) -> AttitudeSetpoint:
    """Check a SET_ATTITUDE_TARGET; raise InvalidSetpoint on the first bad field."""
    name = "SET_ATTITUDE_TARGET"
    mask = int(msg.type_mask)
    if mask & ~ATT_KNOWN_BITS:
        raise InvalidSetpoint(name, "type_mask", f"only bits 0x{ATT_KNOWN_BITS:02x}", mask)
    q = None
    if not mask & mavlink2.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
        qa = [float(c) for c in msg.q]
        if len(qa) != 4 or not all(map(math.isfinite, qa)):
            raise InvalidSetpoint(name, "q", "finite components", list(msg.q))
        norm = math.sqrt(sum(c * c for c in qa))
        if abs(norm - 1.0) > QUAT_NORM_TOLERANCE:
            raise InvalidSetpoint(
                name, "q", f"a unit quaternion (|q| = 1 +- {QUAT_NORM_TOLERANCE})", round(norm, 6)
            )
        q = tuple(c / norm for c in qa)
    rates = []
    for bit, field in (
        (mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE, "body_roll_rate"),
        (mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE, "body_pitch_rate"),
        (mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE, "body_yaw_rate"),
    ):
        rates.append(None if mask & bit else _finite(name, field, getattr(msg, field), MAX_RATE))
    thrust = None
    if not mask & mavlink2.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE:
        t = float(msg.thrust)
        if not (0.0 <= t <= 1.0):
            raise InvalidSetpoint(name, "thrust", "a normalised value in [0, 1]", msg.thrust)
        thrust = t
    if q is None and thrust is None and all(r is None for r in rates):
        raise InvalidSetpoint(name, "type_mask", "at least one used field", mask)
    return AttitudeSetpoint(q, tuple(rates), thrust, int(msg.time_boot_ms))


def parse_position_target(msg) -> PositionSetpoint:
    """Check a SET_POSITION_TARGET_LOCAL_NED for the rover; raise InvalidSetpoint if bad."""
    name = "SET_POSITION_TARGET_LOCAL_NED"
    if int(msg.coordinate_frame) != mavlink2.MAV_FRAME_LOCAL_NED:
        raise InvalidSetpoint(
            name, "coordinate_frame", "1 (MAV_FRAME_LOCAL_NED)", msg.coordinate_frame
        )
    mask = int(msg.type_mask)
    if mask & ~POS_KNOWN_BITS:
        raise InvalidSetpoint(name, "type_mask", f"only bits 0x{POS_KNOWN_BITS:03x}", mask)
    pos = vel = None
    if not mask & XY_IGNORE:
        pos = (_finite(name, "x", msg.x, MAX_COORD), _finite(name, "y", msg.y, MAX_COORD))
    if not mask & VXY_IGNORE:
        vel = (_finite(name, "vx", msg.vx, MAX_SPEED), _finite(name, "vy", msg.vy, MAX_SPEED))
    if pos is None and vel is None:
        raise InvalidSetpoint(name, "type_mask", "x, y and/or vx, vy used", mask)
    return PositionSetpoint(pos, vel, int(msg.time_boot_ms))
