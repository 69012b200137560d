"""The rover's path and Eq. 20 reference velocity."""

import math

import numpy as np
import pytest

from tetherkite.mission.config import PathConfig
from tetherkite.mission.path import desired, reference_velocity


def test_goal_reference_is_eq20_and_clipped():
    cfg = PathConfig(kind="goal", goal=(-5.0, 5.0), k_g_p=(0.4, 0.4), max_speed=1.0)
    p = desired(cfg, 3.0)
    # near the goal: pure Eq. 20, rho (p_d - p)
    v = reference_velocity(cfg, p, np.array([-4.5, 4.0, 0.0]))
    assert v == pytest.approx([0.4 * -0.5, 0.4 * 1.0])
    # far away: the direction of Eq. 20 at the top speed
    v = reference_velocity(cfg, p, np.array([0.0, 0.0, 0.0]))
    assert math.hypot(*v) == pytest.approx(1.0)
    assert v[0] / v[1] == pytest.approx(-1.0)


def test_line_moves_at_speed_then_holds_goal():
    cfg = PathConfig(kind="line", start=(0.0, 0.0), goal=(2.0, 0.0), speed=0.2)
    assert desired(cfg, 5.0).pos == pytest.approx([1.0, 0.0])
    assert desired(cfg, 5.0).vel == pytest.approx([0.2, 0.0])
    assert desired(cfg, 50.0).pos == pytest.approx([2.0, 0.0])
    assert desired(cfg, 50.0).vel == pytest.approx([0.0, 0.0])


def test_circle_keeps_radius_and_speed():
    cfg = PathConfig(kind="circle", start=(0.0, 0.0), center=(0.0, 1.0), speed=0.25)
    for t in (0.0, 3.0, 11.0):
        p = desired(cfg, t)
        assert np.hypot(*(p.pos - np.array([0.0, 1.0]))) == pytest.approx(1.0)
        assert np.hypot(*p.vel) == pytest.approx(0.25)
        # velocity tangent to the circle
        assert np.dot(p.vel, p.pos - np.array([0.0, 1.0])) == pytest.approx(0.0, abs=1e-12)


def test_circle_with_zero_radius_is_rejected():
    with pytest.raises(ValueError, match="radius"):
        PathConfig(kind="circle", start=(0.0, 1.0), center=(0.0, 1.0))


def test_speed_limit_holds_at_its_boundary():
    """Eq. 20's velocity as it is under the limit; above it, its direction at the limit's speed
    (within rounding), for limits from subnormal to huge and speeds just either side."""
    from tetherkite.mission.path import PathPoint

    rng = np.random.default_rng(20)
    for limit in (1.0, 0.3, 1e-160, 1e300):
        for _ in range(400):
            a = rng.uniform(0.0, 2.0 * math.pi)
            r = limit * (1.0 + rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-17.0, 0.0))
            vx, vy = r * math.cos(a), r * math.sin(a)
            cfg = PathConfig(kind="goal", goal=(vx, vy), k_g_p=(1.0, 1.0), max_speed=limit)
            point = PathPoint(np.array([vx, vy]), np.zeros(2))
            # Eq. 20 with unit gains from the origin asks for (vx, vy)
            got = reference_velocity(cfg, point, np.zeros(3))
            speed = math.hypot(vx, vy)
            if speed <= limit:
                assert got.tolist() == [vx, vy]
            else:
                assert math.hypot(*got) == pytest.approx(limit, rel=1e-15)
                assert got == pytest.approx(np.array([vx, vy]) * (limit / speed), rel=1e-15)
