"""The rover's ground controllers (pure functions, world frame W = ENU, SI).

Two laws give a reference velocity v_ref in the plane:

- ``tracker`` (the rover's own): go to a goal with a speed proportional to the distance, or
  follow a commanded velocity, or both (goal + feed-forward), capped at ``max_speed``;
- ``paper``: Eq. 20, p_dot_ir = rho (p_i^d - p_i) + p_dot_i^d, with the per-axis gains
  rho = k_g^p and the feed-forward weighted by k_g^d (paper §6.1: k_g^p = [0.4, 0.4],
  k_g^d = [1, 1]); not capped, as in the paper. It is the ground client's law too, so it lives
  in ``common/rover_law.py``.

A differential drive then follows v_ref: heading error e = angle(v_ref) - yaw, forward speed
|v_ref| cos(e) (never backwards, so it turns on the spot first), yaw rate k_h e, and the
wheel speeds (v -+ w b / 2) / r.
"""

from __future__ import annotations

import math

from tetherkite.common.frames import wrap_pi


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


def unicycle_command(v_ref, yaw: float, k_heading: float, deadband: float = 1e-3):
    """(forward speed, yaw rate) for a differential drive to follow v_ref."""
    vx, vy = float(v_ref[0]), float(v_ref[1])
    speed = math.sqrt(vx * vx + vy * vy)
    if speed < deadband:
        return 0.0, 0.0
    e = wrap_pi(math.atan2(vy, vx) - yaw)
    return speed * max(math.cos(e), 0.0), k_heading * e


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
