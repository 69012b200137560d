"""The rover's ground controllers (pure functions, world frame W = ENU, SI).

Two laws give a reference velocity v_ref in the plane:

- ``tracker`` (the rover's own): go to a goal with a speed proportional to the distance, or
  follow a commanded velocity, or both (goal + feed-forward), capped at ``max_speed``;
- ``paper``: Eq. 20, p_dot_ir = rho (p_i^d - p_i) + p_dot_i^d, with the per-axis gains
  rho = k_g^p and the feed-forward weighted by k_g^d (paper §6.1: k_g^p = [0.4, 0.4],
  k_g^d = [1, 1]); not capped, as in the paper.

A differential drive then follows v_ref: heading error e = angle(v_ref) - yaw, forward speed
|v_ref| cos(e) (never backwards, so it turns on the spot first), yaw rate k_h e, and the
wheel speeds (v -+ w b / 2) / r.
"""

from __future__ import annotations

import math

import numpy as np

from tetherkite.autopilot.frames import wrap_pi


def tracker_velocity_xy(
    px: float, py: float, goal, velocity, k_p: float, max_speed: float, radius: float
) -> tuple[float, float]:
    """Reference velocity (vx, vy) of the rover's own tracker (W), plain floats."""
    vx = vy = 0.0
    if goal is not None:
        ex, ey = goal[0] - px, goal[1] - py
        if math.sqrt(ex * ex + ey * ey) > radius:
            vx, vy = ex * k_p, ey * k_p
    if velocity is not None:
        vx, vy = vx + velocity[0], vy + velocity[1]
    speed = math.sqrt(vx * vx + vy * vy)
    if speed > max_speed:
        scale = max_speed / speed
        vx, vy = vx * scale, vy * scale
    return vx, vy


def tracker_velocity(pos, goal, velocity, k_p: float, max_speed: float, radius: float):
    """Reference velocity of the rover's own tracker (W), as an array."""
    goal = None if goal is None else (float(goal[0]), float(goal[1]))
    velocity = None if velocity is None else (float(velocity[0]), float(velocity[1]))
    return np.array(
        tracker_velocity_xy(float(pos[0]), float(pos[1]), goal, velocity, k_p, max_speed, radius)
    )


def paper_velocity_xy(px: float, py: float, goal, velocity, k_g_p, k_g_d) -> tuple[float, float]:
    """Eq. 20: p_dot_ir = k_g^p (p^d - p) + k_g^d p_dot^d, per axis of W, plain floats."""
    vx = vy = 0.0
    if goal is not None:
        vx, vy = k_g_p[0] * (goal[0] - px), k_g_p[1] * (goal[1] - py)
    if velocity is not None:
        vx, vy = vx + k_g_d[0] * velocity[0], vy + k_g_d[1] * velocity[1]
    return vx, vy


def paper_velocity(pos, goal, velocity, k_g_p, k_g_d):
    """Eq. 20 (:func:`paper_velocity_xy`) as an array."""
    goal = None if goal is None else (float(goal[0]), float(goal[1]))
    velocity = None if velocity is None else (float(velocity[0]), float(velocity[1]))
    kp = (float(k_g_p[0]), float(k_g_p[1]))
    kd = (float(k_g_d[0]), float(k_g_d[1]))
    return np.array(paper_velocity_xy(float(pos[0]), float(pos[1]), goal, velocity, kp, kd))


def unicycle_command(v_ref, yaw: float, k_heading: float, deadband: float = 1e-3):
    """(forward speed, yaw rate) for a differential drive to follow v_ref."""
    vx, vy = float(v_ref[0]), float(v_ref[1])
    speed = math.sqrt(vx * vx + vy * vy)
    if speed < deadband:
        return 0.0, 0.0
    e = wrap_pi(math.atan2(vy, vx) - yaw)
    return speed * max(0.0, math.cos(e)), k_heading * e


def wheel_speeds(v: float, w: float, wheel_radius: float, track: float, max_wheel_speed: float):
    """(left, right) wheel speeds [rad/s] for forward speed v and yaw rate w, scaled together
    so the larger one stays within ``max_wheel_speed`` (keeps the curvature)."""
    left = (v - w * track / 2.0) / wheel_radius
    right = (v + w * track / 2.0) / wheel_radius
    peak = max(abs(left), abs(right))
    if peak > max_wheel_speed:
        left *= max_wheel_speed / peak
        right *= max_wheel_speed / peak
    return left, right
