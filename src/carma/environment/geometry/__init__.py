"""Vehicle Environment.Geometry: geodesy, projections and footprints (a library, not a node)."""

from carma.environment.geometry.geodesy import (
    GeoPoint,
    LocalFrame,
    ecef_to_geodetic,
    enu_to_geodetic,
    enu_yaw_rad_to_heading_deg,
    geodetic_to_ecef,
    geodetic_to_enu,
    heading_deg_to_enu_yaw_rad,
)

__all__ = [
    "GeoPoint",
    "LocalFrame",
    "ecef_to_geodetic",
    "enu_to_geodetic",
    "enu_yaw_rad_to_heading_deg",
    "geodetic_to_ecef",
    "geodetic_to_enu",
    "heading_deg_to_enu_yaw_rad",
]
