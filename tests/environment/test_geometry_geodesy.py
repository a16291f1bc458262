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


# ---------------------------------------------------------------- the closed-form fast path
#
# geodesy.py evaluates pymap3d's formulas itself (no per-call array overhead).  These tests
# hold it to two things: (1) it is pymap3d, bit for bit, scalar and vectorised, over a grid
# of points around map origins; (2) its error against the exact answer is far below 1 mm
# within 20 km of the origin.

import pymap3d  # noqa: E402

from carma.environment.geometry import GeometryError, geodesy  # noqa: E402

_WGS84 = pymap3d.Ellipsoid.from_name("wgs84")
ORIGINS = [
    GeoPoint(38.9558, -77.1497, 85.0),     # TFHRC
    GeoPoint(0.0, 0.0, 0.0),
    GeoPoint(-33.8688, 151.2093, 58.0),
    GeoPoint(64.1466, -21.9426, 10.0),
    GeoPoint(89.95, 45.0, 0.0),            # the grid below crosses the pole
    GeoPoint(-0.5, 179.999, -30.0),        # and the dateline
]


def _grid_enu(radius_m: float = 20000.0, steps: int = 21):
    """East/north on a square grid of +-radius_m, up from -500 m to +3000 m."""
    axis = np.linspace(-radius_m, radius_m, steps)
    e, n, u = np.meshgrid(axis, axis, np.array([-500.0, 0.0, 35.0, 3000.0]), indexing="ij")
    return e.ravel(), n.ravel(), u.ravel()


def _same(ours, theirs) -> int:
    """Number of values that differ in any bit (NaN equals NaN)."""
    bad = 0
    for a, b in zip(ours, theirs):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        bad += int(np.sum((a != b) & ~(np.isnan(a) & np.isnan(b))))
    return bad


@pytest.mark.parametrize("origin", ORIGINS)
def test_local_frame_is_pymap3d_bit_for_bit_vectorised(origin):
    frame = LocalFrame(origin)
    o = (origin.latitude_deg, origin.longitude_deg, origin.altitude_m)
    e, n, u = _grid_enu()
    geo = frame.to_geodetic(e, n, u)
    assert _same(geo, pymap3d.enu2geodetic(e, n, u, *o, ell=_WGS84, deg=True)) == 0
    assert _same(frame.to_enu(*geo), pymap3d.geodetic2enu(*geo, *o, ell=_WGS84, deg=True)) == 0
    ecef = frame.enu_to_ecef(e, n, u)
    assert _same(ecef, pymap3d.enu2ecef(e, n, u, *o, ell=_WGS84, deg=True)) == 0
    assert _same(frame.ecef_to_enu(*ecef), pymap3d.ecef2enu(*ecef, *o, ell=_WGS84, deg=True)) == 0
    assert _same(ecef_to_geodetic(*ecef), pymap3d.ecef2geodetic(*ecef, ell=_WGS84, deg=True)) == 0
    assert _same(geodetic_to_ecef(*geo), pymap3d.geodetic2ecef(*geo, ell=_WGS84, deg=True)) == 0


@pytest.mark.parametrize("origin", ORIGINS)
def test_local_frame_is_pymap3d_bit_for_bit_scalar(origin):
    frame = LocalFrame(origin)
    o = (origin.latitude_deg, origin.longitude_deg, origin.altitude_m)
    e, n, u = _grid_enu(steps=9)
    bad = 0
    for ei, ni, ui in zip(e.tolist(), n.tolist(), u.tolist()):
        geo = frame.to_geodetic(ei, ni, ui)
        assert all(type(v) is float for v in geo)
        bad += _same(geo, pymap3d.enu2geodetic(ei, ni, ui, *o, ell=_WGS84, deg=True))
        bad += _same(frame.to_enu(*geo), pymap3d.geodetic2enu(*geo, *o, ell=_WGS84, deg=True))
        ecef = frame.enu_to_ecef(ei, ni, ui)
        bad += _same(ecef, pymap3d.enu2ecef(ei, ni, ui, *o, ell=_WGS84, deg=True))
        bad += _same(frame.ecef_to_enu(*ecef), pymap3d.ecef2enu(*ecef, *o, ell=_WGS84, deg=True))
    assert bad == 0


