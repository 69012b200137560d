"""Ground-side frame conversions: MAVLink LOCAL_NED / body FRD <-> the paper's frame W (ENU / FLU).

Per docs/interfaces.md: ``(x, y, z)_ned = (y, x, -z)_enu`` for positions, velocities and forces;
paper attitude (phi, theta, psi; Eq. 3, Z-X-Y) -> MAVLink ``roll = phi``, ``pitch = -theta``,
``yaw = pi/2 - psi`` (exact for phi = 0, which is all the controllers command). A positive paper
pitch tilts the thrust towards +X_B: nose down, a negative MAVLink pitch.

Also the drone's heading frame H (W turned by the drone's yaw psi about Z_W; x_H = nose, y_H =
left, z_H = up), in which the controllers read the tether force. This module must not import
`autopilot` (its vehicle-side twin is `autopilot/frames.py`, pinned to the same numbers).
"""

from __future__ import annotations

import math

import numpy as np

from tetherkite.common.rotation import paper_rotation  # noqa: F401 - Eq. 3, also used by controllers

# ENU <-> NED swaps x and y and negates z; the matrix is its own inverse.
_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
# FLU <-> FRD negates y and z; also its own inverse.
_FLU_FRD = np.diag([1.0, -1.0, -1.0])


def _vec3(v, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected 3 finite numbers, got {v!r}")
    return a


def ned_to_enu(v) -> np.ndarray:
    """LOCAL_NED vector (north, east, down) -> paper frame W (east, north, up)."""
    return _ENU_NED @ _vec3(v, "ned vector")


def enu_to_ned(v) -> np.ndarray:
    """Paper frame W (east, north, up) -> LOCAL_NED (north, east, down)."""
    return _ENU_NED @ _vec3(v, "enu vector")


# the names the offboard client uses: W is the paper's world frame (= ENU)
ned_to_w = ned_to_enu
w_to_ned = enu_to_ned


def wrap_pi(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    w = math.remainder(a, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


def yaw_ned_from_paper(psi: float) -> float:
    """Paper yaw (from X_W = east, counter-clockwise) -> MAVLink yaw (from north, clockwise)."""
    return wrap_pi(math.pi / 2.0 - psi)


def yaw_paper_from_ned(yaw: float) -> float:
    """MAVLink yaw (from north, clockwise) -> paper yaw (from east, counter-clockwise)."""
    return wrap_pi(math.pi / 2.0 - yaw)


def _quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w >= 0, of a rotation matrix (Shepperd's method)."""
    tr = np.trace(r)
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0] * 4
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    qa = np.array(q)
    qa /= np.linalg.norm(qa)
    return qa if qa[0] >= 0.0 else -qa


def attitude_target_quaternion(phi: float, theta: float, psi: float) -> np.ndarray:
    """SET_ATTITUDE_TARGET.q (w, x, y, z): the rotation from LOCAL_NED into body FRD.

    Built from the paper's own rotation (Eq. 3) re-expressed between NED and FRD, so it is exact
    for any roll; for phi = 0 it equals the MAVLink Z-Y-X Euler quaternion of
    (phi, -theta, pi/2 - psi).
    """
    for name, v in (("phi", phi), ("theta", theta), ("psi", psi)):
        if not math.isfinite(v):
            raise ValueError(f"{name}: expected a finite angle in rad, got {v!r}")
    r_ned_frd = _ENU_NED @ paper_rotation(phi, theta, psi) @ _FLU_FRD
    return _quat_from_matrix(r_ned_frd)


def euler_from_quaternion(q) -> tuple[float, float, float]:
    """MAVLink (w, x, y, z) -> (roll, pitch, yaw) Z-Y-X in NED/FRD."""
    w, x, y, z = (float(c) for c in q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def attitude_paper_from_mavlink(
    roll: float, pitch: float, yaw: float
) -> tuple[float, float, float]:
    """MAVLink ATTITUDE (roll, pitch, yaw; FRD in NED) -> paper (phi, theta, psi)."""
    return roll, -pitch, yaw_paper_from_ned(yaw)


attitude_from_mavlink = attitude_paper_from_mavlink


def attitude_mavlink_from_paper(phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """Paper (phi, theta, psi) -> MAVLink (roll, pitch, yaw)."""
    return phi, -theta, yaw_ned_from_paper(psi)


def yaw_rate_ned_from_paper(psi_rate: float) -> float:
    """Paper yaw rate (counter-clockwise about Z up) -> MAVLink body yaw rate (about z down)."""
    return -psi_rate


def to_heading(v_world, psi: float) -> np.ndarray:
    """A W vector expressed in the heading frame H (x_H = nose, y_H = left, z_H = up)."""
    v = _vec3(v_world, "world vector")
    c, s = math.cos(psi), math.sin(psi)
    return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]])


def from_heading(v_heading, psi: float) -> np.ndarray:
    """A heading-frame vector expressed in W."""
    v = _vec3(v_heading, "heading vector")
    c, s = math.cos(psi), math.sin(psi)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])
