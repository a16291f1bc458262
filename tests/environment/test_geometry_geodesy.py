"""WGS-84 conversions agree with pyproj (PROJ) to within 1 mm."""

import math

import numpy as np
import pyproj
import pytest

from carma.environment.geometry import (
    GeoPoint,
    LocalFrame,
    ecef_to_geodetic,
    enu_to_geodetic,
    enu_yaw_rad_to_heading_deg,
    geodetic_to_ecef,
    geodetic_to_enu,
    heading_deg_to_enu_yaw_rad,
)

MM = 1e-3

POINTS = [
    (38.9558, -77.1497, 85.0),      # TFHRC, McLean VA
    (0.0, 0.0, 0.0),                # equator, prime meridian
    (-33.8688, 151.2093, 58.0),     # Sydney
    (64.1466, -21.9426, 10.0),      # Reykjavik
    (89.9, 45.0, 0.0),              # near the pole
    (-0.5, 179.999, -30.0),         # dateline, below the ellipsoid
    (35.0, 139.0, 3776.0),          # mountain altitude
]

_TO_ECEF = pyproj.Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)


def _pyproj_enu(origin: GeoPoint):
    return pyproj.Transformer.from_pipeline(
        "+proj=pipeline +step +proj=cart +ellps=WGS84 "
        f"+step +proj=topocentric +ellps=WGS84 +lat_0={origin.latitude_deg} "
        f"+lon_0={origin.longitude_deg} +h_0={origin.altitude_m}"
    )


@pytest.mark.parametrize("lat,lon,alt", POINTS)
def test_geodetic_to_ecef_agrees_with_pyproj(lat, lon, alt):
    ours = np.array(geodetic_to_ecef(lat, lon, alt))
    theirs = np.array(_TO_ECEF.transform(lon, lat, alt))
    assert np.max(np.abs(ours - theirs)) < MM


@pytest.mark.parametrize("lat,lon,alt", POINTS)
def test_ecef_to_geodetic_round_trip_within_1mm(lat, lon, alt):
    x, y, z = _TO_ECEF.transform(lon, lat, alt)
    lat2, lon2, alt2 = ecef_to_geodetic(x, y, z)
    back = np.array(_TO_ECEF.transform(lon2, lat2, alt2))
    assert np.max(np.abs(back - np.array([x, y, z]))) < MM
    assert abs(alt2 - alt) < MM


@pytest.mark.parametrize("lat,lon,alt", POINTS)
@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (1500.0, -800.0, 12.0), (-20000.0, 35000.0, -150.0)])
def test_geodetic_to_enu_agrees_with_pyproj_topocentric(lat, lon, alt, offset):
    origin = GeoPoint(lat, lon, alt)
    # a target point some distance from the origin, made with pyproj's own inverse
    t_lon, t_lat, t_alt = _pyproj_enu(origin).transform(*offset, direction="INVERSE")
    ours = np.array(geodetic_to_enu(t_lat, t_lon, t_alt, origin))
    assert np.max(np.abs(ours - np.array(offset))) < MM


@pytest.mark.parametrize("lat,lon,alt", POINTS)
def test_enu_to_geodetic_agrees_with_pyproj(lat, lon, alt):
    origin = GeoPoint(lat, lon, alt)
    e, n, u = 2500.0, -1200.0, 30.0
    t_lat, t_lon, t_alt = enu_to_geodetic(e, n, u, origin)
    back = np.array(_pyproj_enu(origin).transform(t_lon, t_lat, t_alt))
    assert np.max(np.abs(back - np.array([e, n, u]))) < MM


def test_local_frame_vectorised_matches_scalar():
    frame = LocalFrame(GeoPoint(38.9558, -77.1497, 85.0))
    lats = np.array([38.956, 38.957, 38.958])
    lons = np.array([-77.149, -77.148, -77.147])
    e, n, _u = frame.to_enu(lats, lons, 85.0)
    for i in range(3):
        es, ns, _ = frame.to_enu(lats[i], lons[i], 85.0)
        assert abs(e[i] - es) < 1e-9 and abs(n[i] - ns) < 1e-9


def test_enu_rotation_columns_match_pymap3d_directions():
    frame = LocalFrame(GeoPoint(38.9558, -77.1497, 85.0))
    r = frame.enu_rotation_to_ecef()
    o = np.array(frame.enu_to_ecef(0, 0, 0))
    for k, unit in enumerate(np.eye(3)):
        direction = np.array(frame.enu_to_ecef(*unit)) - o
        assert np.allclose(direction, r[:, k], atol=1e-6)


@pytest.mark.parametrize("heading_deg,yaw_rad", [
    (0.0, math.pi / 2), (90.0, 0.0), (180.0, -math.pi / 2), (270.0, -math.pi), (60.0, math.radians(30.0)),
])
def test_heading_to_yaw(heading_deg, yaw_rad):
    assert math.isclose(heading_deg_to_enu_yaw_rad(heading_deg), yaw_rad, abs_tol=1e-12)


@pytest.mark.parametrize("heading_deg", [0.0, 45.0, 90.0, 179.5, 270.0, 359.0])
def test_yaw_to_heading_round_trip(heading_deg):
    back = enu_yaw_rad_to_heading_deg(heading_deg_to_enu_yaw_rad(heading_deg))
    assert math.isclose(back, heading_deg, abs_tol=1e-9)
