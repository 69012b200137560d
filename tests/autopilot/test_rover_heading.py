"""The rover's GLOBAL_POSITION_INT heading (mavlink_rover.heading_ned) is ATTITUDE's yaw, bit for
bit: the pose needs no full attitude, but the two messages must never disagree."""

from __future__ import annotations

import math

import numpy as np

from tetherkite.autopilot.mavlink_rover import heading_ned
from tetherkite.autopilot.vehicle import centidegrees
from tetherkite.common import frames


def _attitude_yaw(q) -> float:
    rows = frames.quat_xyzw_rows(q)
    return frames.zyx_euler_from_rows(frames.rows_enu_flu_to_ned_frd(rows))[2]


def test_heading_is_the_attitude_yaw_for_any_quaternion():
    rng = np.random.default_rng(5)
    quats = rng.normal(size=(20000, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    # a rover's own: yaw only, with the seams at 0, +-pi/2 and +-pi
    yaws = np.concatenate([rng.uniform(-math.pi, math.pi, 2000), [0.0, math.pi, -math.pi]])
    yaws = np.concatenate([yaws, [math.pi / 2, -math.pi / 2, 1e-12, -1e-12]])
    flat = [(0.0, 0.0, math.sin(a / 2), math.cos(a / 2)) for a in yaws]
    for q in [tuple(map(float, r)) for r in quats] + flat:
        h, y = heading_ned(q), _attitude_yaw(q)
        assert h == y or (math.isnan(h) and math.isnan(y)), (q, h, y)
        assert math.copysign(1.0, h) == math.copysign(1.0, y), q  # the signed zero too
        assert centidegrees(h) == centidegrees(y)
