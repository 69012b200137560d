"""Ground-side frames (docs/interfaces.md), pinned by numbers and against pymavlink/autopilot."""

import math

import numpy as np
import pytest
from pymavlink.quaternion import Quaternion

from tetherkite.autopilot import frames as vehicle_frames
from tetherkite.mission import frames


def test_enu_ned_numbers():
    assert np.array_equal(frames.enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    assert np.array_equal(frames.ned_to_enu([2.0, 1.0, -3.0]), [1.0, 2.0, 3.0])
    assert np.array_equal(frames.ned_to_w([5.0, -1.0, 2.0]), vehicle_frames.ned_to_enu([5, -1, 2]))
    with pytest.raises(ValueError, match="3 finite"):
        frames.ned_to_w([1.0, 2.0])


@pytest.mark.parametrize(
    ("psi", "yaw_ned"),
    [(0.0, math.pi / 2), (math.pi / 2, 0.0), (math.pi, -math.pi / 2), (-math.pi / 2, math.pi)],
)
def test_yaw_numbers(psi, yaw_ned):
    # paper yaw 0 = nose east = MAVLink yaw +90 deg; paper +90 = north = MAVLink 0
    assert frames.yaw_ned_from_paper(psi) == pytest.approx(yaw_ned)
    assert frames.wrap_pi(frames.yaw_paper_from_ned(yaw_ned) - psi) == pytest.approx(0.0)


def test_paper_rotation_eq3_third_column():
    # phi = psi = 0: third column [sin theta, 0, cos theta], positive pitch tilts thrust to +X_B
    r = frames.paper_rotation(0.0, 0.1005, 0.0)
    assert np.allclose(r[:, 2], [math.sin(0.1005), 0.0, math.cos(0.1005)])
    assert np.allclose(r, vehicle_frames.matrix_from_paper_euler(0.0, 0.1005, 0.0))


@pytest.mark.parametrize("theta", [-0.3, 0.0, 0.1005, 0.4])
@pytest.mark.parametrize("psi", [-2.5, 0.0, 0.7, math.pi])
def test_attitude_quaternion_matches_mavlink_euler(theta, psi):
    q = frames.attitude_target_quaternion(0.0, theta, psi)
    roll, pitch, yaw = frames.attitude_mavlink_from_paper(0.0, theta, psi)
    assert pitch == -theta  # positive paper pitch = nose down = negative MAVLink pitch
    ref = np.array(Quaternion([roll, pitch, yaw]).q)
    ref = ref if ref[0] >= 0 else -ref
    assert np.allclose(q, ref, atol=1e-12)
    assert np.allclose(frames.euler_from_quaternion(q), (roll, pitch, frames.wrap_pi(yaw)))


def test_quaternion_rotates_ned_into_frd_with_roll():
    phi, theta, psi = 0.2, -0.15, 1.1
    q = frames.attitude_target_quaternion(phi, theta, psi)
    r_ned_frd = vehicle_frames.quat_wxyz_to_matrix(q)  # body FRD -> NED
    r_enu_flu = frames.paper_rotation(phi, theta, psi)
    # the body's nose (x) and thrust (-z FRD = +z FLU) agree in both descriptions
    assert np.allclose(frames.ned_to_w(np.array(r_ned_frd)[:, 0]), r_enu_flu[:, 0])
    assert np.allclose(frames.ned_to_w(-np.array(r_ned_frd)[:, 2]), r_enu_flu[:, 2])
    # the vehicle side reads the same quaternion back as the same paper attitude
    back = vehicle_frames.paper_euler_from_matrix(
        vehicle_frames.r_ned_frd_to_enu_flu(vehicle_frames.quat_wxyz_to_matrix(q))
    )
    assert np.allclose(back, (phi, theta, psi))


def test_attitude_from_mavlink_inverts():
    phi, theta, psi = frames.attitude_from_mavlink(0.01, -0.1005, math.pi / 2)
    assert (phi, theta) == (0.01, 0.1005) and psi == pytest.approx(0.0)
    assert frames.yaw_rate_ned_from_paper(0.3) == -0.3


def test_heading_frame():
    # nose pointing north (psi = 90 deg): a force towards west is a force to the LEFT (+y_H)
    v = frames.to_heading([-1.0, 0.0, 2.0], math.pi / 2)
    assert np.allclose(v, [0.0, 1.0, 2.0])
    assert np.allclose(frames.from_heading(v, math.pi / 2), [-1.0, 0.0, 2.0])
