"""The two setpoint messages the ground client sends, built as PX4 reads them.

- SET_ATTITUDE_TARGET: quaternion rotating LOCAL_NED into body FRD from the paper's attitude
  (φ, θ, ψ in W/FLU, Eq. 3), thrust normalised 0..1, the body roll and pitch rates ignored, the
  yaw rate given (the paper's experiment commands a yaw *rate*) or ignored.
- SET_POSITION_TARGET_LOCAL_NED: a velocity in the plane for the rover (position, acceleration,
  yaw and yaw rate ignored), the Eq. 20 reference velocity.

Only fields and mask bits PX4 accepts are used, so the same client can fly PX4.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from tetherkite.common import frames
from tetherkite.common.setpoint_fields import local_ned_plane_target

# POSITION_TARGET_TYPEMASK for a plane velocity: vx vy vz used; position, acceleration, yaw and
# yaw rate ignored
VELOCITY_ONLY_MASK = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)


_ATTITUDE_MASK = (
    mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
    | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
)
_ATTITUDE_MASK_NO_YAW_RATE = _ATTITUDE_MASK | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
_SET_ATTITUDE_TARGET = mavlink.MAVLink_set_attitude_target_message
_SET_POSITION_TARGET_LOCAL_NED = mavlink.MAVLink_set_position_target_local_ned_message


def attitude_target(
    boot_ms: int,
    target: tuple[int, int],
    attitude: tuple[float, float, float],
    thrust: float,
    yaw_rate: float | None = None,
) -> mavlink.MAVLink_set_attitude_target_message:
    """SET_ATTITUDE_TARGET for the paper attitude (φ, θ, ψ) [rad], thrust 0..1, yaw rate [rad/s,
    counter-clockwise about Z_W] or None."""
    q = frames.attitude_target_quaternion(*attitude).tolist()
    if yaw_rate is None:
        mask, body_yaw_rate = _ATTITUDE_MASK_NO_YAW_RATE, 0.0
    else:
        mask, body_yaw_rate = _ATTITUDE_MASK, frames.yaw_rate_ned_from_paper(float(yaw_rate))
    thrust = min(1.0, max(0.0, float(thrust)))
    return _SET_ATTITUDE_TARGET(boot_ms, *target, mask, q, 0.0, 0.0, body_yaw_rate, thrust)


def rover_velocity_target(
    boot_ms: int, target: tuple[int, int], velocity_w
) -> mavlink.MAVLink_set_position_target_local_ned_message:
    """SET_POSITION_TARGET_LOCAL_NED asking the rover for a plane velocity given in W [m/s]."""
    north, east, _ = frames.enu_to_ned((velocity_w[0], velocity_w[1], 0.0)).tolist()
    fields = local_ned_plane_target(boot_ms, *target, VELOCITY_ONLY_MASK, vx=north, vy=east)
    return _SET_POSITION_TARGET_LOCAL_NED(*fields)
