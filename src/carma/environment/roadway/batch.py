"""A whole object list placed in route space in one vectorised pass.

:meth:`RoadwayModel.place <carma.environment.roadway.space.RoadwayModel.place>` is the
definition (one object, Python floats and small numpy products); the roadway node places
every object list it receives (10 Hz, a dozen or more objects per list, per vehicle) with
:func:`place_many`, which gives each object exactly what ``place`` gives it, bit for bit:

* the same arithmetic, elementwise on arrays (IEEE operations round the same on an array
  element as on a float), in the same order;
* the 3x3 and 2x2 products through stacked ``np.matmul`` calls, which run the kernel the
  single products run once per item;
* the route projection through :meth:`Route.locate_enu_many`, itself bit-identical to
  ``locate_enu``; ``cos`` and ``sin`` through ``math`` (libm), as ``place`` calls them.

``tests/environment/test_roadway_batch.py`` holds the two to the same bits on random
traffic over every shipped route.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from carma.environment.roadway.errors import RoadwayError
from carma.environment.route import RouteError

if TYPE_CHECKING:  # pragma: no cover - types only
    from carma.environment.roadway.space import (
        HostInRoute,
        RoadwayModel,
        RoadwayObject,
        TrackedObject,
    )

__all__ = ["SegmentTables", "place_many"]

#: The numeric fields of a tracked object that placing it reads, in the order it checks them.
PLACED_FIELDS = ("x_m", "y_m", "vx_mps", "vy_mps", "length_m", "width_m", "heading_deg")


@dataclass(frozen=True)
class SegmentTables:
    """Per route segment, as arrays: what placing an object reads from its segment.

    Depends only on the route, so a model builds it once.  ``moves`` is the number of
    lanes the route line moves left over the segment (0 where it does not move; ``moving``
    says which do), as :meth:`RouteSegment.lane_index` uses it.
    """

    start_m: np.ndarray
    length_m: np.ndarray
    yaw_rad: np.ndarray
    ux: np.ndarray
    uy: np.ndarray
    axes: np.ndarray          # (S, 2, 2): rows (ux, uy) and (-uy, ux)
    lane_count: np.ndarray
    lane_width_m: np.ndarray
    right_edge_m: np.ndarray
    moves: np.ndarray
    moving: np.ndarray

    @classmethod
    def of(cls, model: RoadwayModel) -> SegmentTables:
        segments = model.route.segments
        axes = [model._axes(seg.index) for seg in segments]
        lanes = [seg._lanes for seg in segments]
        moves = [0 if lane[5] is None else lane[5] for lane in lanes]
        return cls(
            start_m=np.array([seg.start_downtrack_m for seg in segments]),
            length_m=np.array([seg.length_m for seg in segments]),
            yaw_rad=np.array([seg.yaw_rad for seg in segments]),
            ux=np.array([a[0] for a in axes]), uy=np.array([a[1] for a in axes]),
            axes=np.array([a[2] for a in axes]),
            lane_count=np.array([lane[0] for lane in lanes]),
            lane_width_m=np.array([lane[1] for lane in lanes]),
            right_edge_m=np.array([lane[2] for lane in lanes]),
            moves=np.array(moves, dtype=float),
            moving=np.array([lane[5] is not None for lane in lanes]),
        )

    def lane_index(self, k: np.ndarray, crosstrack_m: np.ndarray, segment_downtrack_m: np.ndarray) -> np.ndarray:
        """:meth:`RouteSegment.lane_index` of each point (segment ``k``), the same expressions."""
        w = self.lane_width_m[k]
        right = self.right_edge_m[k]
        frac = np.minimum(np.maximum(segment_downtrack_m / self.length_m[k], 0.0), 1.0)
        right = np.where(self.moving[k], right - self.moves[k] * frac * w, right - 0.0 * w)
        lane = np.floor((crosstrack_m - right) / w)
        return np.where((lane >= 0) & (lane < self.lane_count[k]), lane, -1).astype(np.int64)


def _gather(objects: Sequence[TrackedObject], errors: list[RoadwayError | RouteError]
            ) -> tuple[list[TrackedObject], list[int], np.ndarray]:
    """The placeable objects, their ids and their numeric fields (a (N, 7) array); the
    others' errors appended to ``errors``, in order, as :meth:`RoadwayModel.place` words them."""
    from carma.environment.roadway.space import _finite

    kept: list[TrackedObject] = []
    ids: list[int] = []
    rows: list[tuple[float, ...]] = []
    isfinite = math.isfinite
    for obj in objects:
        oid = int(obj.id)
        try:
            values = (float(obj.x_m), float(obj.y_m), float(obj.vx_mps), float(obj.vy_mps),
                      float(obj.length_m), float(obj.width_m), float(obj.heading_deg))
            usable = all(map(isfinite, values))
        except (TypeError, ValueError):
            usable = False
        if not usable:  # field by field as place() checks them: its error, or its exception
            try:
                values = tuple(_finite(getattr(obj, name), name, oid) for name in PLACED_FIELDS)
            except RoadwayError as exc:
                errors.append(exc)
                continue
        kept.append(obj)
        ids.append(oid)
        rows.append(values)
    return kept, ids, np.array(rows, dtype=float).reshape(-1, len(PLACED_FIELDS))


