"""PX4's local projection (common/geodesy.py, after src/lib/geo MapProjection)."""

import math

import numpy as np
import pytest

from tetherkite.common.geodesy import (
    CONSTANTS_RADIUS_OF_EARTH,
    PX4_SITL_HOME,
    GeodeticOrigin,
    MapProjection,
    distance_m,
)

M_PER_DEG = CONSTANTS_RADIUS_OF_EARTH * math.pi / 180.0  # 111194.93 m on PX4's sphere


def test_px4_constants():
    assert CONSTANTS_RADIUS_OF_EARTH == 6371000.0
    assert PX4_SITL_HOME == (47.397742, 8.545594, 488.0)
    o = GeodeticOrigin()
    assert (o.lat, o.lon, o.alt) == PX4_SITL_HOME


def test_origin_maps_to_zero_and_back():
    proj = GeodeticOrigin().projection
    x, y = proj.project(PX4_SITL_HOME[0], PX4_SITL_HOME[1])
    assert float(x) == 0.0 and float(y) == 0.0
    lat, lon = proj.reproject(0.0, 0.0)
    assert (float(lat), float(lon)) == PX4_SITL_HOME[:2]


def test_known_points():
    """PX4's test_geo.cpp MapProjectionAbsolute: 1 deg north of (0, 0) is ~111195 m."""
    eq = MapProjection(0.0, 0.0)
    x, y = eq.project(1.0, 0.0)
    assert float(x) == pytest.approx(M_PER_DEG, abs=1e-6) and float(y) == 0.0
    x, y = eq.project(0.0, 1.0)
    assert float(x) == pytest.approx(0.0, abs=1e-9) and float(y) == pytest.approx(M_PER_DEG)
    home = MapProjection(*PX4_SITL_HOME[:2])
    x, y = home.project(PX4_SITL_HOME[0] + 0.001, PX4_SITL_HOME[1])
    assert float(x) == pytest.approx(0.001 * M_PER_DEG, abs=1e-6) and abs(float(y)) < 1e-9
    # 0.001 deg east: ~ cos(lat) of a degree's length, east
    x, y = home.project(PX4_SITL_HOME[0], PX4_SITL_HOME[1] + 0.001)
    expected = 0.001 * M_PER_DEG * math.cos(math.radians(PX4_SITL_HOME[0]))
    assert float(y) == pytest.approx(expected, rel=1e-6)
    assert float(x) > 0.0  # a small poleward bulge: the parallel is not a great circle
    assert float(x) < 1e-3


def test_distance_from_the_reference_is_the_great_circle_distance():
    home = MapProjection(*PX4_SITL_HOME[:2])
    rng = np.random.default_rng(1)
    lat = PX4_SITL_HOME[0] + rng.uniform(-0.09, 0.09, 200)
    lon = PX4_SITL_HOME[1] + rng.uniform(-0.13, 0.13, 200)
    for la, lo in zip(lat, lon, strict=True):
        x, y = home.project(la, lo)
        d = distance_m(PX4_SITL_HOME[0], PX4_SITL_HOME[1], la, lo)
        assert math.hypot(x, y) == pytest.approx(d, rel=0, abs=1e-6)


@pytest.mark.parametrize("ref", [PX4_SITL_HOME[:2], (0.0, 0.0), (-33.9, 151.2), (69.6, 18.9)])
def test_round_trip_below_a_millimetre_over_10_km(ref):
    proj = MapProjection(*ref)
    rng = np.random.default_rng(7)
    north = rng.uniform(-10_000, 10_000, 500)
    east = rng.uniform(-10_000, 10_000, 500)
    north = np.concatenate([north, [10_000.0, 0.0, -10_000.0, 7071.0, 1e-3]])
    east = np.concatenate([east, [0.0, 10_000.0, 0.0, 7071.0, 0.0]])
    for n, e in zip(north, east, strict=True):
        lat, lon = proj.reproject(n, e)
        n2, e2 = proj.project(lat, lon)
        assert math.hypot(n2 - n, e2 - e) < 1e-3
        lat2, lon2 = proj.reproject(n2, e2)
        assert abs(lat2 - lat) < 1e-9 and abs(lon2 - lon) < 1e-9


def test_north_is_x_and_east_is_y():
    lat, lon = MapProjection(*PX4_SITL_HOME[:2]).reproject(100.0, 0.0)
    assert float(lat) > PX4_SITL_HOME[0] and float(lon) == pytest.approx(PX4_SITL_HOME[1])
    lat, lon = MapProjection(*PX4_SITL_HOME[:2]).reproject(0.0, 100.0)
    assert float(lon) > PX4_SITL_HOME[1] and float(lat) == pytest.approx(PX4_SITL_HOME[0])


def test_altitude_is_ref_alt_minus_down():
    origin = GeodeticOrigin()
    lat, lon, alt = origin.to_global(3.0, -4.0, -2.5)
    assert float(alt) == pytest.approx(490.5)
    n, e, d = origin.to_local(lat, lon, alt)
    np.testing.assert_allclose([n, e, d], [3.0, -4.0, -2.5], atol=1e-6)
    assert float(distance_m(origin.lat, origin.lon, lat, lon)) == pytest.approx(5.0, abs=1e-6)


def test_rejects_a_reference_that_is_not_a_lat_lon():
    with pytest.raises(ValueError):
        MapProjection(123.0, 0.0)
