"""WGS-84 geodesy: geodetic <-> ECEF <-> local ENU, in closed form.

Angles are degrees, distances metres.  A :class:`LocalFrame` is a local tangent plane
(east, north, up) anchored at a geodetic origin; the simulator, the route and sensor
fusion all use one per road or per route ("map" frame).

Every conversion is exact to floating point (no flat-earth approximation):

* geodetic -> ECEF is the textbook closed form (prime-vertical radius of curvature);
* ECEF <-> ENU is a rotation plus a translation, with the origin's ECEF position and the
  sines and cosines of its latitude and longitude computed once per frame;
* ECEF -> geodetic is You (2000), "Transformation of Cartesian to Geodetic Coordinates
  without Iterations" (J. Surv. Eng. 126(1)): a closed-form reduced latitude refined by
  one Newton-type step (its eqn. 13), then the geodetic latitude and the height.  Its
  error is below a micrometre for points within tens of kilometres of the surface
  (``tests/environment/test_geometry_geodesy.py`` measures it).

These are the formulas pymap3d implements, evaluated in the same order, so the results
are bit-for-bit pymap3d's (the tests check that too).  pymap3d is kept as the reference
but not called: its per-call overhead on scalars (0-d arrays, boolean masks, origin
recomputed on every ENU call) made ``ecef2geodetic`` the largest single entry of a
platoon scenario's profile.  Scalar inputs take a pure-``math`` path (``hypot`` is libm's,
as numpy's is: ``math.hypot`` rounds differently); arrays take a vectorised
numpy path without masked assignments.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math
from dataclasses import dataclass, field
from functools import lru_cache
from collections.abc import Callable
from typing import Any

import numpy as np
import pymap3d

from carma.environment.geometry.errors import GeometryError

__all__ = [
    "GeoPoint",
    "LocalFrame",
    "geodetic_to_ecef",
    "ecef_to_geodetic",
    "ecef_to_geodetic_batch",
    "geodetic_to_enu",
    "enu_to_geodetic",
    "heading_deg_to_enu_yaw_rad",
    "enu_yaw_rad_to_heading_deg",
]

_WGS84 = pymap3d.Ellipsoid.from_name("wgs84")

#: Semi-major and semi-minor axes of WGS-84 [m], as pymap3d holds them.
_A_M: float = float(_WGS84.semimajor_axis)
_B_M: float = float(_WGS84.semiminor_axis)
_A2_M2 = _A_M**2
_B2_M2 = _B_M**2
_B_OVER_A_SQ = (_B_M / _A_M) ** 2
_A_OVER_B = _A_M / _B_M
#: Linear eccentricity sqrt(a^2 - b^2) [m] and its square.
_E_M = math.sqrt(_A_M**2 - _B_M**2)
_E2_M2 = _E_M**2
_TWO_E_M = 2 * _E_M
#: |Beta| at or above this is a pole (pymap3d's float-precision patch).
_LIM_PI2 = math.pi / 2 - float(np.finfo(np.float64).eps)
#: numpy.isclose(v, 0)'s default absolute tolerance.
_ISCLOSE_ATOL = 1e-8

_sin, _cos, _tan, _atan, _atan2, _sqrt = math.sin, math.cos, math.tan, math.atan, math.atan2, math.sqrt
_radians, _degrees = math.radians, math.degrees


def _libm_hypot() -> Callable[[float, float], float]:
    """The C library's ``hypot``, which numpy's ``np.hypot`` calls.

    ``math.hypot`` has its own algorithm and rounds differently from libm in about 1 % of
    cases; calling libm directly (ctypes) keeps scalar results bit-identical to the array
    path and costs less than a numpy scalar call.  Falls back to ``np.hypot``.
    """
    try:
        name = ctypes.util.find_library("m")
        fn = ctypes.CDLL(name).hypot if name else None
    except (OSError, AttributeError):
        fn = None
    if fn is None:
        np_hypot = np.hypot
        return lambda a, b: float(np_hypot(a, b))
    fn.restype = ctypes.c_double
    fn.argtypes = [ctypes.c_double, ctypes.c_double]
    if fn(3e300, 4e300) != float(np.hypot(3e300, 4e300)) or fn(0.1, 0.7) != float(np.hypot(0.1, 0.7)):
        np_hypot = np.hypot
        return lambda a, b: float(np_hypot(a, b))
    return fn


_hypot = _libm_hypot()


_SCALAR_TYPES = (float, int, np.floating, np.integer)  # np.float64 is a float; bool an int


def _is_scalar(*values: Any) -> bool:
    """True when every value is a real number (not an array): the pure-``math`` path applies."""
    for v in values:
        if type(v) is not float and not isinstance(v, _SCALAR_TYPES):
            return False
    return True


@dataclass(frozen=True, slots=True)
class GeoPoint:
    """A WGS-84 position: latitude and longitude in degrees, altitude above the ellipsoid in m."""

    latitude_deg: float
    longitude_deg: float
    altitude_m: float = 0.0


# ------------------------------------------------------------------ geodetic <-> ECEF


def _geodetic_to_ecef_scalar(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    lat = _radians(lat_deg)
    lon = _radians(lon_deg)
    clat, slat = _cos(lat), _sin(lat)
    n_m = _A2_M2 / _hypot(_A_M * clat, _B_M * slat)  # prime-vertical radius of curvature
    return ((n_m + alt_m) * clat * _cos(lon), (n_m + alt_m) * clat * _sin(lon),
            (n_m * _B_OVER_A_SQ + alt_m) * slat)


def _geodetic_to_ecef_array(lat_deg: Any, lon_deg: Any, alt_m: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lat = np.radians(lat_deg)
    lon = np.radians(lon_deg)
    clat, slat = np.cos(lat), np.sin(lat)
    n_m = _A2_M2 / np.hypot(_A_M * clat, _B_M * slat)
    return ((n_m + alt_m) * clat * np.cos(lon), (n_m + alt_m) * clat * np.sin(lon),
            (n_m * _B_OVER_A_SQ + alt_m) * slat)


def _ecef_to_geodetic_scalar(x_m: float, y_m: float, z_m: float) -> tuple[float, float, float]:
    r = _sqrt(x_m * x_m + y_m * y_m + z_m * z_m)
    q = r**2 - _E2_M2  # libm pow, as on pymap3d's numpy scalar (x * x on arrays, below)
    u = _sqrt(0.5 * q + 0.5 * _hypot(q, _TWO_E_M * z_m))  # You (2000) eqn. 4a
    hxy = _hypot(x_m, y_m)
    hue = _hypot(u, _E_M)
    if abs(u) <= _ISCLOSE_ATOL or abs(hxy) <= _ISCLOSE_ATOL:  # on the axis or the focal disc
        beta = 0.0 if abs(z_m) <= _ISCLOSE_ATOL else (math.pi / 2 if z_m > 0 else -math.pi / 2)
    else:
        beta = _atan(hue / u * z_m / hxy)  # eqn. 4b
        beta += ((_B_M * u - _A_M * hue + _E2_M2) * _sin(beta)) / (
            _A_M * hue * 1 / _cos(beta) - _E2_M2 * _cos(beta))  # eqn. 13
    pole = beta >= _LIM_PI2 or beta <= -_LIM_PI2
    lat = (math.pi / 2 if beta > 0 else -math.pi / 2) if pole else _atan(_A_OVER_B * _tan(beta))  # eqn. 4c
    lon = _atan2(y_m, x_m)
    cos_beta = 0.0 if pole else _cos(beta)
    alt = _hypot(z_m - _B_M * _sin(beta), hxy - _A_M * cos_beta)  # eqn. 7
    if x_m * x_m / _A2_M2 + y_m * y_m / _A2_M2 + z_m * z_m / _B2_M2 < 1:
        alt = -alt  # inside the ellipsoid
    return _degrees(lat), _degrees(lon), alt


def _ecef_to_geodetic_array(x_m: Any, y_m: Any, z_m: Any, libm_square: bool = False
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x, y, z = np.broadcast_arrays(np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float),
                                  np.asarray(z_m, dtype=float))
    r = np.sqrt(x * x + y * y + z * z)
    if libm_square:
        # r**2 through libm pow, element by element, as the scalar path computes it: an
        # array exponent keeps numpy from turning the power into r * r, which rounds
        # differently from pow in about 1 case in 2000.
        q = np.power(r, np.full(r.shape, 2.0)) - _E2_M2
    else:
        q = r * r - _E2_M2
    u = np.sqrt(0.5 * q + 0.5 * np.hypot(q, _TWO_E_M * z))
    hxy = np.hypot(x, y)
    hue = np.hypot(u, _E_M)
    bad = (np.abs(u) <= _ISCLOSE_ATOL) | (np.abs(hxy) <= _ISCLOSE_ATOL)
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = np.arctan(hue / u * z / hxy)
        beta = beta + ((_B_M * u - _A_M * hue + _E2_M2) * np.sin(beta)) / (
            _A_M * hue * 1 / np.cos(beta) - _E2_M2 * np.cos(beta))
        if bad.any():
            axis = np.where(np.abs(z) <= _ISCLOSE_ATOL, 0.0, np.where(z > 0, math.pi / 2, -math.pi / 2))
            beta = np.where(bad, axis, beta)
        lat = np.arctan(_A_OVER_B * np.tan(beta))
    lat = np.where(beta >= _LIM_PI2, math.pi / 2, lat)
    lat = np.where(beta <= -_LIM_PI2, -math.pi / 2, lat)
    lon = np.arctan2(y, x)
    cos_beta = np.cos(beta)
    cos_beta = np.where((beta >= _LIM_PI2) | (beta <= -_LIM_PI2), 0.0, cos_beta)
    alt = np.hypot(z - _B_M * np.sin(beta), hxy - _A_M * cos_beta)
    inside = x * x / _A2_M2 + y * y / _A2_M2 + z * z / _B2_M2 < 1
    alt = np.where(inside, -alt, alt)
    return np.degrees(lat), np.degrees(lon), alt


def geodetic_to_ecef(lat_deg, lon_deg, alt_m):
    """Geodetic (deg, deg, m) to ECEF (m, m, m).  Accepts scalars (floats out) or numpy arrays."""
    if (type(lat_deg) is float and type(lon_deg) is float and type(alt_m) is float) or _is_scalar(lat_deg, lon_deg, alt_m):
        return _geodetic_to_ecef_scalar(lat_deg, lon_deg, alt_m)
    return _geodetic_to_ecef_array(lat_deg, lon_deg, alt_m)


def ecef_to_geodetic(x_m, y_m, z_m):
    """ECEF (m) to geodetic (deg, deg, m).  Accepts scalars (floats out) or numpy arrays."""
    if (type(x_m) is float and type(y_m) is float and type(z_m) is float) or _is_scalar(x_m, y_m, z_m):
        return _ecef_to_geodetic_scalar(x_m, y_m, z_m)
    return _ecef_to_geodetic_array(x_m, y_m, z_m)


def ecef_to_geodetic_batch(x_m, y_m, z_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ECEF (m) arrays to geodetic (deg, deg, m) arrays, each element bit-identical to the
    scalar :func:`ecef_to_geodetic` of that point.

    One vectorised pass for a whole path or message, for code that used to convert point
    by point and must keep its results to the last bit (the array form of
    :func:`ecef_to_geodetic` squares as pymap3d does on arrays, the scalar form as it does
    on scalars, and the two differ in the last bit now and then).
    """
    return _ecef_to_geodetic_array(x_m, y_m, z_m, libm_square=True)