def _variances(model: RoadwayModel, tables: SegmentTables, objects: Sequence[TrackedObject],
               k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Downtrack and crosstrack position variances of each object, as ``place`` computes
    them (NaN without a finite 4x4 covariance): ``axes @ (R @ C @ R.T) @ axes.T``."""
    count = len(objects)
    var_dt = np.full(count, math.nan)
    var_ct = np.full(count, math.nan)
    try:
        covs = np.array([o.covariance for o in objects], dtype=float)
    except ValueError:  # rows of different lengths
        covs = None
    if covs is not None and covs.ndim == 2:
        if covs.shape[1] < 16:
            return var_dt, var_ct
        usable = np.flatnonzero(np.isfinite(covs[:, :16]).all(axis=1))
        c4 = covs[usable, :16].reshape(-1, 4, 4)
    else:
        flat = [np.asarray(o.covariance, dtype=float).reshape(-1) for o in objects]
        usable = np.array([i for i, c in enumerate(flat) if c.size >= 16 and np.isfinite(c[:16]).all()],
                          dtype=np.intp)
        c4 = np.array([flat[i][:16] for i in usable]).reshape(-1, 4, 4)
    if not usable.size:
        return var_dt, var_ct
    r2 = model.map_to_route._r2
    c2 = np.matmul(np.matmul(r2, c4[:, :2, :2]), r2.T)   # MapToRoute.covariance, per object
    axes = tables.axes[k[usable]]
    cr = np.matmul(np.matmul(axes, c2), axes.transpose(0, 2, 1))
    var_dt[usable] = cr[:, 0, 0]
    var_ct[usable] = cr[:, 1, 1]
    return var_dt, var_ct


def place_many(model: RoadwayModel, objects: Sequence[TrackedObject], stamp_s: float,
               host: HostInRoute | None = None) -> tuple[list[RoadwayObject], list[RoadwayError | RouteError]]:
    """Every object of ``objects`` in route space, exactly as ``model.place`` places it.

    Returns the objects placed (input order) and the errors of those that could not be
    (input order, the errors ``place`` raises).
    """
    from carma.environment.roadway.space import SOURCE_V2X, RoadwayObject

    errors: list[RoadwayError | RouteError] = []
    kept, ids, cols = _gather(objects, errors)
    if not kept:
        return [], errors
    tables = model._segment_tables()
    m2r = model.map_to_route
    points = np.zeros((len(kept), 3))
    points[:, :2] = cols[:, :2]
    enu = np.matmul(m2r.rotation, points[:, :, None])[:, :, 0] + m2r.translation
    try:
        located = model.route.locate_enu_many(enu[:, 0], enu[:, 1],
                                              hint_segment=host.segment_index if host is not None else None)
    except RouteError:  # a point the route cannot place: object by object, as place() does
        return model._place_each(objects, stamp_s, host)
    k = located.segment_index
    down, cross = located.downtrack_m, located.crosstrack_m
    velocity = np.matmul(m2r._r2, np.ascontiguousarray(cols[:, 2:4])[:, :, None])[:, :, 0]
    ve, vn = velocity[:, 0], velocity[:, 1]
    ux, uy = tables.ux[k], tables.uy[k]
    length, width = cols[:, 4], cols[:, 5]
    rel = (np.radians(90.0 - cols[:, 6]) + m2r.yaw_offset_rad - tables.yaw_rad[k]).tolist()
    c = np.abs(np.array(list(map(math.cos, rel))))
    s = np.abs(np.array(list(map(math.sin, rel))))
    extent_along = length * c + width * s
    var_dt, var_ct = _variances(model, tables, kept, k)
    if host is not None:
        rel_dt = down - host.downtrack_at(stamp_s)
        gap = np.abs(rel_dt) - (host.length_m + extent_along) / 2.0
    else:
        rel_dt = gap = np.full(len(kept), math.nan)
    lanes = tables.lane_index(k, cross, down - tables.start_m[k])
    columns = zip(kept, ids, down.tolist(), cross.tolist(), var_dt.tolist(), var_ct.tolist(), lanes.tolist(),
                  k.tolist(), extent_along.tolist(), (length * s + width * c).tolist(),
                  (ve * ux + vn * uy).tolist(), (-ve * uy + vn * ux).tolist(), rel_dt.tolist(), gap.tolist())
    placed = []
    for obj, oid, d, ct, vd, vc, lane, seg, along, across, speed, cross_speed, rd, g in columns:
        sources = int(obj.sources)
        placed.append(RoadwayObject(
            id=oid, bsm_id=str(obj.bsm_id), static_id=str(obj.static_id), object_class=int(obj.object_class),
            sources=sources, connected=bool(sources & SOURCE_V2X), downtrack_m=d, crosstrack_m=ct,
            downtrack_variance_m2=vd, crosstrack_variance_m2=vc, lane_index=lane, segment_index=seg,
            length_m=along, width_m=across, speed_mps=speed, crosstrack_speed_mps=cross_speed,
            relative_downtrack_m=rd, gap_m=g))
    return placed, errors
