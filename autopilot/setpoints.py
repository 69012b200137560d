"""Offboard setpoints read from MAVLink the way PX4 reads them, checked before use.

Nothing invalid passes: a bad field raises :class:`InvalidSetpoint` naming the field and the
expected value; the vehicle counts it, says so in STATUSTEXT, and keeps its last good setpoint.

SET_ATTITUDE_TARGET (PX4 semantics): ``q`` (w, x, y, z) rotates LOCAL_NED into body FRD;
``thrust`` is normalised 0..1, linear in collective force ``F = thrust * max_thrust``;
type_mask bits: 1/2/4 body roll/pitch/yaw rate ignore, 32 thrust_body set (accepted, unused),
64 THROTTLE_IGNORE, 128 ATTITUDE_IGNORE. Other bits are unknown and rejected.

SET_POSITION_TARGET_LOCAL_NED (rover, :func:`parse_position_target`): frame
MAV_FRAME_LOCAL_NED (1); bits 1/2/4 x/y/z ignore, 8/16/32 vx/vy/vz ignore, 64/128/256
acceleration ignore, 512 force, 1024 yaw ignore, 2048 yaw rate ignore. The rover uses x, y and
vx, vy; a target with neither position nor velocity in the plane is rejected.

SET_POSITION_TARGET_LOCAL_NED and SET_POSITION_TARGET_GLOBAL_INT for the drone
(:func:`parse_local_target`, :func:`parse_global_target`) as PX4's ``mavlink_receiver.cpp``
reads them (``handle_message_set_position_target_local_ned`` / ``_global_int``): every ignored
field becomes NaN (as does a NaN in a used field: PX4 copies it through, and NaN means "not
controlled"); MAV_FRAME_BODY_NED rotates velocity and acceleration by the vehicle's attitude
(an ignored component counts as 0, and the whole group is NaN if any of its bits is set), its
position is NaN; other frames are refused; FORCE_SET with an acceleration is refused ("force not
supported"); nothing finite is refused. The result is a :class:`PositionTarget` with PX4's
``offboard_control_mode`` flags (position / velocity / acceleration: any finite component).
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

# PX4 ``offboard_control_mode`` flags a PositionTarget may carry (commander.OffboardFlags values;
# repeated here, not imported, so that this protocol module stays below the commander)
FLAG_POSITION, FLAG_VELOCITY, FLAG_ACCELERATION = 1, 2, 4
_POS_BITS = 1 | 2 | 4
_VEL_BITS = 8 | 16 | 32
_ACC_BITS = 64 | 128 | 256
_FORCE_SET = 512
_YAW_IGNORE, _YAW_RATE_IGNORE = 1024, 2048

_ATTITUDE_IGNORE = mavlink2.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
_THROTTLE_IGNORE = mavlink2.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
_ROLL_RATE_IGNORE = mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
_PITCH_RATE_IGNORE = mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
_YAW_RATE_IGNORE_ATT = mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE

QUAT_NORM_TOLERANCE = 1e-2
MAX_RATE = 20.0  # rad/s; beyond this a body rate is a corrupt value, not a command
MAX_COORD = 1.0e4  # m
MAX_SPEED = 50.0  # m/s
MAX_ACCEL = 100.0  # m/s^2
MAX_YAW = 100.0  # rad (a yaw is taken as given, PX4 wraps it; beyond this it is corrupt)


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
    if not mask & _ATTITUDE_IGNORE:
        qa = [float(c) for c in msg.q]
        if len(qa) != 4 or not all(map(math.isfinite, qa)):
            raise InvalidSetpoint(name, "q", "finite components", list(msg.q))
        w, x, y, z = qa
        norm = math.sqrt(sum((w * w, x * x, y * y, z * z)))
        if abs(norm - 1.0) > QUAT_NORM_TOLERANCE:
            raise InvalidSetpoint(
                name, "q", f"a unit quaternion (|q| = 1 +- {QUAT_NORM_TOLERANCE})", round(norm, 6)
            )
        q = (w / norm, x / norm, y / norm, z / norm)
    # each body rate [rad/s], None when its type_mask bit ignores it
    roll = pitch = yaw = None
    if not mask & _ROLL_RATE_IGNORE:
        roll = _finite(name, "body_roll_rate", msg.body_roll_rate, MAX_RATE)
    if not mask & _PITCH_RATE_IGNORE:
        pitch = _finite(name, "body_pitch_rate", msg.body_pitch_rate, MAX_RATE)
    if not mask & _YAW_RATE_IGNORE_ATT:
        yaw = _finite(name, "body_yaw_rate", msg.body_yaw_rate, MAX_RATE)
    thrust = None
    if not mask & _THROTTLE_IGNORE:
        t = float(msg.thrust)
        if not (0.0 <= t <= 1.0):
            raise InvalidSetpoint(name, "thrust", "a normalised value in [0, 1]", msg.thrust)
        thrust = t
    if q is None and thrust is None and roll is None and pitch is None and yaw is None:
        raise InvalidSetpoint(name, "type_mask", "at least one used field", mask)
    return AttitudeSetpoint(q, (roll, pitch, yaw), thrust, int(msg.time_boot_ms))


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


@dataclass(frozen=True)
class PositionTarget:
    """A drone's checked SET_POSITION_TARGET_*: LOCAL_NED position [m], velocity [m/s],
    acceleration [m/s^2] (NaN = not set), yaw [rad] and yaw rate [rad/s] (NaN = not set), and
    the ``offboard_control_mode`` flags they make (FLAG_POSITION | FLAG_VELOCITY | ...)."""

    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    acceleration: tuple[float, float, float]
    yaw: float
    yawspeed: float
    flags: int
    time_boot_ms: int


def _field(name: str, field: str, value, limit: float, ignored: bool) -> float:
    """A used field's value (NaN stays NaN: "not controlled"), NaN if ignored; +-inf and
    values beyond ``limit`` are corrupt and refused."""
    if ignored:
        return math.nan
    v = float(value)
    if math.isnan(v):
        return v
    if not math.isfinite(v) or abs(v) > limit:
        raise InvalidSetpoint(name, field, f"a finite number within +-{limit:g} or NaN", value)
    return v


def _rotate(r, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """r (3x3 rows) @ v in plain floats."""
    return tuple(r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2] for i in range(3))


def _target(name, mask, msg, position, frame_body, r_ned_frd) -> PositionTarget:
    """The velocity, acceleration, yaw and flags part shared by the local and global forms."""
    if mask & ~POS_KNOWN_BITS:
        raise InvalidSetpoint(name, "type_mask", f"only bits 0x{POS_KNOWN_BITS:03x}", mask)
    vel = tuple(
        _field(name, f, getattr(msg, f), MAX_SPEED, bool(mask & bit))
        for f, bit in (("vx", 8), ("vy", 16), ("vz", 32))
    )
    acc = tuple(
        _field(name, f, getattr(msg, f), MAX_ACCEL, bool(mask & bit))
        for f, bit in (("afx", 64), ("afy", 128), ("afz", 256))
    )
    if frame_body:
        # mavlink_receiver.cpp: R(q) of the vehicle attitude takes FRD to NED; an ignored
        # component counts as 0, and if any component is ignored the group is unset
        if mask & _VEL_BITS:
            vel = (math.nan,) * 3
        else:
            vel = _rotate(r_ned_frd, vel)
        if mask & _ACC_BITS:
            acc = (math.nan,) * 3
        else:
            acc = _rotate(r_ned_frd, acc)
    if mask & _FORCE_SET and any(map(math.isfinite, acc)):
        raise InvalidSetpoint(name, "type_mask", "no FORCE_SET (force not supported)", mask)
    yaw = _field(name, "yaw", msg.yaw, MAX_YAW, bool(mask & _YAW_IGNORE))
    yawspeed = _field(name, "yaw_rate", msg.yaw_rate, MAX_RATE, bool(mask & _YAW_RATE_IGNORE))
    flags = 0
    if any(map(math.isfinite, position)):
        flags |= FLAG_POSITION
    if any(map(math.isfinite, vel)):
        flags |= FLAG_VELOCITY
    if any(map(math.isfinite, acc)):
        flags |= FLAG_ACCELERATION
    if not flags:
        raise InvalidSetpoint(
            name, "type_mask", "a finite position, velocity or acceleration", mask
        )
    return PositionTarget(position, vel, acc, yaw, yawspeed, flags, int(msg.time_boot_ms))


def parse_local_target(msg, r_ned_frd) -> PositionTarget:
    """Check a drone's SET_POSITION_TARGET_LOCAL_NED (PX4 semantics, module docstring).

    ``r_ned_frd``: the vehicle's attitude as 3x3 rows (v_NED = R v_FRD), for MAV_FRAME_BODY_NED.
    """
    name = "SET_POSITION_TARGET_LOCAL_NED"
    frame = int(msg.coordinate_frame)
    if frame not in (mavlink2.MAV_FRAME_LOCAL_NED, mavlink2.MAV_FRAME_BODY_NED):
        raise InvalidSetpoint(
            name, "coordinate_frame", "1 (LOCAL_NED) or 8 (BODY_NED)", msg.coordinate_frame
        )
    mask = int(msg.type_mask)
    body = frame == mavlink2.MAV_FRAME_BODY_NED
    if body:
        position = (math.nan,) * 3
    else:
        position = tuple(
            _field(name, f, getattr(msg, f), MAX_COORD, bool(mask & bit))
            for f, bit in (("x", 1), ("y", 2), ("z", 4))
        )
    return _target(name, mask, msg, position, body, r_ned_frd)


def parse_global_target(msg, origin, home_alt: float) -> PositionTarget:
    """Check a drone's SET_POSITION_TARGET_GLOBAL_INT: latitude/longitude (degE7) projected
    about ``origin`` (a :class:`tetherkite.common.geodesy.GeodeticOrigin`, PX4's MapProjection
    about the EKF's reference), altitude AMSL (MAV_FRAME_GLOBAL_INT) or above home
    (GLOBAL_RELATIVE_ALT_INT, home at ``home_alt`` m AMSL). The position is used only when none
    of x, y, z is ignored, as in PX4; velocity and acceleration are LOCAL_NED."""
    name = "SET_POSITION_TARGET_GLOBAL_INT"
    frame = int(msg.coordinate_frame)
    if frame not in (mavlink2.MAV_FRAME_GLOBAL_INT, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
        raise InvalidSetpoint(
            name, "coordinate_frame", "5 (GLOBAL_INT) or 6 (GLOBAL_RELATIVE_ALT_INT)", frame
        )
    mask = int(msg.type_mask)
    position = (math.nan,) * 3
    if not mask & _POS_BITS:
        lat, lon = int(msg.lat_int) * 1e-7, int(msg.lon_int) * 1e-7
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise InvalidSetpoint(name, "lat_int/lon_int", "a latitude and longitude", (lat, lon))
        alt = _field(name, "alt", msg.alt, 1.0e5, False)
        if frame == mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT:
            alt += home_alt
        north, east, down = origin.to_local(lat, lon, alt)
        position = (float(north), float(east), float(down))
        if any(abs(c) > MAX_COORD for c in position if math.isfinite(c)):
            raise InvalidSetpoint(name, "lat_int/lon_int", f"within {MAX_COORD:g} m", position)
    return _target(name, mask, msg, position, False, None)
