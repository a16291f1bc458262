"""External objects in route space (pure logic; the node is :mod:`.node`).

Sensor fusion reports objects in the *map* frame (ENU at the map origin); the route
works in its own frame (ENU at its first waypoint).  :class:`MapToRoute` is the exact
rigid transform between the two (through ECEF), reduced to the horizontal plane: for
frames a few kilometres apart the horizontal error of dropping the vertical is well
under a millimetre.

Per object :class:`RoadwayModel` gives downtrack, crosstrack and lane (the same
projection the route uses for the host), the velocity split along and across the route,
the footprint's extent along and across the route, the position variance in route axes,
and the distance to the host: centre to centre and bumper to bumper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Protocol, Sequence

import numpy as np

from carma.environment.geometry import LocalFrame, heading_deg_to_enu_yaw_rad
from carma.environment.roadway.errors import RoadwayError
from carma.environment.route import Route, RouteError, RoutePosition

__all__ = ["MapToRoute", "TrackedObject", "HostInRoute", "RoadwayObject", "RoadwayModel"]

SOURCE_V2X = 2
"""Bit of ExternalObject.sources meaning 'heard over V2X' (carma_msgs/ExternalObject.SOURCE_V2X)."""


#: Object lists shorter than this are placed object by object (the same results): measured
#: break-even of the vectorised pass (about 7 objects, its ~100 numpy calls per list).
BATCH_MIN_OBJECTS = 8


class MapToRoute:
    """Horizontal rigid transform from a map ENU frame to a route ENU frame."""

    def __init__(self, map_frame: LocalFrame, route_frame: LocalFrame) -> None:
        r_map = map_frame.enu_rotation_to_ecef()
        r_route = route_frame.enu_rotation_to_ecef()
        o_map = np.array(map_frame.enu_to_ecef(0.0, 0.0, 0.0), dtype=float)
        o_route = np.array(route_frame.enu_to_ecef(0.0, 0.0, 0.0), dtype=float)
        self.rotation = r_route.T @ r_map                 # map ENU -> route ENU
        self.translation = r_route.T @ (o_map - o_route)  # map origin in route ENU
        self._r2 = self.rotation[:2, :2]
        self.yaw_offset_rad = math.atan2(self.rotation[1, 0], self.rotation[0, 0])

    def point(self, x_m: float, y_m: float, z_m: float = 0.0) -> tuple[float, float]:
        p = self.rotation @ np.array([x_m, y_m, z_m]) + self.translation
        return float(p[0]), float(p[1])

    def vector(self, vx: float, vy: float) -> tuple[float, float]:
        v = self._r2 @ np.array([vx, vy])
        return float(v[0]), float(v[1])

    def covariance(self, cov2: np.ndarray) -> np.ndarray:
        return self._r2 @ cov2 @ self._r2.T


class TrackedObject(Protocol):
    """What the roadway needs of a tracked object (carma_msgs/ExternalObject has it)."""

    id: int
    bsm_id: str
    static_id: str
    sources: int
    object_class: int
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    covariance: Sequence[float]   # 16 values: [x y vx vy] row-major
    length_m: float
    width_m: float
    heading_deg: float


@dataclass(frozen=True, slots=True)
class HostInRoute:
    """The host in route space at ``stamp_s``."""

    stamp_s: float
    downtrack_m: float
    crosstrack_m: float
    lane_index: int
    segment_index: int
    speed_mps: float
    length_m: float

    def downtrack_at(self, time_s: float, max_extrapolation_s: float = 0.5) -> float:
        """Downtrack extrapolated at the current speed to ``time_s`` (at most
        ``max_extrapolation_s`` either way), to compare with objects stamped then."""
        dt = min(max(time_s - self.stamp_s, -max_extrapolation_s), max_extrapolation_s)
        return self.downtrack_m + self.speed_mps * dt


@dataclass(frozen=True, slots=True)
class RoadwayObject:
    """One external object in route space."""

    id: int
    bsm_id: str
    static_id: str
    object_class: int
    sources: int
    connected: bool
    downtrack_m: float
    crosstrack_m: float
    downtrack_variance_m2: float
    crosstrack_variance_m2: float
    lane_index: int
    segment_index: int
    length_m: float               # along the route
    width_m: float                # across the route
    speed_mps: float              # along the route
    crosstrack_speed_mps: float   # across the route, positive left
    relative_downtrack_m: float   # object minus host, centre to centre (NaN without host)
    gap_m: float                  # bumper to bumper along the route, negative: overlap (NaN without host)


def _finite(value: float, what: str, obj_id: int) -> float:
    x = float(value)
    if not math.isfinite(x):
        raise RoadwayError(f"tracked object {obj_id}: {what} is not finite ({value})")
    return x


class RoadwayModel:
    """Places the host and external objects of one map frame on one route."""

    def __init__(self, route: Route, map_frame: LocalFrame) -> None:
        self.route = route
        self.map_frame = map_frame
        self.map_to_route = MapToRoute(map_frame, route.frame)
        # per route segment: its unit direction and the rotation into (along, across)
        self._segment_axes: dict[int, tuple[float, float, np.ndarray]] = {}
        self._tables = None  # batch.SegmentTables, on first use

    def _axes(self, segment_index: int) -> tuple[float, float, np.ndarray]:
        axes = self._segment_axes.get(segment_index)
        if axes is None:
            yaw = self.route.segments[segment_index].yaw_rad
            ux, uy = math.cos(yaw), math.sin(yaw)
            axes = (ux, uy, np.array([[ux, uy], [-uy, ux]]))
            self._segment_axes[segment_index] = axes
        return axes

    def locate_map(self, x_m: float, y_m: float, hint_segment: int | None = None) -> RoutePosition:
        e, n = self.map_to_route.point(x_m, y_m)
        return self.route.locate_enu(e, n, hint_segment=hint_segment)

    def host(self, stamp_s: float, latitude_deg: float, longitude_deg: float, speed_mps: float,
             length_m: float, hint_segment: int | None = None) -> HostInRoute:
        pos = self.route.locate(latitude_deg, longitude_deg, hint_segment=hint_segment)
        return HostInRoute(stamp_s, pos.downtrack_m, pos.crosstrack_m, pos.lane_index,
                           pos.segment_index, float(speed_mps), float(length_m))

    def place(self, obj: TrackedObject, stamp_s: float, host: HostInRoute | None = None) -> RoadwayObject:
        """One object in route space; ``stamp_s`` is the time of the object list."""
        oid = int(obj.id)
        x = _finite(obj.x_m, "x_m", oid)
        y = _finite(obj.y_m, "y_m", oid)
        vx = _finite(obj.vx_mps, "vx_mps", oid)
        vy = _finite(obj.vy_mps, "vy_mps", oid)
        length = _finite(obj.length_m, "length_m", oid)
        width = _finite(obj.width_m, "width_m", oid)
        heading = _finite(obj.heading_deg, "heading_deg", oid)
        hint = host.segment_index if host is not None else None
        pos = self.locate_map(x, y, hint)
        seg = self.route.segments[pos.segment_index]
        ux, uy, axes = self._axes(pos.segment_index)
        ve, vn = self.map_to_route.vector(vx, vy)
        along_speed = ve * ux + vn * uy
        across_speed = -ve * uy + vn * ux
        yaw_route = heading_deg_to_enu_yaw_rad(heading) + self.map_to_route.yaw_offset_rad
        rel = yaw_route - seg.yaw_rad
        c, s = abs(math.cos(rel)), abs(math.sin(rel))
        extent_along = length * c + width * s
        extent_across = length * s + width * c
        cov = np.asarray(obj.covariance, dtype=float).reshape(-1)
        if cov.size >= 16 and np.isfinite(cov[:16]).all():
            c4 = cov[:16].reshape(4, 4)
            c2 = self.map_to_route.covariance(c4[:2, :2])
            cr = axes @ c2 @ axes.T
            var_dt, var_ct = float(cr[0, 0]), float(cr[1, 1])
        else:
            var_dt = var_ct = math.nan
        if host is not None:
            rel_dt = pos.downtrack_m - host.downtrack_at(stamp_s)
            gap = abs(rel_dt) - (host.length_m + extent_along) / 2.0
        else:
            rel_dt = gap = math.nan
        return RoadwayObject(
            id=oid, bsm_id=str(obj.bsm_id), static_id=str(obj.static_id),
            object_class=int(obj.object_class), sources=int(obj.sources),
            connected=bool(int(obj.sources) & SOURCE_V2X),
            downtrack_m=pos.downtrack_m, crosstrack_m=pos.crosstrack_m,
            downtrack_variance_m2=var_dt, crosstrack_variance_m2=var_ct,
            lane_index=pos.lane_index, segment_index=pos.segment_index,
            length_m=extent_along, width_m=extent_across,
            speed_mps=along_speed, crosstrack_speed_mps=across_speed,
            relative_downtrack_m=rel_dt, gap_m=gap,
        )

    def place_all(self, objects: Iterable[TrackedObject], stamp_s: float,
                  host: HostInRoute | None = None) -> list[RoadwayObject]:
        """Every object in route space, sorted by downtrack (the first bad object raises)."""
        placed, errors = self.place_many(list(objects), stamp_s, host)
        if errors:
            raise errors[0]
        placed.sort(key=lambda o: o.downtrack_m)
        return placed

    def place_many(self, objects: Sequence[TrackedObject], stamp_s: float, host: HostInRoute | None = None
                   ) -> tuple[list[RoadwayObject], list[RoadwayError | RouteError]]:
        """:meth:`place` for a whole object list in one vectorised pass (bit for bit what
        :meth:`place` gives each object; see :mod:`carma.environment.roadway.batch`).

        Returns the objects placed (input order) and the errors of those that could not be
        (input order).
        """
        if len(objects) < BATCH_MIN_OBJECTS:  # a few objects: the batch's fixed numpy cost is not repaid
            return self._place_each(objects, stamp_s, host)
        from carma.environment.roadway.batch import place_many

        return place_many(self, objects, stamp_s, host)

    def _segment_tables(self):
        """Per-segment arrays for :func:`~carma.environment.roadway.batch.place_many` (built once)."""
        if self._tables is None:
            from carma.environment.roadway.batch import SegmentTables

            self._tables = SegmentTables.of(self)
        return self._tables

    def _place_each(self, objects: Sequence[TrackedObject], stamp_s: float, host: HostInRoute | None
                    ) -> tuple[list[RoadwayObject], list[RoadwayError | RouteError]]:
        placed: list[RoadwayObject] = []
        errors: list[RoadwayError | RouteError] = []
        for obj in objects:
            try:
                placed.append(self.place(obj, stamp_s, host))
            except (RoadwayError, RouteError) as exc:
                errors.append(exc)
        return placed, errors
