"""Projection of points onto a polyline of straight segments (the route's geometry).

A :class:`Polyline` is a sequence of 2-D points (east, north metres in some local frame)
joined by straight segments.  Projecting a point gives the *distance along* the polyline
(the sum of the earlier segments' lengths plus the perpendicular projection onto the
chosen segment) and the *signed offset* from that segment, positive to the left of the
direction of travel.  This is CARMA's downtrack / crosstrack definition: lateral wander
does not change the distance along.

Which segment a point belongs to is the segment nearest to it (distance to the segment,
not to its infinite line).  At a joint this gives:

* on the inside of a bend the point is over both segments; the nearer one is chosen,
  so the distance along jumps by ``2 * |offset| * tan(turn / 2)`` where the bisector is
  crossed (0.12 m for a 3.7 m offset and a 3.8 degree turn);
* on the outside of a bend the point is beyond the end of one segment and before the
  start of the next; the joint itself is nearest, so the distance along stays at the
  joint's value and the offset is the distance to the joint (continuous in both).

Before the first point and after the last, the end segments are extended, so the
distance along is negative before the start and greater than the length past the end.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from carma.environment.geometry.errors import GeometryError

__all__ = ["Polyline", "PolylineProjection", "project_onto_polyline", "MIN_SEGMENT_LENGTH_M"]

MIN_SEGMENT_LENGTH_M = 0.01
"""Segments shorter than this are rejected: their direction is undefined."""

_SCALAR_SEARCH_MAX = 24
"""Searches over at most this many segments run on Python floats, longer ones on arrays."""


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True)
class PolylineProjection:
    """Where a point lies relative to a polyline."""

    distance_along_m: float   # from the first point, along the segments
    offset_m: float           # signed perpendicular offset, positive left of travel
    segment_index: int        # segment i joins points i and i+1
    segment_fraction: float   # position along the chosen segment, 0 at its start, 1 at its end (unclamped)


class Polyline:
    """An immutable 2-D polyline with precomputed segment lengths and directions.

    ``points`` is an (N, 2) array-like of east, north metres, N >= 2, with no segment
    shorter than :data:`MIN_SEGMENT_LENGTH_M`.
    """

    __slots__ = ("_points", "_starts", "_deltas", "_lengths", "_cumulative", "_units", "_length_sq",
                 "_rows", "_columns", "_cumulative_list")

    def __init__(self, points) -> None:
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise GeometryError(f"polyline points must have shape (N, 2), got {pts.shape}")
        if pts.shape[0] < 2:
            raise GeometryError(f"polyline needs at least 2 points, got {pts.shape[0]}")
        if not np.all(np.isfinite(pts)):
            bad = int(np.argwhere(~np.isfinite(pts))[0][0])
            raise GeometryError(f"polyline point {bad} is not finite: {pts[bad].tolist()}")
        deltas = np.diff(pts, axis=0)
        lengths = np.hypot(deltas[:, 0], deltas[:, 1])
        short = np.flatnonzero(lengths < MIN_SEGMENT_LENGTH_M)
        if short.size:
            i = int(short[0])
            raise GeometryError(
                f"polyline segment {i} (points {i} and {i + 1}) is {lengths[i]:.4f} m long; "
                f"minimum is {MIN_SEGMENT_LENGTH_M} m"
            )
        pts.setflags(write=False)
        self._points = pts
        self._starts = pts[:-1]
        self._deltas = deltas
        self._lengths = lengths
        self._length_sq = lengths * lengths
        self._units = deltas / lengths[:, None]
        self._cumulative = np.concatenate(([0.0], np.cumsum(lengths)))
        for arr in (self._deltas, self._lengths, self._units, self._cumulative, self._length_sq):
            arr.setflags(write=False)
        self._cumulative_list: list[float] = self._cumulative.tolist()
        # Contiguous per-segment columns (start east, start north, delta east, delta north,
        # squared length) for the array search.
        self._columns: tuple[np.ndarray, ...] = tuple(
            _frozen(np.ascontiguousarray(col)) for col in (self._starts[:, 0], self._starts[:, 1],
                                                  deltas[:, 0], deltas[:, 1], self._length_sq))
        # The same per-segment numbers as Python floats, for searches over a few segments
        # (a hinted projection), where array operations cost more than they save.
        self._rows: list[tuple[float, float, float, float, float]] = list(zip(
            self._starts[:, 0].tolist(), self._starts[:, 1].tolist(), deltas[:, 0].tolist(),
            deltas[:, 1].tolist(), self._length_sq.tolist()))

    # -- properties ------------------------------------------------------------------
    @property
    def points(self) -> np.ndarray:
        """(N, 2) read-only array of the points."""
        return self._points

    @property
    def segment_count(self) -> int:
        return int(self._lengths.size)

    @property
    def segment_lengths_m(self) -> np.ndarray:
        return self._lengths

    @property
    def cumulative_m(self) -> np.ndarray:
        """Distance along the polyline of each point (N values, first is 0)."""
        return self._cumulative

    @property
    def length_m(self) -> float:
        return float(self._cumulative[-1])

    # -- queries ---------------------------------------------------------------------
    def project(self, east_m: float, north_m: float, *, hint_segment: int | None = None,
                window: int = 8) -> PolylineProjection:
        """Project a point onto the nearest segment.

        With ``hint_segment`` (e.g. the segment of the previous fix) only segments within
        ``window`` of it are searched: faster, and it keeps a route that passes near
        itself (a loop, an overpass) on the right branch.
        """
        if not (math.isfinite(east_m) and math.isfinite(north_m)):
            raise GeometryError(f"cannot project a non-finite point ({east_m}, {north_m})")
        n = self._lengths.size
        if hint_segment is None:
            lo, hi = 0, n
        else:
            if not 0 <= hint_segment < n:
                raise GeometryError(f"hint_segment {hint_segment} is outside 0..{n - 1}")
            lo, hi = max(0, hint_segment - window), min(n, hint_segment + window + 1)
        if hi - lo <= _SCALAR_SEARCH_MAX:
            k, frac, rel_e_k, rel_n_k, dist_sq_k = self._nearest_scalar(east_m, north_m, lo, hi)
        else:
            k, frac, rel_e_k, rel_n_k, dist_sq_k = self._nearest_array(east_m, north_m, lo, hi)
        i = lo + k
        if hint_segment is not None and ((i == lo and lo > 0) or (i == hi - 1 and hi < n)):
            # The nearest segment is at the edge of the window: the point may have moved
            # further than the window; search everything.
            return self.project(east_m, north_m)
        # Clamp to the chosen segment, except that the first segment extends backwards
        # and the last one forwards (positions before the start and past the end).
        lower = -math.inf if i == 0 else 0.0
        upper = math.inf if i == n - 1 else 1.0
        frac_used = min(max(frac, lower), upper)
        along = float(self._cumulative[i] + frac_used * self._lengths[i])
        ux, uy = self._units[i].tolist()
        if frac_used == frac:
            offset = ux * rel_n_k - uy * rel_e_k
        else:
            # Beyond a joint on the outside of a bend: offset is the distance to the joint,
            # signed by the side of the segment.
            side = ux * rel_n_k - uy * rel_e_k
            offset = math.copysign(math.sqrt(dist_sq_k), side)
        return PolylineProjection(along, offset, i, frac)

    def project_many(self, east_m, north_m, *, hint_segment: int | None = None, window: int = 8
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`project` for many points in one vectorised pass.

        ``east_m``, ``north_m``: arrays of one shape (flattened).  Returns the arrays
        ``(distance_along_m, offset_m, segment_index, segment_fraction)``, each element
        bit-identical to ``project(east_m[i], north_m[i], hint_segment=..., window=...)``
        (the same expressions in the same order, the first of equally near segments, the
        same fall-back to the full search when a hinted point is nearest to the edge of its
        window).  This is what a whole mobility path or object list costs one numpy pass
        for instead of one Python call per point.
        """
        east = np.asarray(east_m, dtype=float).reshape(-1)
        north = np.asarray(north_m, dtype=float).reshape(-1)
        if east.shape != north.shape:
            raise GeometryError(f"project_many: east_m and north_m differ in size ({east.size}, {north.size})")
        finite = np.isfinite(east) & np.isfinite(north)
        if not finite.all():
            bad = int(np.flatnonzero(~finite)[0])
            raise GeometryError(f"cannot project a non-finite point ({east[bad]}, {north[bad]}) (index {bad})")
        n = self._lengths.size
        if hint_segment is None:
            k, t, rel_e, rel_n, dist_sq = self._nearest_many(east, north, 0, n)
        else:
            if not 0 <= hint_segment < n:
                raise GeometryError(f"hint_segment {hint_segment} is outside 0..{n - 1}")
            lo, hi = max(0, hint_segment - window), min(n, hint_segment + window + 1)
            k, t, rel_e, rel_n, dist_sq = self._nearest_many(east, north, lo, hi)
            k += lo
            edge = ((k == lo) & (lo > 0)) | ((k == hi - 1) & (hi < n))
            if edge.any():  # as project(): nearest at the window's edge, search everything
                full = self._nearest_many(east[edge], north[edge], 0, n)
                for dst, src in zip((k, t, rel_e, rel_n, dist_sq), full):
                    dst[edge] = src
        # Clamp as project() does: min(max(t, lower), upper), the first segment extended
        # backwards and the last one forwards.
        lower = np.where(k == 0, -math.inf, 0.0)
        upper = np.where(k == n - 1, math.inf, 1.0)
        used = np.where(lower > t, lower, t)
        used = np.where(upper < used, upper, used)
        along = self._cumulative[k] + used * self._lengths[k]
        units = self._units[k]
        side = units[:, 0] * rel_n - units[:, 1] * rel_e
        offset = np.where(used == t, side, np.copysign(np.sqrt(dist_sq), side))
        return along, offset, k, t

    #: At most this many point x segment pairs per block of :meth:`_nearest_many`.
    _BLOCK_PAIRS = 1 << 16

    def _nearest_many(self, east: np.ndarray, north: np.ndarray, lo: int, hi: int
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`_nearest_array` for every point (rows) against segments ``lo:hi`` (columns).

        Returns ``(k, t, rel_e, rel_n, dist_sq)`` arrays, ``k`` relative to ``lo``; the same
        expressions as the one-point searches, so the same bits.
        """
        se, sn, de, dn, lsq = (col[lo:hi] for col in self._columns)
        count = east.size
        k = np.empty(count, dtype=np.intp)
        out = [np.empty(count) for _ in range(4)]
        rows = max(1, self._BLOCK_PAIRS // max(1, hi - lo))
        for start in range(0, count, rows):
            stop = min(count, start + rows)
            rel_e = east[start:stop, None] - se
            rel_n = north[start:stop, None] - sn
            t = (rel_e * de + rel_n * dn) / lsq
            tc = np.minimum(np.maximum(t, 0.0), 1.0)
            oe = rel_e - tc * de
            on = rel_n - tc * dn
            dist_sq = oe * oe + on * on
            best = dist_sq.argmin(axis=1)  # the first of equals, as argmin on one row
            k[start:stop] = best
            picked = np.arange(stop - start), best
            for dst, src in zip(out, (t, rel_e, rel_n, dist_sq)):
                dst[start:stop] = src[picked]
        return (k, *out)

    # Both searches return ``(k, t, rel_e, rel_n, dist_sq)`` of the nearest segment ``lo + k``
    # (the first of equals): ``t`` its unclamped fraction, ``rel_*`` the point relative to
    # its start.  They evaluate the same expressions in the same order, so they agree to
    # the last bit and either may serve any window.
    def _nearest_scalar(self, east_m: float, north_m: float, lo: int, hi: int
                        ) -> tuple[int, float, float, float, float]:
        best = (0, 0.0, 0.0, 0.0, math.inf)
        best_d = math.inf
        for k, (sx, sy, dx, dy, lsq) in enumerate(self._rows[lo:hi]):
            rel_e = east_m - sx
            rel_n = north_m - sy
            t = (rel_e * dx + rel_n * dy) / lsq
            tc = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            de = rel_e - tc * dx
            dn = rel_n - tc * dy
            d = de * de + dn * dn
            if d < best_d:
                best_d = d
                best = (k, t, rel_e, rel_n, d)
        return best

    def _nearest_array(self, east_m: float, north_m: float, lo: int, hi: int
                       ) -> tuple[int, float, float, float, float]:
        se, sn, de, dn, lsq = self._columns
        if lo > 0 or hi < lsq.size:
            se, sn, de, dn, lsq = se[lo:hi], sn[lo:hi], de[lo:hi], dn[lo:hi], lsq[lo:hi]
        rel_e = east_m - se
        rel_n = north_m - sn
        t = (rel_e * de + rel_n * dn) / lsq
        tc = np.minimum(np.maximum(t, 0.0), 1.0)     # np.clip, without its wrapper
        oe = rel_e - tc * de
        on = rel_n - tc * dn
        dist_sq = oe * oe + on * on
        # Ties (the outside of a bend, where the joint is nearest to both segments) go to
        # the earlier segment: that joint is its end, so the distance along is the same.
        k = int(dist_sq.argmin())
        return k, float(t[k]), float(rel_e[k]), float(rel_n[k]), float(dist_sq[k])

    def segment_at(self, distance_along_m: float) -> int:
        """Index of the segment containing ``distance_along_m`` (clamped to the ends).

        A joint belongs to the segment that starts there.
        """
        # bisect on a list of the same floats: np.searchsorted(side="right"), without a numpy call
        i = bisect.bisect_right(self._cumulative_list, distance_along_m) - 1
        return min(max(i, 0), self._lengths.size - 1)

    def point_at(self, distance_along_m: float, offset_m: float = 0.0) -> tuple[float, float]:
        """East, north of the point at ``distance_along_m`` and ``offset_m`` (left positive).

        Beyond the ends the end segments are extended.
        """
        i = self.segment_at(distance_along_m)
        s = distance_along_m - self._cumulative[i]
        ux, uy = self._units[i]
        sx, sy = self._starts[i]
        return (float(sx + s * ux - offset_m * uy), float(sy + s * uy + offset_m * ux))

    def points_at(self, distance_along_m, offset_m) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`point_at` for arrays of distances and offsets (broadcast together): the
        east and north arrays, element by element the same bits as :meth:`point_at`."""
        d, off = np.broadcast_arrays(np.asarray(distance_along_m, dtype=float), np.asarray(offset_m, dtype=float))
        i = np.searchsorted(self._cumulative, d, side="right") - 1
        i = np.minimum(np.maximum(i, 0), self._lengths.size - 1)
        s = d - self._cumulative[i]
        ux, uy = self._units[i, 0], self._units[i, 1]
        return (self._starts[i, 0] + s * ux - off * uy, self._starts[i, 1] + s * uy + off * ux)

    def yaw_at(self, distance_along_m: float) -> float:
        """ENU yaw (rad, counter-clockwise from east) of the segment at ``distance_along_m``."""
        ux, uy = self._units[self.segment_at(distance_along_m)]
        return math.atan2(uy, ux)

    def segment_yaw(self, index: int) -> float:
        ux, uy = self._units[index]
        return math.atan2(uy, ux)

    def segment_unit(self, index: int) -> tuple[float, float]:
        """Unit direction (east, north) of segment ``index``."""
        ux, uy = self._units[index]
        return float(ux), float(uy)


def project_onto_polyline(points, p) -> tuple[float, float, int]:
    """Project point ``p`` (east, north) onto the polyline through ``points``.

    Returns ``(distance_along_m, signed_offset_m, segment_index)``; offset is positive to
    the left of the direction of travel.  For repeated queries build a :class:`Polyline`.
    """
    pe, pn = p
    proj = Polyline(points).project(float(pe), float(pn))
    return proj.distance_along_m, proj.offset_m, proj.segment_index
