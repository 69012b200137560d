"""Eq. 20, the rover's reference velocity (common/rover_law.py), as the rover's paper law and the
ground client's path use it."""

import numpy as np
import pytest

from tetherkite.common.rover_law import reference_velocity_xy
from tetherkite.mission.config import PathConfig
from tetherkite.mission.path import PathPoint, reference_velocity

ONE = (1.0, 1.0)


def test_eq20_numbers():
    # p_dot_ir = rho (p^d - p) + p_dot^d
    v = reference_velocity_xy(-1.0, 2.0, (-5.0, 5.0), None, (0.4, 0.4), ONE)
    assert v == pytest.approx((0.4 * -4.0, 0.4 * 3.0))
    v = reference_velocity_xy(0.0, 0.0, (1.0, 0.0), (0.5, 0.1), ONE, ONE)
    assert v == pytest.approx((1.5, 0.1))
    # the paper's simulation: rover at the origin, goal (-5, 5), a little feed-forward
    v = reference_velocity_xy(0.0, 0.0, (-5.0, 5.0), (0.1, 0.0), (0.4, 0.4), ONE)
    assert v == pytest.approx((0.4 * -5 + 0.1, 0.4 * 5))


def test_gains_per_axis_and_missing_terms():
    # wind case k_g^p = [1, 0.1]; k_g^d weights the feed-forward per axis
    v = reference_velocity_xy(1.0, 1.0, (3.0, 3.0), (1.0, 1.0), (1.0, 0.1), (0.5, 2.0))
    assert v == pytest.approx((2.0 + 0.5, 0.2 + 2.0))
    assert reference_velocity_xy(1.0, 1.0, None, (1.0, -1.0), ONE, (0.5, 2.0)) == (0.5, -2.0)
    assert reference_velocity_xy(1.0, 1.0, None, None, ONE, ONE) == (0.0, 0.0)


def test_the_paths_reference_is_the_law_below_the_top_speed():
    cfg = PathConfig(kind="goal", goal=(-5.0, 5.0), k_g_p=(0.4, 0.4), max_speed=10.0)
    rng = np.random.default_rng(2)
    for _ in range(50):
        pos, vel, rover = rng.normal(size=2), rng.normal(size=2) * 0.1, rng.normal(size=3)
        got = reference_velocity(cfg, PathPoint(pos, vel), rover)
        want = reference_velocity_xy(*rover[:2], tuple(pos), tuple(vel), cfg.k_g_p, ONE)
        assert tuple(got) == want