@lru_cache(maxsize=64)
def _frame_for(origin: GeoPoint) -> LocalFrame:
    return LocalFrame(origin)


def geodetic_to_enu(lat_deg, lon_deg, alt_m, origin: GeoPoint):
    """Geodetic to east/north/up metres relative to ``origin``."""
    return _frame_for(origin).to_enu(lat_deg, lon_deg, alt_m)


def enu_to_geodetic(e_m, n_m, u_m, origin: GeoPoint):
    """East/north/up metres relative to ``origin`` to geodetic (deg, deg, m)."""
    return _frame_for(origin).to_geodetic(e_m, n_m, u_m)


def heading_deg_to_enu_yaw_rad(heading_deg: float) -> float:
    """Compass heading (clockwise from north, deg) to ENU yaw (counter-clockwise from east, rad)."""
    return math.radians(90.0 - heading_deg)


def enu_yaw_rad_to_heading_deg(yaw_rad: float) -> float:
    """ENU yaw (rad, CCW from east) to compass heading in [0, 360) degrees."""
    return (90.0 - math.degrees(yaw_rad)) % 360.0


# ------------------------------------------------------------------ local tangent plane


@dataclass(frozen=True, slots=True)
class LocalFrame:
    """A local tangent plane (ENU) anchored at ``origin``.

    Conversions are exact (through ECEF), not flat-earth approximations, so geometry
    code exercised here behaves as it would on a real road.  The origin's ECEF position
    and the sines and cosines of its latitude and longitude are computed once, at
    construction; every method takes scalars (floats out) or numpy arrays (arrays out,
    one vectorised pass: convert a whole path or message in one call, not per point).
    """

    origin: GeoPoint
    _ecef0_m: tuple[float, float, float] = field(init=False, repr=False, compare=False)
    _trig: tuple[float, float, float, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        o = self.origin
        for name in ("latitude_deg", "longitude_deg", "altitude_m"):
            value = getattr(o, name)
            if not isinstance(value, _SCALAR_TYPES) or not math.isfinite(value):
                raise GeometryError(f"LocalFrame: origin {name} must be a finite number, got {value!r}")
        if abs(o.latitude_deg) > 90.0:
            raise GeometryError(f"LocalFrame: origin latitude_deg {o.latitude_deg} is outside [-90, 90]")
        lat0, lon0 = _radians(o.latitude_deg), _radians(o.longitude_deg)
        object.__setattr__(self, "_ecef0_m", _geodetic_to_ecef_scalar(o.latitude_deg, o.longitude_deg, o.altitude_m))
        object.__setattr__(self, "_trig", (_sin(lat0), _cos(lat0), _sin(lon0), _cos(lon0)))

    # ECEF displacement (u, v, w) <-> ENU, pymap3d's uvw2enu / enu2uvw in the same order
    def _uvw_to_enu(self, du, dv, dw):
        slat, clat, slon, clon = self._trig
        t = clon * du + slon * dv
        return -slon * du + clon * dv, -slat * t + clat * dw, clat * t + slat * dw

    def _enu_to_uvw(self, e, n, up):
        slat, clat, slon, clon = self._trig
        t = clat * up - slat * n
        return clon * t - slon * e, slon * t + clon * e, slat * up + clat * n

    def to_enu(self, lat_deg, lon_deg, alt_m=0.0):
        """Geodetic (deg, deg, m) -> (east, north, up) [m] in this frame."""
        x0, y0, z0 = self._ecef0_m
        if (type(lat_deg) is float and type(lon_deg) is float and type(alt_m) is float) \
                or _is_scalar(lat_deg, lon_deg, alt_m):
            x, y, z = _geodetic_to_ecef_scalar(lat_deg, lon_deg, alt_m)
        else:
            x, y, z = _geodetic_to_ecef_array(lat_deg, lon_deg, alt_m)
        slat, clat, slon, clon = self._trig  # _uvw_to_enu, inlined: this is the hot path
        du, dv, dw = x - x0, y - y0, z - z0
        t = clon * du + slon * dv
        return -slon * du + clon * dv, -slat * t + clat * dw, clat * t + slat * dw

    def to_geodetic(self, e_m, n_m, u_m=0.0):
        """(east, north, up) [m] in this frame -> geodetic (deg, deg, m)."""
        if (type(e_m) is float and type(n_m) is float and type(u_m) is float) or _is_scalar(e_m, n_m, u_m):
            x0, y0, z0 = self._ecef0_m
            du, dv, dw = self._enu_to_uvw(e_m, n_m, u_m)
            return _ecef_to_geodetic_scalar(x0 + du, y0 + dv, z0 + dw)
        return _ecef_to_geodetic_array(*self.enu_to_ecef(e_m, n_m, u_m))

    def ecef_to_enu(self, x_m, y_m, z_m):
        """ECEF [m] -> (east, north, up) [m] in this frame (a translation and a rotation)."""
        x0, y0, z0 = self._ecef0_m
        if not _is_scalar(x_m, y_m, z_m):
            x_m, y_m, z_m = (np.asarray(v, dtype=float) for v in (x_m, y_m, z_m))
        return self._uvw_to_enu(x_m - x0, y_m - y0, z_m - z0)

    def enu_to_ecef(self, e_m, n_m, u_m=0.0):
        """(east, north, up) [m] in this frame -> ECEF [m] (a rotation and a translation)."""
        x0, y0, z0 = self._ecef0_m
        if not _is_scalar(e_m, n_m, u_m):
            e_m, n_m, u_m = (np.asarray(v, dtype=float) for v in (e_m, n_m, u_m))
        du, dv, dw = self._enu_to_uvw(e_m, n_m, u_m)
        return x0 + du, y0 + dv, z0 + dw

    def enu_rotation_to_ecef(self) -> np.ndarray:
        """3x3 rotation matrix whose columns are the E, N, U unit vectors in ECEF."""
        sl, cl, so, co = self._trig
        return np.array([
            [-so, -sl * co, cl * co],
            [co, -sl * so, cl * so],
            [0.0, cl, sl],
        ])
