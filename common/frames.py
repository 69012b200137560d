"""Frames and rotations, once for both ends: the vehicles' firmware and the ground client.

Frames (docs/interfaces.md):

- the sim's world is the paper's frame W, named ENU (x east, y north, z up); bodies are FLU
  (x forward, y left, z up), the paper's frame B;
- MAVLink uses LOCAL_NED (x north, y east, z down) and body FRD;
- vectors (position, velocity, force): ``(x, y, z)_ned = (y, x, -z)_enu``;
- attitude: the paper's angles (phi, theta, psi) of Eq. 3, Z-X-Y sequence in W/FLU, map to
  ``roll_frd = phi``, ``pitch_frd = -theta``, ``yaw_ned = pi/2 - psi``. A positive paper pitch
  tilts the thrust towards +X_B: nose down, a negative MAVLink pitch;
- the drone's heading frame H: W turned by the drone's yaw psi about Z_W (x_H = nose,
  y_H = left, z_H = up), in which the ground client's controllers read the tether force.

Rotations are exact: R_ned_frd = P R_enu_flu Q with P the ENU<->NED axis swap and
Q = diag(1, -1, -1) the FRD<->FLU flip, both their own inverses. Written out,
R_ned_frd = Rz(pi/2 - psi) Rx(phi) Ry(-theta), so the angle mapping above is exact for the
Z-X-Y angles. ATTITUDE reports the Z-Y-X (aerospace) Euler angles of the same quaternion, as PX4
does; the two sequences agree to first order (exactly for phi = 0).

Quaternions are (x, y, z, w) in pybullet's order and (w, x, y, z) in MAVLink's.

The firmware holds a rotation matrix R as its 9 entries row-major, ``rows`` =
(R00, R01, R02, R10, ..., R22) (``np.reshape(rows, (3, 3))`` is R): the functions named
``*_rows`` take or give that form.
"""

from __future__ import annotations

import math

import numpy as np

# ENU <-> NED swaps x and y and negates z; the matrix is its own inverse.
P_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
# FLU <-> FRD negates y and z; also its own inverse.
Q_FRD_FLU = np.diag([1.0, -1.0, -1.0])


def vec3_floats(v, name: str) -> tuple[float, float, float]:
    """A 3-vector's components as plain floats, checked finite (ValueError naming ``name``)."""
    try:
        x, y, z = (float(c) for c in v)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected 3 finite numbers, got {v!r}") from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise ValueError(f"{name}: expected 3 finite numbers, got {v!r}")
    return x, y, z


# -- vectors ----------------------------------------------------------------------------------


def enu_to_ned(v) -> np.ndarray:
    """``P_ENU_NED @ v``: a W vector (east, north, up) in LOCAL_NED (north, east, down).

    The swap is its own inverse, so :func:`ned_to_enu` is this same function."""
    return np.array((v[1], v[0], -v[2]), dtype=float)


ned_to_enu = enu_to_ned


def to_heading(v_world, psi: float) -> np.ndarray:
    """A W vector expressed in the heading frame H (x_H = nose, y_H = left, z_H = up):
    ``Rz(psi)^T v``."""
    c, s = math.cos(psi), math.sin(psi)
    x, y, z = v_world
    return np.array((c * x + s * y, -s * x + c * y, z), dtype=float)


def from_heading(v_heading, psi: float) -> np.ndarray:
    """A heading-frame vector expressed in W: ``Rz(psi) v``."""
    c, s = math.cos(psi), math.sin(psi)
    x, y, z = v_heading
    return np.array((c * x - s * y, s * x + c * y, z), dtype=float)


# -- angles -----------------------------------------------------------------------------------


