"""PX4's local projection: NED metres about a geodetic origin <-> latitude, longitude, altitude.

The same formulas as PX4's ``MapProjection`` (src/lib/geo/geo.h, src/lib/geo/geo.cpp): an
azimuthal equidistant projection of a sphere of radius ``CONSTANTS_RADIUS_OF_EARTH`` about the
reference (lat_0, lon_0). PX4 uses the sphere, not the WGS-84 ellipsoid, for this projection and
for its great-circle helpers; the altitude is carried separately (``alt = ref_alt - z``, as EKF2
publishes ``vehicle_global_position`` from the local position and its ``ref_alt``).

With c the angular distance from the reference (k = c / sin c, k = 1 at c = 0):

    cos c = sin(lat_0) sin(lat) + cos(lat_0) cos(lat) cos(lon - lon_0)
    x (north) = k (cos(lat_0) sin(lat) - sin(lat_0) cos(lat) cos(lon - lon_0)) R
    y (east)  = k cos(lat) sin(lon - lon_0) R

and the inverse, with x_r = x / R, y_r = y / R, c = sqrt(x_r^2 + y_r^2):

    lat = asin(cos c sin(lat_0) + x_r sin c cos(lat_0) / c)
    lon = lon_0 + atan2(y_r sin c, c cos(lat_0) cos c - x_r sin(lat_0) sin c)

Distances from the reference are exact great-circle distances (hence "equidistant"), so the
projection's error grows only with distance between two points far from the origin. PX4 holds
x, y as float32 (about 1 mm resolution at 10 km); these are float64. One point at a time, as
PX4 projects: stdlib ``math`` only, the bottom layer (``tetherkite.common``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Earth radius of PX4's spherical model [m] (src/lib/geo/geo.h).
CONSTANTS_RADIUS_OF_EARTH = 6371000.0

#: PX4 SITL's default home: latitude, longitude [deg], altitude AMSL [m].
PX4_SITL_HOME = (47.397742, 8.545594, 488.0)


@dataclass(frozen=True)
class MapProjection:
    """PX4's MapProjection about (``ref_lat``, ``ref_lon``) in degrees.

    :meth:`project` maps a latitude/longitude to (x north, y east) metres, :meth:`reproject`
    back."""

    ref_lat: float
    ref_lon: float

    def __post_init__(self) -> None:
        if not (-90.0 <= self.ref_lat <= 90.0 and -180.0 <= self.ref_lon <= 180.0):
            raise ValueError(f"reference ({self.ref_lat}, {self.ref_lon}) is not a lat/lon")

    def project(self, lat: float, lon: float) -> tuple[float, float]:
        """MapProjection::project: (x north, y east) [m] of (lat, lon) [deg]."""
        lat0 = math.radians(self.ref_lat)
        sin_lat0, cos_lat0 = math.sin(lat0), math.cos(lat0)
        lat_rad = math.radians(lat)
        d_lon = math.radians(lon) - math.radians(self.ref_lon)
        sin_lat, cos_lat = math.sin(lat_rad), math.cos(lat_rad)
        cos_d_lon = math.cos(d_lon)
        c = math.acos(min(max(sin_lat0 * sin_lat + cos_lat0 * cos_lat * cos_d_lon, -1.0), 1.0))
        k = c / math.sin(c) if c != 0.0 else 1.0
        x = k * (cos_lat0 * sin_lat - sin_lat0 * cos_lat * cos_d_lon) * CONSTANTS_RADIUS_OF_EARTH
        y = k * cos_lat * math.sin(d_lon) * CONSTANTS_RADIUS_OF_EARTH
        return x, y

    def reproject(self, x: float, y: float) -> tuple[float, float]:
        """MapProjection::reproject: (lat, lon) [deg] of (x north, y east) [m]."""
        x_rad = x / CONSTANTS_RADIUS_OF_EARTH
        y_rad = y / CONSTANTS_RADIUS_OF_EARTH
        c = math.hypot(x_rad, y_rad)
        if c == 0.0:
            return self.ref_lat, self.ref_lon
        lat0 = math.radians(self.ref_lat)
        sin_lat0, cos_lat0 = math.sin(lat0), math.cos(lat0)
        sin_c, cos_c = math.sin(c), math.cos(c)
        lat = math.asin(min(max(cos_c * sin_lat0 + x_rad * sin_c * cos_lat0 / c, -1.0), 1.0))
        d_lon = math.atan2(y_rad * sin_c, c * cos_lat0 * cos_c - x_rad * sin_lat0 * sin_c)
        return math.degrees(lat), math.degrees(math.radians(self.ref_lon) + d_lon)


@dataclass(frozen=True)
class GeodeticOrigin:
    """The local frame's origin: ``lat``, ``lon`` [deg] and ``alt`` [m AMSL], PX4 SITL's home
    by default. LOCAL_NED (north, east, down) [m] maps to GLOBAL_POSITION_INT's latitude,
    longitude and altitude with ``alt = self.alt - down``."""

    lat: float = PX4_SITL_HOME[0]
    lon: float = PX4_SITL_HOME[1]
    alt: float = PX4_SITL_HOME[2]

    @property
    def projection(self) -> MapProjection:
        return MapProjection(self.lat, self.lon)

    def to_global(self, north: float, east: float, down: float) -> tuple[float, float, float]:
        """(lat [deg], lon [deg], alt [m AMSL]) of a NED position."""
        lat, lon = self.projection.reproject(north, east)
        return lat, lon, self.alt - down

    def to_local(self, lat: float, lon: float, alt: float) -> tuple[float, float, float]:
        """(north, east, down) [m] of a latitude, longitude [deg] and altitude [m AMSL]."""
        north, east = self.projection.project(lat, lon)
        return north, east, self.alt - alt


def distance_m(lat_now: float, lon_now: float, lat_next: float, lon_next: float) -> float:
    """Great-circle distance [m] on PX4's sphere, as get_distance_to_next_waypoint
    (src/lib/geo/geo.cpp, haversine): a = sin^2(dlat/2) + sin^2(dlon/2) cos(lat1) cos(lat2),
    d = 2 R atan2(sqrt(a), sqrt(1 - a))."""
    lat1, lat2 = math.radians(lat_now), math.radians(lat_next)
    d_lat = lat2 - lat1
    d_lon = math.radians(lon_next) - math.radians(lon_now)
    a = math.sin(d_lat / 2) ** 2 + math.sin(d_lon / 2) ** 2 * math.cos(lat1) * math.cos(lat2)
    return CONSTANTS_RADIUS_OF_EARTH * 2.0 * math.atan2(math.sqrt(a), math.sqrt(1.0 - a))
