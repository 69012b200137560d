"""Conversions between the sim's frames and MAVLink's: the only place the vehicle side does it.

Sim world W is ENU (x east, y north, z up), bodies are FLU (x forward, y left, z up).
MAVLink uses LOCAL_NED (x north, y east, z down) and body FRD. docs/interfaces.md fixes:

- vectors (position, velocity, force): ``(x, y, z)_ned = (y, x, -z)_enu``;
- attitude: paper angles (phi, theta, psi) of Eq. 3, Z-X-Y sequence in W/FLU, map to
  ``roll_frd = phi``, ``pitch_frd = -theta``, ``yaw_ned = pi/2 - psi``.

Rotations are exact: R_ned_frd = P R_enu_flu Q with P the ENU->NED axis swap and
Q = diag(1, -1, -1) the FRD->FLU flip. Written out, R_ned_frd = Rz(pi/2 - psi) Rx(phi) Ry(-theta),
so the mapping above is exact for the Z-X-Y angles. ATTITUDE reports the Z-Y-X (aerospace) Euler
angles of the same quaternion, as PX4 does; the two sequences agree to first order.

Quaternions here are numpy arrays; pybullet order is (x, y, z, w), MAVLink order is (w, x, y, z).

The firmware's per-physics-step path (240 Hz) uses the ``*_rows`` forms: a rotation as 9 plain
floats, row-major. On 3-vectors and 3x3 matrices plain float arithmetic is several times cheaper
than numpy's per-call overhead; the numpy forms below are built on the same formulas.
"""

from __future__ import annotations

import math

import numpy as np

from tetherkite.common.rotation import paper_rotation

# ENU <-> NED is a symmetric permutation with a sign: its own inverse.
P_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
Q_FRD_FLU = np.diag([1.0, -1.0, -1.0])


def enu_to_ned(v) -> np.ndarray:
    """Position, velocity or force vector: (x, y, z)_ned = (y, x, -z)_enu."""
    v = np.asarray(v, dtype=float)
    return np.array([v[1], v[0], -v[2]])


def enu_to_ned_floats(v) -> tuple[float, float, float]:
    """:func:`enu_to_ned` as plain floats (telemetry builders)."""
    x, y, z = v
    return float(y), float(x), -float(z)


def ned_to_enu(v) -> np.ndarray:
    """Inverse of :func:`enu_to_ned` (the map is its own inverse)."""
    return enu_to_ned(v)


def flu_to_frd(v) -> np.ndarray:
    """Body vector (e.g. angular rate) FLU -> FRD: (x, -y, -z)."""
    v = np.asarray(v, dtype=float)
    return np.array([v[0], -v[1], -v[2]])


frd_to_flu = flu_to_frd


