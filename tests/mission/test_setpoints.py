"""The client's setpoint messages are what PX4 reads: decoded from the wire, the quaternion is
the paper attitude in NED/FRD, only PX4's mask bits are used, the thrust is 0..1."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from tetherkite.mission import setpoints

MAV = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)


def _wire(msg):
    return MAV.parse_buffer(msg.pack(MAV))[0]


def _euler_zyx(q):
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(2 * (w * y - z * x))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def test_positive_paper_pitch_is_nose_down_and_paper_yaw_zero_faces_east():
    m = _wire(setpoints.attitude_target(1234, (1, 1), (0.0, 0.1, 0.0), 0.4))
    roll, pitch, yaw = _euler_zyx(m.q)
    assert roll == pytest.approx(0.0, abs=1e-9)
    assert pitch == pytest.approx(-0.1, abs=1e-6)  # FRD: nose down
    assert yaw == pytest.approx(math.pi / 2, abs=1e-6)  # X_W is east
    assert np.linalg.norm(m.q) == pytest.approx(1.0, abs=1e-6)
    assert m.time_boot_ms == 1234 and (m.target_system, m.target_component) == (1, 1)
    assert m.type_mask == 1 | 2 | 4 and m.thrust == pytest.approx(0.4)


def test_yaw_rate_mode_keeps_the_yaw_rate_bit_clear_and_flips_the_sign():
    m = _wire(setpoints.attitude_target(0, (1, 1), (0.0, 0.0, 0.3), 0.5, yaw_rate=0.2))
    assert m.type_mask == 1 | 2
    assert m.body_yaw_rate == pytest.approx(-0.2)  # counter-clockwise about Z up: negative in FRD


@pytest.mark.parametrize("thrust, sent", [(-0.3, 0.0), (1.7, 1.0), (0.62, 0.62)])
def test_thrust_is_kept_in_px4s_range(thrust, sent):
    m = _wire(setpoints.attitude_target(0, (1, 1), (0.0, 0.0, 0.0), thrust))
    assert m.thrust == pytest.approx(sent)


def test_rover_gets_a_velocity_only_target_in_ned():
    m = _wire(setpoints.rover_velocity_target(40, (2, 1), (-0.7, 0.3)))
    assert (m.target_system, m.coordinate_frame) == (2, mavlink.MAV_FRAME_LOCAL_NED)
    assert (m.vx, m.vy, m.vz) == pytest.approx((0.3, -0.7, 0.0))  # north = y_W, east = x_W
    ignored = {0, 1, 2, 6, 7, 8, 10, 11}  # position, acceleration, yaw, yaw rate
    assert {b for b in range(16) if m.type_mask >> b & 1} == ignored


def test_non_finite_attitude_raises_as_before():
    with pytest.raises(ValueError, match="theta"):
        setpoints.attitude_target(0, (1, 1), (0.0, math.nan, 0.0), 0.5)
