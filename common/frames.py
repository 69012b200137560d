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

The firmware's per-physics-step path (240 Hz) works on a rotation given as 9 plain floats,
row-major (``rows``): on 3-vectors and 3x3 matrices plain float arithmetic is several times
cheaper than numpy's per-call overhead. The forms taking angles build on the same functions.
"""

from __future__ import annotations

import math

import numpy as np

# ENU <-> NED swaps x and y and negates z; the matrix is its own inverse.
P_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
# FLU <-> FRD negates y and z; also its own inverse.
Q_FRD_FLU = np.diag([1.0, -1.0, -1.0])


def vec3_floats(v, name: str) -> tuple[float, float, float]:
    """A 3-vector's components as plain floats, checked finite (ValueError naming ``name``).

    A float64 array of shape (3,) or a tuple of three floats (pybullet's, the common cases) is
    checked with math.isfinite on its three floats: a numpy reduction costs several times more
    on three numbers."""
    if type(v) is np.ndarray and v.shape == (3,) and v.dtype == np.float64:
        x, y, z = v.tolist()
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(z):
            return x, y, z
    elif type(v) is tuple and len(v) == 3 and all(type(c) is float for c in v):
        x, y, z = v
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(z):
            return x, y, z
    else:
        a = np.asarray(v, dtype=float)
        if a.shape == (3,) and np.all(np.isfinite(a)):
            x, y, z = a.tolist()
            return x, y, z
    raise ValueError(f"{name}: expected 3 finite numbers, got {v!r}")


# -- vectors ----------------------------------------------------------------------------------


def enu_to_ned(v) -> np.ndarray:
    """Position, velocity or force vector W (east, north, up) -> LOCAL_NED (north, east, down)."""
    return np.array(swap_enu_ned(*vec3_floats(v, "enu vector")))


def ned_to_enu(v) -> np.ndarray:
    """LOCAL_NED vector (north, east, down) -> W (east, north, up)."""
    return np.array(swap_enu_ned(*vec3_floats(v, "ned vector")))


def swap_enu_ned(x: float, y: float, z: float) -> tuple[float, float, float]:
    """``P_ENU_NED @ (x, y, z)`` for finite floats, the same bits: the swap, with a zero
    component always +0.0 as the matrix product's sums of signed zeros give it."""
    return y + 0.0, x + 0.0, 0.0 - z


def enu_to_ned_floats(v) -> tuple[float, float, float]:
    """The ENU -> NED swap as plain floats, unchecked (the firmware's telemetry builders).

    Not :func:`swap_enu_ned` to the bit: a plain negation gives -0.0 for a zero up component
    where the matrix product's sums give +0.0. The telemetry has always been packed from these
    values (its float32 fields keep the sign), so the two stay apart."""
    x, y, z = v
    return float(y), float(x), -float(z)


def to_heading(v_world, psi: float) -> np.ndarray:
    """A W vector expressed in the heading frame H (x_H = nose, y_H = left, z_H = up)."""
    return np.array(to_heading_floats(v_world, psi))


def to_heading_floats(v_world, psi: float) -> tuple[float, float, float]:
    """:func:`to_heading` as three plain floats (the same operations, the same bits)."""
    x, y, z = vec3_floats(v_world, "world vector")
    c, s = math.cos(psi), math.sin(psi)
    return c * x + s * y, -s * x + c * y, z


def from_heading(v_heading, psi: float) -> np.ndarray:
    """A heading-frame vector expressed in W."""
    x, y, z = vec3_floats(v_heading, "heading vector")
    c, s = math.cos(psi), math.sin(psi)
    return np.array([c * x - s * y, s * x + c * y, z])


# -- angles -----------------------------------------------------------------------------------


def wrap_pi(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    # Through fmod of a + pi, which rounds an angle already in range in its last bits where
    # math.remainder would not: the firmware's attitude loop has always wrapped so and the
    # simulated flights (truth.npz) depend on those bits; the ground client's outputs do not.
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
    return np.array(paper_rotation_rows(phi, theta, psi)).reshape(3, 3)


def paper_rotation_rows(phi: float, theta: float, psi: float) -> tuple[float, ...]:
    """:func:`paper_rotation` as 9 floats, row-major (the same expressions)."""
    cph, sph = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cps, sps = math.cos(psi), math.sin(psi)
    return (
        cps * cth - sph * sps * sth, -cph * sps, cps * sth + sph * sps * cth,
        cth * sps + cps * sph * sth, cph * cps, sps * sth - cps * cth * sph,
        -cph * sth, sph, cph * cth,
    )  # fmt: skip


def quat_xyzw_rows(q) -> tuple[float, ...]:
    """Rotation matrix of a unit quaternion in pybullet order (x, y, z, w), as 9 floats
    (r00, r01, r02, r10, ..., r22)."""
    x, y, z, w = q
    return (
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    )  # fmt: skip


def rows_enu_flu_to_ned_frd(m) -> tuple[float, ...]:
    """R_ned_frd = P R_enu_flu Q written out for 9 floats: P swaps rows 0 and 1 and negates
    row 2, Q negates columns 1 and 2 (all exact). P and Q are their own inverses, so the same
    shuffle turns R_ned_frd back into R_enu_flu."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = m
    return (r10, -r11, -r12, r00, -r01, -r02, -r20, r21, r22)


def rows_to_quat_wxyz(m) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation given as 9 floats (Shepperd's method: the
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


def matrix_to_quat_wxyz(r) -> np.ndarray:
    """:func:`rows_to_quat_wxyz` of a 3x3 rotation matrix, as an array."""
    return np.array(rows_to_quat_wxyz(np.asarray(r, dtype=float).ravel().tolist()))


def paper_euler_from_rows(m) -> tuple[float, float, float]:
    """(phi, theta, psi) of R = Rz(psi) Rx(phi) Ry(theta), the paper's Z-X-Y sequence (Eq. 3),
    for R given as 9 floats.

    From Eq. 3: R[2,1] = s(phi), R[2,0] = -c(phi) s(theta), R[2,2] = c(phi) c(theta),
    R[0,1] = -c(phi) s(psi), R[1,1] = c(phi) c(psi).
    """
    s_phi = m[7]
    phi = math.asin(-1.0 if s_phi < -1.0 else 1.0 if s_phi > 1.0 else s_phi)
    return phi, math.atan2(-m[6], m[8]), math.atan2(-m[1], m[4])


def paper_yaw_of_quat_xyzw(q) -> float:
    """psi of the paper's Z-X-Y angles (Eq. 3) straight from a quaternion (x, y, z, w):
    atan2(-R[0,1], R[1,1]), the two entries it needs and no others."""
    x, y, z, w = q
    return math.atan2(-(2 * (x * y - z * w)), 1 - 2 * (x * x + z * z))


def zyx_euler_from_rows(m) -> tuple[float, float, float]:
    """Aerospace (roll, pitch, yaw) of R = Rz(yaw) Ry(pitch) Rx(roll), as MAVLink ATTITUDE,
    for R given as 9 floats."""
    s_pitch = -m[6]
    pitch = math.asin(-1.0 if s_pitch < -1.0 else 1.0 if s_pitch > 1.0 else s_pitch)
    return math.atan2(m[7], m[8]), pitch, math.atan2(m[3], m[0])


def zyx_euler_from_matrix(r) -> tuple[float, float, float]:
    """:func:`zyx_euler_from_rows` of a 3x3 rotation matrix."""
    return zyx_euler_from_rows(np.asarray(r, dtype=float).ravel().tolist())


def body_rate_flu_rows(m, omega_world) -> tuple[float, float, float]:
    """Angular velocity in W -> body FLU axes, R^T omega, for R given as 9 floats."""
    wx, wy, wz = omega_world
    return (
        m[0] * wx + m[3] * wy + m[6] * wz,
        m[1] * wx + m[4] * wy + m[7] * wz,
        m[2] * wx + m[5] * wy + m[8] * wz,
    )


def attitude_target_quaternion(phi: float, theta: float, psi: float) -> np.ndarray:
    """SET_ATTITUDE_TARGET.q (w, x, y, z) of the paper's attitude: the rotation from LOCAL_NED
    into body FRD (i.e. the FRD -> NED rotation, PX4's q).

    Eq. 3's rotation re-expressed between NED and FRD, so it is exact for any roll; for phi = 0
    it equals the MAVLink Z-Y-X Euler quaternion of (phi, -theta, pi/2 - psi).
    """
    return np.array(attitude_target_quaternion_floats(phi, theta, psi))


def attitude_target_quaternion_floats(phi: float, theta: float, psi: float) -> tuple:
    """:func:`attitude_target_quaternion` as a tuple of floats (no array: the ground client's
    setpoint at each tick)."""
    for name, v in (("phi", phi), ("theta", theta), ("psi", psi)):
        if not math.isfinite(v):
            raise ValueError(f"{name}: expected a finite angle in rad, got {v!r}")
    # P R Q in plain floats: each entry is one of R's, signed, and a zero one +0.0 as the
    # matrix products' sums (starting from +0.0) give it, so the quaternion has the same bits
    m = rows_enu_flu_to_ned_frd(paper_rotation_rows(phi, theta, psi))
    return rows_to_quat_wxyz([v + 0.0 for v in m])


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