def wrap_pi(a: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    w = math.fmod(a + math.pi, 2.0 * math.pi)
    if w <= 0.0:
        w += 2.0 * math.pi
    return w - math.pi


def quat_xyzw_rows(q) -> tuple[float, ...]:
    """Rotation matrix of a unit quaternion in pybullet order (x, y, z, w), as 9 floats
    (r00, r01, r02, r10, ..., r22)."""
    x, y, z, w = q
    return (
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    )  # fmt: skip


def quat_xyzw_to_matrix(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion in pybullet order (x, y, z, w)."""
    return np.array(quat_xyzw_rows([float(c) for c in q])).reshape(3, 3)


def paper_yaw_of_quat_xyzw(q) -> float:
    """psi of the paper's Z-X-Y angles (Eq. 3) straight from a quaternion (x, y, z, w):
    atan2(-R[0,1], R[1,1]), the two entries it needs and no others."""
    x, y, z, w = q
    return math.atan2(-(2 * (x * y - z * w)), 1 - 2 * (x * x + z * z))


def rows_to_quat_wxyz(m) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation given as 9 floats (Shepperd's method,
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


def matrix_to_quat_wxyz(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method, w >= 0)."""
    return np.array(rows_to_quat_wxyz(np.asarray(r, dtype=float).ravel().tolist()))


def quat_wxyz_to_matrix(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion in MAVLink order (w, x, y, z)."""
    w, x, y, z = (float(c) for c in q)
    return quat_xyzw_to_matrix((x, y, z, w))


def r_enu_flu_to_ned_frd(r_enu_flu: np.ndarray) -> np.ndarray:
    """R_ned_frd = P R_enu_flu Q (rotates body FRD vectors into LOCAL_NED)."""
    return P_ENU_NED @ r_enu_flu @ Q_FRD_FLU


def r_ned_frd_to_enu_flu(r_ned_frd: np.ndarray) -> np.ndarray:
    """Inverse of :func:`r_enu_flu_to_ned_frd` (P and Q are their own inverses)."""
    return P_ENU_NED @ r_ned_frd @ Q_FRD_FLU


def paper_euler_from_matrix(r: np.ndarray) -> tuple[float, float, float]:
    """(phi, theta, psi) of R = Rz(psi) Rx(phi) Ry(theta), the paper's Z-X-Y sequence (Eq. 3).

    From Eq. 3: R[2,1] = s(phi), R[2,0] = -c(phi) s(theta), R[2,2] = c(phi) c(theta),
    R[0,1] = -c(phi) s(psi), R[1,1] = c(phi) c(psi).
    """
    phi = math.asin(max(-1.0, min(1.0, float(r[2, 1]))))
    theta = math.atan2(-float(r[2, 0]), float(r[2, 2]))
    psi = math.atan2(-float(r[0, 1]), float(r[1, 1]))
    return phi, theta, psi


def paper_euler_from_rows(m) -> tuple[float, float, float]:
    """:func:`paper_euler_from_matrix` of a rotation given as 9 floats."""
    s_phi = m[7]
    phi = math.asin(-1.0 if s_phi < -1.0 else 1.0 if s_phi > 1.0 else s_phi)
    return phi, math.atan2(-m[6], m[8]), math.atan2(-m[1], m[4])


def body_rate_flu_rows(m, omega_world) -> tuple[float, float, float]:
    """Angular velocity in W -> body FLU axes, R^T omega, for R given as 9 floats."""
    wx, wy, wz = omega_world
    return (
        m[0] * wx + m[3] * wy + m[6] * wz,
        m[1] * wx + m[4] * wy + m[7] * wz,
        m[2] * wx + m[5] * wy + m[8] * wz,
    )


def rows_enu_flu_to_ned_frd(m) -> tuple[float, ...]:
    """R_ned_frd = P R_enu_flu Q written out for 9 floats: P swaps rows 0 and 1 and negates
    row 2, Q negates columns 1 and 2 (all exact)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = m
    return (r10, -r11, -r12, r00, -r01, -r02, -r20, r21, r22)


def zyx_euler_from_rows(m) -> tuple[float, float, float]:
    """:func:`zyx_euler_from_matrix` of a rotation given as 9 floats."""
    s_pitch = -m[6]
    pitch = math.asin(-1.0 if s_pitch < -1.0 else 1.0 if s_pitch > 1.0 else s_pitch)
    return math.atan2(m[7], m[8]), pitch, math.atan2(m[3], m[0])


matrix_from_paper_euler = paper_rotation  # Eq. 3, one definition: tetherkite.common.rotation


def zyx_euler_from_matrix(r: np.ndarray) -> tuple[float, float, float]:
    """Aerospace (roll, pitch, yaw) of R = Rz(yaw) Ry(pitch) Rx(roll), as MAVLink ATTITUDE."""
    roll = math.atan2(float(r[2, 1]), float(r[2, 2]))
    pitch = math.asin(max(-1.0, min(1.0, -float(r[2, 0]))))
    yaw = math.atan2(float(r[1, 0]), float(r[0, 0]))
    return roll, pitch, yaw


def paper_to_frd_angles(phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """Contract mapping: roll_frd = phi, pitch_frd = -theta, yaw_ned = pi/2 - psi (wrapped)."""
    return phi, -theta, wrap_pi(math.pi / 2 - psi)


def frd_to_paper_angles(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    """Inverse of :func:`paper_to_frd_angles`."""
    return roll, -pitch, wrap_pi(math.pi / 2 - yaw)


def _rows_of(q_xyzw) -> tuple[float, ...]:
    return quat_xyzw_rows([float(c) for c in q_xyzw])


def sim_quat_to_mavlink(q_xyzw) -> np.ndarray:
    """Sim body orientation (FLU in ENU, pybullet x,y,z,w) -> MAVLink quaternion (w,x,y,z)
    rotating LOCAL_NED into body FRD (i.e. the FRD -> NED rotation, PX4's q)."""
    return np.array(rows_to_quat_wxyz(rows_enu_flu_to_ned_frd(_rows_of(q_xyzw))))


def mavlink_quat_to_sim_matrix(q_wxyz) -> np.ndarray:
    """MAVLink attitude quaternion (w,x,y,z, NED <- FRD) -> R_enu_flu of the sim."""
    return r_ned_frd_to_enu_flu(quat_wxyz_to_matrix(q_wxyz))


def sim_attitude_frd(q_xyzw) -> tuple[float, float, float]:
    """MAVLink ATTITUDE (roll, pitch, yaw), Z-Y-X angles of the FRD attitude in NED."""
    return zyx_euler_from_rows(rows_enu_flu_to_ned_frd(_rows_of(q_xyzw)))


def sim_paper_euler(q_xyzw) -> tuple[float, float, float]:
    """The paper's (phi, theta, psi) of a sim body orientation."""
    return paper_euler_from_rows(_rows_of(q_xyzw))


def world_rate_to_body_flu(q_xyzw, omega_world) -> np.ndarray:
    """Angular velocity in W -> body FLU axes (R^T omega)."""
    w = [float(c) for c in omega_world]
    return np.array(body_rate_flu_rows(_rows_of(q_xyzw), w))
