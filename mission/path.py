"""The rover's path and its reference velocity (paper Eq. 20).

A path gives the rover's desired position p_i^d(t) and velocity ṗ_i^d(t) in the paper's world
frame W (ENU, metres), with t counted from the moment the mission takes control. The reference
velocity the mission sends to the rover is Eq. 20 (``common/rover_law.py``),

    ṗ_ir = ρ (p_i^d − p_i) + ṗ_i^d,

with ρ = k_g^p per axis (the paper's simulation: 0.4; wind case [1, 0.1]), limited to the rover's
top speed so a far goal does not ask a TurtleBot for 3 m/s.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from tetherkite.common.rover_law import reference_velocity_xy
from tetherkite.mission.config import PathConfig


class PathPoint(NamedTuple):
    """Desired position and velocity of the rover at one time, W frame (x, y)."""

    pos: np.ndarray
    vel: np.ndarray


def desired(cfg: PathConfig, t: float) -> PathPoint:
    """p_i^d(t) and ṗ_i^d(t) for the configured path kind, t >= 0 from path start."""
    t = max(0.0, t)
    if cfg.kind == "goal":
        return PathPoint(np.asarray(cfg.goal, dtype=float), np.zeros(2))
    start = np.asarray(cfg.start, dtype=float)
    if cfg.kind == "line":
        # Straight line from start to goal at cfg.speed, then hold the goal (experiment Case 1).
        goal = np.asarray(cfg.goal, dtype=float)
        span = goal - start
        length = float(np.hypot(*span))
        if length == 0.0:
            return PathPoint(goal, np.zeros(2))
        s = min(cfg.speed * t, length)
        direction = span / length
        vel = direction * cfg.speed if s < length else np.zeros(2)
        return PathPoint(start + direction * s, vel)
    # circle (experiment Case 2): starts at `start`, centred at `center`, counter-clockwise
    center = np.asarray(cfg.center, dtype=float)
    r0 = start - center
    radius = float(np.hypot(*r0))
    phase0 = math.atan2(r0[1], r0[0])
    omega = cfg.speed / radius if radius > 0 else 0.0
    turned = omega * t
    if cfg.laps is not None:
        turned = min(turned, 2.0 * math.pi * cfg.laps)
        if turned >= 2.0 * math.pi * cfg.laps:
            omega = 0.0
    phase = phase0 + turned
    pos = center + radius * np.array([math.cos(phase), math.sin(phase)])
    vel = radius * omega * np.array([-math.sin(phase), math.cos(phase)])
    return PathPoint(pos, vel)


def reference_velocity(cfg: PathConfig, point: PathPoint, rover_pos: np.ndarray) -> np.ndarray:
    """Eq. 20: ṗ_ir = k_g^p (p_i^d − p_i) + k_g^d ṗ_i^d, clipped to cfg.max_speed (m/s).

    The paper prints Eq. 20 with ρ and a unit feed-forward and gives both gains in §6.1
    (k_g^p = [0.4, 0.4], k_g^d = [1, 1]): k_g^d weights the path's own velocity ṗ^d."""
    goal = (float(point.pos[0]), float(point.pos[1]))
    goal_rate = (float(point.vel[0]), float(point.vel[1]))
    kp = (float(cfg.k_g_p[0]), float(cfg.k_g_p[1]))
    kd = (float(cfg.k_g_d[0]), float(cfg.k_g_d[1]))
    px, py = float(rover_pos[0]), float(rover_pos[1])
    rx, ry = reference_velocity_xy(px, py, goal, goal_rate, kp, kd)
    ref = np.array((rx, ry))
    speed = math.hypot(rx, ry)
    if speed > cfg.max_speed:
        ref = ref * (cfg.max_speed / speed)
    return ref