def test_ecef_to_geodetic_special_points_match_pymap3d():
    """The Earth's centre, the poles, the axis and the focal disc take pymap3d's branches."""
    points = np.array([
        (0.0, 0.0, 0.0), (0.0, 0.0, 6356752.0), (0.0, 0.0, -6356752.0), (0.0, 0.0, 1e-9),
        (6378137.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1e-9, 1e-9, 7e6), (-6378137.0, 0.0, 0.0),
    ])
    theirs = pymap3d.ecef2geodetic(points[:, 0], points[:, 1], points[:, 2], ell=_WGS84, deg=True)
    assert _same(ecef_to_geodetic(points[:, 0], points[:, 1], points[:, 2]), theirs) == 0
    for i, (x, y, z) in enumerate(points.tolist()):
        assert _same(ecef_to_geodetic(x, y, z), [t[i] for t in theirs]) == 0


def test_closed_form_error_is_far_below_1_mm_within_20_km():
    """ECEF -> geodetic is one closed-form step (You 2000): measure its error exactly.

    Geodetic -> ECEF is exact by construction, so a point made from a known (lat, lon, h)
    and converted back measures the inverse's error: the latitude and longitude errors
    as ground distances (meridian and prime-vertical radii) and the height error, over a
    grid of +-20 km around each origin and -500..+3000 m.  The bound asserted (10 um) is
    100 times below the 1 mm the platform needs; the measured maximum is printed.
    """
    worst_m = 0.0
    for origin in ORIGINS:
        frame = LocalFrame(origin)
        e, n, u = _grid_enu()
        # the truth: geodetic coordinates of the grid, from a different route (pyproj)
        lon, lat, alt = _pyproj_enu(origin).transform(e, n, u, direction="INVERSE")
        x, y, z = geodetic_to_ecef(lat, lon, alt)
        lat2, lon2, alt2 = ecef_to_geodetic(x, y, z)
        phi = np.radians(lat)
        w = np.sqrt(1.0 - 0.00669437999014 * np.sin(phi) ** 2)
        meridian_m = 6378137.0 * (1.0 - 0.00669437999014) / w**3
        prime_m = 6378137.0 / w
        d_lon = (lon2 - lon + 180.0) % 360.0 - 180.0
        err = np.maximum.reduce([
            np.abs(np.radians(lat2 - lat)) * meridian_m,
            np.abs(np.radians(d_lon)) * prime_m * np.cos(phi),
            np.abs(alt2 - alt),
        ])
        worst_m = max(worst_m, float(np.max(err)))
        # and the frame round trip ENU -> geodetic -> ENU
        back = np.array(frame.to_enu(*frame.to_geodetic(e, n, u)))
        worst_m = max(worst_m, float(np.max(np.abs(back - np.array([e, n, u])))))
    print(f"closed-form geodesy: max error within 20 km of the origins = {worst_m:.3e} m")
    assert worst_m < 1e-5


def test_scalar_types_give_floats_and_arrays_give_arrays():
    frame = LocalFrame(GeoPoint(38.9558, -77.1497, 85.0))
    for value in (38.96, np.float64(38.96), 39):
        lat, lon, alt = frame.to_geodetic(*frame.to_enu(value, -77.15, 80))
        assert type(lat) is float and abs(lat - value) < 1e-9
    e, n, u = frame.to_enu(np.array([38.96, 38.97]), -77.15, 80.0)
    assert e.shape == n.shape == u.shape == (2,)


def test_geodetic_to_enu_functions_use_the_frame():
    origin = GeoPoint(38.9558, -77.1497, 85.0)
    assert geodetic_to_enu(38.96, -77.15, 80.0, origin) == LocalFrame(origin).to_enu(38.96, -77.15, 80.0)
    assert enu_to_geodetic(10.0, 20.0, 1.0, origin) == LocalFrame(origin).to_geodetic(10.0, 20.0, 1.0)


@pytest.mark.parametrize("origin,needle", [
    (GeoPoint(float("nan"), 0.0, 0.0), "latitude_deg"),
    (GeoPoint(0.0, float("inf"), 0.0), "longitude_deg"),
    (GeoPoint(0.0, 0.0, "85"), "altitude_m"),
    (GeoPoint(91.0, 0.0, 0.0), "outside"),
])
def test_local_frame_rejects_a_bad_origin(origin, needle):
    with pytest.raises(GeometryError, match=needle):
        LocalFrame(origin)


def test_libm_hypot_is_numpys():
    rng = np.random.default_rng(3)
    a, b = rng.uniform(-7e6, 7e6, 2000), rng.uniform(-7e6, 7e6, 2000)
    assert all(geodesy._hypot(x, y) == float(np.hypot(x, y)) for x, y in zip(a.tolist(), b.tolist()))
