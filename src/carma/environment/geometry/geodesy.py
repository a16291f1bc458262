"""WGS-84 geodesy: geodetic <-> ECEF <-> local ENU, through pymap3d.

Angles are degrees, distances metres.  A :class:`LocalFrame` is a local tangent plane
(east, north, up) anchored at a geodetic origin; the simulator, the route and sensor
fusion all use one per road or per route ("map" frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymap3d

__all__ = [
    "GeoPoint",
    "LocalFrame",
    "geodetic_to_ecef",
    "ecef_to_geodetic",
    "geodetic_to_enu",
    "enu_to_geodetic",
    "heading_deg_to_enu_yaw_rad",
    "enu_yaw_rad_to_heading_deg",
]

_WGS84 = pymap3d.Ellipsoid.from_name("wgs84")


@dataclass(frozen=True, slots=True)
class GeoPoint:
    """A WGS-84 position: latitude and longitude in degrees, altitude above the ellipsoid in m."""

    latitude_deg: float
    longitude_deg: float
    altitude_m: float = 0.0


def geodetic_to_ecef(lat_deg, lon_deg, alt_m):
    """Geodetic (deg, deg, m) to ECEF (m, m, m).  Accepts scalars or numpy arrays."""
    return pymap3d.geodetic2ecef(lat_deg, lon_deg, alt_m, ell=_WGS84, deg=True)


def ecef_to_geodetic(x_m, y_m, z_m):
    """ECEF (m) to geodetic (deg, deg, m).  Accepts scalars or numpy arrays."""
    return pymap3d.ecef2geodetic(x_m, y_m, z_m, ell=_WGS84, deg=True)


def geodetic_to_enu(lat_deg, lon_deg, alt_m, origin: GeoPoint):
    """Geodetic to east/north/up metres relative to ``origin``."""
    return pymap3d.geodetic2enu(
        lat_deg, lon_deg, alt_m, origin.latitude_deg, origin.longitude_deg, origin.altitude_m,
        ell=_WGS84, deg=True,
    )


def enu_to_geodetic(e_m, n_m, u_m, origin: GeoPoint):
    """East/north/up metres relative to ``origin`` to geodetic (deg, deg, m)."""
    return pymap3d.enu2geodetic(
        e_m, n_m, u_m, origin.latitude_deg, origin.longitude_deg, origin.altitude_m,
        ell=_WGS84, deg=True,
    )


def heading_deg_to_enu_yaw_rad(heading_deg: float) -> float:
    """Compass heading (clockwise from north, deg) to ENU yaw (counter-clockwise from east, rad)."""
    return math.radians(90.0 - heading_deg)


def enu_yaw_rad_to_heading_deg(yaw_rad: float) -> float:
    """ENU yaw (rad, CCW from east) to compass heading in [0, 360) degrees."""
    return (90.0 - math.degrees(yaw_rad)) % 360.0


@dataclass(frozen=True, slots=True)
class LocalFrame:
    """A local tangent plane (ENU) anchored at ``origin``.

    Conversions are exact (through ECEF), not flat-earth approximations, so geometry
    code exercised here behaves as it would on a real road.
    """

    origin: GeoPoint

    def to_enu(self, lat_deg, lon_deg, alt_m=0.0):
        return geodetic_to_enu(lat_deg, lon_deg, alt_m, self.origin)

    def to_geodetic(self, e_m, n_m, u_m=0.0):
        return enu_to_geodetic(e_m, n_m, u_m, self.origin)

    def ecef_to_enu(self, x_m, y_m, z_m):
        o = self.origin
        return pymap3d.ecef2enu(x_m, y_m, z_m, o.latitude_deg, o.longitude_deg, o.altitude_m,
                                ell=_WGS84, deg=True)

    def enu_to_ecef(self, e_m, n_m, u_m=0.0):
        o = self.origin
        return pymap3d.enu2ecef(e_m, n_m, u_m, o.latitude_deg, o.longitude_deg, o.altitude_m,
                                ell=_WGS84, deg=True)

    def enu_rotation_to_ecef(self) -> np.ndarray:
        """3x3 rotation matrix whose columns are the E, N, U unit vectors in ECEF."""
        lat = math.radians(self.origin.latitude_deg)
        lon = math.radians(self.origin.longitude_deg)
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        return np.array([
            [-so, -sl * co, cl * co],
            [co, -sl * so, cl * so],
            [0.0, cl, sl],
        ])