def wrap_pi(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    w = math.fmod(a + math.pi, 2.0 * math.pi)
    if w <= 0.0:
        w += 2.0 * math.pi
    return w - math.pi


def yaw_paper_from_ned(yaw: float) -> float:
    """MAVLink yaw (from north, clockwise) -> paper yaw psi (from east, counter-clockwise); the
    map is its own inverse."""
    return wrap_pi(math.pi / 2.0 - yaw)


def yaw_rate_ned_from_paper(psi_rate: float) -> float:
    """Paper yaw rate (counter-clockwise about Z up) -> MAVLink body yaw rate (about z down)."""
    return -psi_rate


def attitude_paper_from_mavlink(
    roll: float, pitch: float, yaw: float
) -> tuple[float, float, float]:
    """MAVLink ATTITUDE (roll, pitch, yaw; FRD in NED) -> paper (phi, theta, psi)."""
    return roll, -pitch, yaw_paper_from_ned(yaw)


# -- rotations --------------------------------------------------------------------------------


def paper_rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_B^W of Eq. 3 = Rz(psi) Rx(phi) Ry(theta): body FLU -> world W (ENU).

    Its third column at phi = psi = 0 is (sin theta, 0, cos theta): a positive pitch tilts the
    thrust towards +X_B.
    """
    cph, sph = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cps, sps = math.cos(psi), math.sin(psi)
    rz = np.array([[cps, -sps, 0.0], [sps, cps, 0.0], [0.0, 0.0, 1.0]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cph, -sph], [0.0, sph, cph]])
    ry = np.array([[cth, 0.0, sth], [0.0, 1.0, 0.0], [-sth, 0.0, cth]])
    return rz @ rx @ ry


def quat_xyzw_rows(q) -> tuple[float, ...]:
    """The rotation matrix of a unit quaternion in pybullet order (x, y, z, w), as rows."""
    x, y, z, w = q
    return (
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    )  # fmt: skip


def rows_enu_flu_to_ned_frd(m) -> tuple[float, ...]:
    """R_ned_frd = P R_enu_flu Q for R as rows: P swaps rows 0 and 1 and negates row 2, Q
    negates columns 1 and 2. P and Q are their own inverses, so the same shuffle turns
    R_ned_frd back into R_enu_flu."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = m
    return (r10, -r11, -r12, r00, -r01, -r02, -r20, r21, r22)


def rows_to_quat_wxyz(m) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation given as rows (Shepperd's method: the
    largest of w, x, y, z is found first and divides the others, so none is lost to rounding;
    w >= 0)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = m
    t = r00 + r11 + r22
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = (0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s)
    elif r00 > r11 and r00 > r22:
        s = math.sqrt(1.0 + r00 - r11 - r22) * 2
        q = ((r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s)
    elif r11 > r22:
        s = math.sqrt(1.0 + r11 - r00 - r22) * 2
        q = ((r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s)
    else:
        s = math.sqrt(1.0 + r22 - r00 - r11) * 2
        q = ((r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s)
    w, x, y, z = q
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return w / n, x / n, y / n, z / n


def paper_euler_from_rows(m) -> tuple[float, float, float]:
    """(phi, theta, psi) of R = Rz(psi) Rx(phi) Ry(theta), the paper's Z-X-Y sequence (Eq. 3),
    for R as rows.

    From Eq. 3: R[2,1] = s(phi), R[2,0] = -c(phi) s(theta), R[2,2] = c(phi) c(theta),
    R[0,1] = -c(phi) s(psi), R[1,1] = c(phi) c(psi).
    """
    phi = math.asin(min(max(m[7], -1.0), 1.0))
    return phi, math.atan2(-m[6], m[8]), math.atan2(-m[1], m[4])


def zyx_euler_from_rows(m) -> tuple[float, float, float]:
    """Aerospace (roll, pitch, yaw) of R = Rz(yaw) Ry(pitch) Rx(roll), as MAVLink ATTITUDE,
    for R as rows."""
    pitch = math.asin(min(max(-m[6], -1.0), 1.0))
    return math.atan2(m[7], m[8]), pitch, math.atan2(m[3], m[0])


def body_rate_flu_rows(m, omega_world) -> tuple[float, float, float]:
    """Angular velocity in W -> body FLU axes, R^T omega, for R as rows."""
    wx, wy, wz = omega_world
    return (
        m[0] * wx + m[3] * wy + m[6] * wz,
        m[1] * wx + m[4] * wy + m[7] * wz,
        m[2] * wx + m[5] * wy + m[8] * wz,
    )


def attitude_target_quaternion(phi: float, theta: float, psi: float) -> np.ndarray:
    """SET_ATTITUDE_TARGET.q (w, x, y, z) of the paper's attitude: the rotation from LOCAL_NED
    into body FRD (i.e. the FRD -> NED rotation, PX4's q), ``P R Q`` with R of Eq. 3.

    Exact for any roll; for phi = 0 it equals the MAVLink Z-Y-X Euler quaternion of
    (phi, -theta, pi/2 - psi).
    """
    for name, v in (("phi", phi), ("theta", theta), ("psi", psi)):
        if not math.isfinite(v):
            raise ValueError(f"{name}: expected a finite angle in rad, got {v!r}")
    r_ned_frd = P_ENU_NED @ paper_rotation(phi, theta, psi) @ Q_FRD_FLU
    return np.array(rows_to_quat_wxyz(r_ned_frd.ravel().tolist()))


def paper_euler_of_attitude_quaternion(q_wxyz) -> tuple[float, float, float]:
    """The paper's (phi, theta, psi) of a MAVLink attitude quaternion (w, x, y, z; NED <- FRD):
    the inverse of :func:`attitude_target_quaternion`."""
    w, x, y, z = (float(c) for c in q_wxyz)
    return paper_euler_from_rows(rows_enu_flu_to_ned_frd(quat_xyzw_rows((x, y, z, w))))


def quat_z_onto(direction) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) turning +z onto a unit vector: the half-way quaternion
    (z x d, 1 + z . d), normalised; a half turn about x when d is (almost) -z."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, direction))
    if c < -0.999999:
        return (1.0, 0.0, 0.0, 0.0)
    axis = np.cross(z, direction)
    q = np.array([axis[0], axis[1], axis[2], 1.0 + c])
    return tuple((q / np.linalg.norm(q)).tolist())
