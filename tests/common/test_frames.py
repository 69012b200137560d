"""The one frames module of both ends (common/frames.py, docs/interfaces.md): pinned by numbers,
against scipy's rotations and pymavlink's quaternion."""

import math

import numpy as np
import pytest
from pymavlink.quaternion import Quaternion
from scipy.spatial.transform import Rotation

from tetherkite.common import frames


def _unit_quats(n, seed=7):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _matrix_wxyz(q):
    """Rotation matrix of a MAVLink quaternion (w, x, y, z), by scipy (scalar last)."""
    w, x, y, z = q
    return Rotation.from_quat([x, y, z, w]).as_matrix()


# -- vectors ----------------------------------------------------------------------------------


def test_enu_ned_numbers():
    assert np.array_equal(frames.enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    assert np.array_equal(frames.ned_to_enu([2.0, 1.0, -3.0]), [1.0, 2.0, 3.0])
    assert np.array_equal(frames.ned_to_enu(frames.enu_to_ned([4, -5, 6])), [4, -5, 6])
    for v in np.random.default_rng(3).normal(size=(50, 3)):
        assert np.array_equal(frames.enu_to_ned(v), frames.P_ENU_NED @ v)
        assert np.array_equal(frames.enu_to_ned(tuple(v.tolist())), frames.P_ENU_NED @ v)


def test_vec3_floats_checks_three_finite_numbers():
    assert frames.vec3_floats(np.array([1, 2, 3]), "v") == (1.0, 2.0, 3.0)
    assert all(type(c) is float for c in frames.vec3_floats(np.arange(3.0), "v"))
    for bad in ([1.0, 2.0], [1.0, 2.0, 3.0, 4.0], [1.0, 2.0, math.nan], (math.inf, 0, 0), "abc"):
        with pytest.raises(ValueError, match="velocity: expected 3 finite numbers"):
            frames.vec3_floats(bad, "velocity")


def test_heading_frame():
    # nose pointing north (psi = 90 deg): a force towards west is a force to the LEFT (+y_H)
    v = frames.to_heading([-1.0, 0.0, 2.0], math.pi / 2)
    assert np.allclose(v, [0.0, 1.0, 2.0])
    assert np.allclose(frames.from_heading(v, math.pi / 2), [-1.0, 0.0, 2.0])
    # H is W turned by psi about Z_W: the yaw-only Eq. 3 rotation
    v_w, psi = np.array([0.3, -1.2, 0.5]), 2.2
    assert np.allclose(frames.to_heading(v_w, psi), frames.paper_rotation(0, 0, psi).T @ v_w)


# -- angles -----------------------------------------------------------------------------------


def test_wrap_pi_is_the_nearest_angle_in_the_half_open_interval():
    assert frames.wrap_pi(math.pi) == math.pi
    assert frames.wrap_pi(-math.pi) == math.pi
    assert frames.wrap_pi(1.5 * math.pi) == pytest.approx(-0.5 * math.pi)
    for a in np.random.default_rng(4).uniform(-30.0, 30.0, 500):
        w = frames.wrap_pi(float(a))
        assert -math.pi < w <= math.pi
        turns = (a - w) / (2.0 * math.pi)  # a whole number of turns apart
        assert turns == pytest.approx(round(turns), abs=1e-12)


@pytest.mark.parametrize(
    ("psi", "yaw_ned"),
    [(0.0, math.pi / 2), (math.pi / 2, 0.0), (math.pi, -math.pi / 2), (-math.pi / 2, math.pi)],
)
def test_yaw_numbers(psi, yaw_ned):
    # paper yaw 0 = nose east = MAVLink yaw +90 deg; paper +90 = north = MAVLink 0; the map is
    # its own inverse, so it pins both directions
    assert frames.wrap_pi(frames.yaw_paper_from_ned(yaw_ned) - psi) == pytest.approx(0.0)
    assert frames.wrap_pi(frames.yaw_paper_from_ned(psi) - yaw_ned) == pytest.approx(0.0)


def test_attitude_from_mavlink_inverts():
    phi, theta, psi = frames.attitude_paper_from_mavlink(0.01, -0.1005, math.pi / 2)
    assert (phi, theta) == (0.01, 0.1005) and psi == pytest.approx(0.0)
    assert frames.yaw_rate_ned_from_paper(0.3) == -0.3


# -- rotations --------------------------------------------------------------------------------


def test_paper_rotation_is_eq3_z_x_y():
    # phi = psi = 0: third column [sin theta, 0, cos theta], positive pitch tilts thrust to +X_B
    r = frames.paper_rotation(0.0, 0.1005, 0.0)
    assert np.allclose(r[:, 2], [math.sin(0.1005), 0.0, math.cos(0.1005)])
    for phi, theta, psi in np.random.default_rng(5).uniform(-3.0, 3.0, (50, 3)):
        expect = Rotation.from_euler("ZXY", [psi, phi, theta]).as_matrix()  # Rz Rx Ry
        assert np.allclose(frames.paper_rotation(phi, theta, psi), expect, atol=1e-14)


@pytest.mark.parametrize(
    "phi,theta,psi", [(0.0, 0.1005, 0.0), (0.1, -0.2, 0.7), (-0.3, 0.25, -2.9), (0.2, -0.15, 1.1)]
)
def test_attitude_quaternion_maps_the_paper_angles_exactly_to_frd(phi, theta, psi):
    q = frames.attitude_target_quaternion(phi, theta, psi)
    r_ned_frd = _matrix_wxyz(q)  # body FRD -> NED
    # exact: R_ned_frd = Rz(pi/2 - psi) Rx(phi) Ry(-theta), the contract's mapping
    assert np.allclose(r_ned_frd, frames.paper_rotation(phi, -theta, math.pi / 2 - psi))
    # the body's nose (x) and thrust (-z FRD = +z FLU) agree in both descriptions
    r_enu_flu = frames.paper_rotation(phi, theta, psi)
    assert np.allclose(frames.ned_to_enu(r_ned_frd[:, 0]), r_enu_flu[:, 0])
    assert np.allclose(frames.ned_to_enu(-r_ned_frd[:, 2]), r_enu_flu[:, 2])
    # the vehicle reads the same quaternion back as the same paper attitude
    assert np.allclose(frames.paper_euler_of_attitude_quaternion(q), (phi, theta, psi))


def test_paper_angles_of_a_sim_quaternion():
    # a pure pitch theta about Y_B tilts the body z axis to [sin th, 0, cos th] (the video and
    # the Fig. 7 plot read the drone's attitude so)
    th, yaw = 0.1, 0.7
    rows = frames.quat_xyzw_rows((0.0, math.sin(th / 2), 0.0, math.cos(th / 2)))
    assert frames.paper_euler_from_rows(rows) == pytest.approx((0.0, th, 0.0))
    rows = frames.quat_xyzw_rows((0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))
    assert frames.paper_euler_from_rows(rows) == pytest.approx((0.0, 0.0, yaw))


def test_positive_paper_pitch_is_nose_down():
    q = frames.attitude_target_quaternion(0.0, 0.1005, 0.0)
    w, x, y, z = q
    roll, pitch, yaw = frames.zyx_euler_from_rows(frames.quat_xyzw_rows((x, y, z, w)))
    assert pitch == pytest.approx(-0.1005, abs=1e-9)
    assert roll == pytest.approx(0.0, abs=1e-9)
    assert yaw == pytest.approx(math.pi / 2, abs=1e-9)  # body x = east: heading 90 deg


@pytest.mark.parametrize("theta", [-0.3, 0.0, 0.1005, 0.4])
@pytest.mark.parametrize("psi", [-2.5, 0.0, 0.7, math.pi])
def test_attitude_quaternion_matches_mavlink_euler(theta, psi):
    q = frames.attitude_target_quaternion(0.0, theta, psi)
    roll, pitch, yaw = 0.0, -theta, math.pi / 2 - psi  # the contract's mapping for phi = 0
    ref = np.array(Quaternion([roll, pitch, yaw]).q)
    ref = ref if ref[0] >= 0 else -ref
    assert np.allclose(q, ref, atol=1e-12)
    w, x, y, z = q
    got = frames.zyx_euler_from_rows(frames.quat_xyzw_rows((x, y, z, w)))
    assert np.allclose(got, (roll, pitch, frames.wrap_pi(yaw)))
    back = frames.attitude_paper_from_mavlink(*got)
    assert np.allclose(back[:2], (0.0, theta))
    assert frames.wrap_pi(back[2] - psi) == pytest.approx(0.0, abs=1e-12)


def test_rotation_rows_against_scipy():
    omega = np.random.default_rng(8).normal(size=(200, 3))
    p, q_flip = frames.P_ENU_NED, frames.Q_FRD_FLU
    for q, w in zip(_unit_quats(200), omega, strict=True):
        r = Rotation.from_quat(q).as_matrix()  # scipy and pybullet: (x, y, z, w)
        rows = frames.quat_xyzw_rows(q.tolist())
        assert np.allclose(np.array(rows).reshape(3, 3), r, atol=1e-14)
        # Z-X-Y angles of Eq. 3 rebuild the rotation (every rotation has them)
        assert np.allclose(frames.paper_rotation(*frames.paper_euler_from_rows(rows)), r)
        m_ned = p @ np.array(rows).reshape(3, 3) @ q_flip
        rows_ned = frames.rows_enu_flu_to_ned_frd(rows)
        assert np.array_equal(np.array(rows_ned).reshape(3, 3), m_ned)
        assert frames.rows_enu_flu_to_ned_frd(rows_ned) == rows  # its own inverse
        # MAVLink's Z-Y-X angles rebuild it too
        roll, pitch, yaw = frames.zyx_euler_from_rows(rows_ned)
        assert np.allclose(Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix(), m_ned)
        # R^T omega: numpy's product may round differently (fused multiply-add), not more
        assert np.allclose(frames.body_rate_flu_rows(rows, w.tolist()), r.T @ w, atol=1e-15)
        q_mav = frames.rows_to_quat_wxyz(rows_ned)
        assert np.allclose(_matrix_wxyz(q_mav), m_ned, atol=1e-12)
        assert q_mav[0] >= 0.0


@pytest.mark.parametrize("axis", [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, -2, 3)])
@pytest.mark.parametrize("angle", [0.0, 1.0, 2.5, math.pi - 1e-9, math.pi])
def test_shepperd_every_branch(axis, angle):
    # half turns have trace -1: each diagonal element in turn is the largest (branches x, y, z)
    rot = Rotation.from_rotvec(angle * np.array(axis, dtype=float) / np.linalg.norm(axis))
    m = rot.as_matrix()
    q = frames.rows_to_quat_wxyz(m.ravel().tolist())
    ref = np.roll(rot.as_quat(), 1)  # (w, x, y, z)
    assert np.allclose(q, ref, atol=1e-12) or np.allclose(q, -ref, atol=1e-12)
    assert q[0] >= 0.0
    assert np.allclose(_matrix_wxyz(q), m, atol=1e-12)


def test_quat_z_onto_turns_plus_z_onto_the_direction():
    z = np.array([0.0, 0.0, 1.0])
    dirs = np.random.default_rng(6).normal(size=(100, 3))
    for d in [*dirs / np.linalg.norm(dirs, axis=1, keepdims=True), z, -z]:
        q = frames.quat_z_onto(d)
        assert math.isclose(float(np.linalg.norm(q)), 1.0, rel_tol=1e-12)
        assert np.allclose(Rotation.from_quat(q).apply(z), d, atol=1e-12)
    assert frames.quat_z_onto(z) == (0.0, 0.0, 0.0, 1.0)
