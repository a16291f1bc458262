"""Vehicle Environment.Geometry: geodesy, projections and footprints (a library, not a node)."""

from carma.environment.geometry.errors import GeometryError
from carma.environment.geometry.footprint import OrientedBox
from carma.environment.geometry.geodesy import (
    GeoPoint,
    LocalFrame,
    ecef_to_geodetic,
    ecef_to_geodetic_batch,
    enu_to_geodetic,
    enu_yaw_rad_to_heading_deg,
    geodetic_to_ecef,
    geodetic_to_enu,
    heading_deg_to_enu_yaw_rad,
)
from carma.environment.geometry.polyline import (
    MIN_SEGMENT_LENGTH_M,
    Polyline,
    PolylineProjection,
    project_onto_polyline,
)

__all__ = [
    "GeoPoint",
    "GeometryError",
    "LocalFrame",
    "MIN_SEGMENT_LENGTH_M",
    "OrientedBox",
    "Polyline",
    "PolylineProjection",
    "ecef_to_geodetic",
    "ecef_to_geodetic_batch",
    "enu_to_geodetic",
    "enu_yaw_rad_to_heading_deg",
    "geodetic_to_ecef",
    "geodetic_to_enu",
    "heading_deg_to_enu_yaw_rad",
    "project_onto_polyline",
]
