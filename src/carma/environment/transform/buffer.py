"""The frame tree with time-stamped transforms (the Transform Server's library form).

Frames form a tree: every frame has at most one parent.  Each link holds either one
static transform (valid at all times) or a history of dynamic ones, kept for
``cache_time_s`` behind the newest.  A lookup between any two frames walks both up to
their common ancestor, interpolating every dynamic link at the requested time (linear in
translation, slerp in rotation).

Time semantics follow tf2: ``time_s=None`` (or 0) asks for the latest time at which
every link of the chain has data; a time outside a link's buffered range is
:class:`CouldNotExtrapolate`, never a silent guess.  Unknown or unconnected frames are
:class:`NoTransformExists`.

The usual CARMA tree (see :mod:`carma.environment.roadway`)::

    earth (ECEF) -> map (ENU at the map origin) -> odom -> base_link -> radar, gnss, ...
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Callable

from carma.environment.transform.errors import (
    COULD_NOT_EXTRAPOLATE,
    NO_ERROR,
    NO_TRANSFORM_EXISTS,
    CouldNotExtrapolate,
    InvalidTransform,
    NoTransformExists,
    TransformError,
)
from carma.environment.transform.transform import StampedTransform, Transform, check_link

__all__ = ["TransformBuffer", "LookupResult"]


def _frame(name: str) -> str:
    return name.strip("/")


@dataclass(slots=True)
class _Link:
    """One child's link to its parent: a static transform, or a history of stamped ones.
    An entry is a :class:`Transform` or a function that makes it on first use
    (:meth:`TransformBuffer.set_transform_deferred`), replaced by what it made."""

    parent: str
    static: bool
    stamps: list[float] = field(default_factory=list)
    transforms: list[Transform | Callable[[], Transform]] = field(default_factory=list)

    def _get(self, i: int) -> Transform:
        item = self.transforms[i]
        if not isinstance(item, Transform):
            item = self.transforms[i] = item()
        return item

    def at(self, time_s: float, child: str) -> Transform:
        if self.static:
            return self._get(0)
        stamps = self.stamps
        if time_s < stamps[0] or time_s > stamps[-1]:
            raise CouldNotExtrapolate(
                f"{self.parent} -> {child}: time {time_s:.6f} s is outside the buffered "
                f"range [{stamps[0]:.6f}, {stamps[-1]:.6f}] s"
            )
        i = bisect.bisect_left(stamps, time_s)
        if stamps[i] == time_s:
            return self._get(i)
        t0, t1 = stamps[i - 1], stamps[i]
        return self._get(i - 1).interpolate(self._get(i), (time_s - t0) / (t1 - t0))


@dataclass(frozen=True, slots=True)
class LookupResult:
    """Outcome of a lookup as the service reports it: an error code and a message."""

    code: int                      # NO_ERROR, NO_TRANSFORM_EXISTS or COULD_NOT_EXTRAPOLATE
    transform: Transform | None
    time_s: float                  # the time actually used (resolved when 'latest' was asked)
    message: str = ""

    @property
    def ok(self) -> bool:
        return self.code == NO_ERROR


class TransformBuffer:
    """A tree of frames with buffered, time-stamped transforms.

    ``cache_time_s`` is how far behind the newest sample a dynamic link keeps history.
    """

    def __init__(self, cache_time_s: float = 10.0) -> None:
        if not (math.isfinite(cache_time_s) and cache_time_s > 0):
            raise InvalidTransform(f"cache_time_s must be positive, got {cache_time_s}")
        self.cache_time_s = float(cache_time_s)
        self._links: dict[str, _Link] = {}

    # -- storing ---------------------------------------------------------------------
    def set_transform(self, stamped: StampedTransform, *, static: bool = False) -> None:
        """Add a transform.  A new parent for a known child re-parents it (no cycles);
        a static link replaced by a dynamic one (or back) starts a fresh history."""
        self._put(stamped.parent_frame, stamped.child_frame, stamped.stamp_s, stamped.transform, static)

    def set_transform_deferred(self, parent_frame: str, child_frame: str, stamp_s: float,
                               make: Callable[[], Transform], *, static: bool = False) -> None:
        """:meth:`set_transform` of the transform ``make()`` returns, made only when a
        lookup first reads it (most stored samples never are: a vehicle publishes its pose
        at 20 Hz and nothing may ask).  The frames and stamp are checked now, as
        :class:`StampedTransform` checks them; ``make`` must not raise (check its values
        before), and its result is kept, so every lookup sees the same object."""
        check_link(parent_frame, child_frame, stamp_s)
        self._put(parent_frame, child_frame, stamp_s, make, static)

    def _put(self, parent_frame: str, child_frame: str, stamp_s: float,
             item: Transform | Callable[[], Transform], static: bool) -> None:
        parent, child = _frame(parent_frame), _frame(child_frame)
        link = self._links.get(child)
        if link is None or link.parent != parent or link.static != static:
            self._check_no_cycle(parent, child)
            link = _Link(parent=parent, static=static)
            self._links[child] = link
        if static:
            link.stamps[:] = [stamp_s]
            link.transforms[:] = [item]
            return
        stamps = link.stamps
        if stamps and stamp_s < stamps[-1] - self.cache_time_s:
            return  # older than anything we keep
        i = bisect.bisect_left(stamps, stamp_s)
        if i < len(stamps) and stamps[i] == stamp_s:
            link.transforms[i] = item
        else:
            stamps.insert(i, stamp_s)
            link.transforms.insert(i, item)
        cutoff = stamps[-1] - self.cache_time_s
        drop = bisect.bisect_left(stamps, cutoff)
        if drop:
            del stamps[:drop]
            del link.transforms[:drop]

    def set_static(self, parent_frame: str, child_frame: str, transform: Transform) -> None:
        """Shorthand for a static link (valid at every time)."""
        self.set_transform(StampedTransform(parent_frame, child_frame, 0.0, transform), static=True)

    def _check_no_cycle(self, parent: str, child: str) -> None:
        node = parent
        while node in self._links:
            if node == child:
                raise InvalidTransform(
                    f"making {parent!r} the parent of {child!r} would create a cycle in the frame tree"
                )
            node = self._links[node].parent
        if node == child:
            raise InvalidTransform(
                f"making {parent!r} the parent of {child!r} would create a cycle in the frame tree"
            )

    def clear(self) -> None:
        self._links.clear()

    # -- inspecting ------------------------------------------------------------------
    def frames(self) -> set[str]:
        """Every frame named so far, as parent or child."""
        names = set(self._links)
        names.update(link.parent for link in self._links.values())
        return names

    def parent_of(self, frame: str) -> str | None:
        link = self._links.get(_frame(frame))
        return None if link is None else link.parent

    def _chain(self, frame: str) -> list[str]:
        """``frame`` and its ancestors up to the root."""
        chain = [frame]
        while chain[-1] in self._links:
            chain.append(self._links[chain[-1]].parent)
        return chain

    # -- looking up ------------------------------------------------------------------
    def lookup(self, target_frame: str, source_frame: str, time_s: float | None = None) -> Transform:
        """Transform mapping ``source_frame`` coordinates into ``target_frame`` at ``time_s``.

        Raises :class:`NoTransformExists` or :class:`CouldNotExtrapolate`.
        """
        transform, _ = self._lookup(target_frame, source_frame, time_s)
        return transform

    def lookup_result(self, target_frame: str, source_frame: str,
                      time_s: float | None = None) -> LookupResult:
        """Like :meth:`lookup` but reports failures as a code (the service's answer)."""
        try:
            transform, used = self._lookup(target_frame, source_frame, time_s)
        except CouldNotExtrapolate as exc:
            return LookupResult(COULD_NOT_EXTRAPOLATE, None, time_s or 0.0, str(exc))
        except NoTransformExists as exc:
            return LookupResult(NO_TRANSFORM_EXISTS, None, time_s or 0.0, str(exc))
        return LookupResult(NO_ERROR, transform, used, "")

    def can_transform(self, target_frame: str, source_frame: str, time_s: float | None = None) -> bool:
        try:
            self._lookup(target_frame, source_frame, time_s)
        except TransformError:
            return False
        return True

    def transform_points(self, target_frame: str, source_frame: str, points,
                         time_s: float | None = None):
        """Map point(s) (3,) or (N, 3) from ``source_frame`` into ``target_frame``."""
        return self.lookup(target_frame, source_frame, time_s).apply(points)

    def _lookup(self, target_frame: str, source_frame: str,
                time_s: float | None) -> tuple[Transform, float]:
        target, source = _frame(target_frame), _frame(source_frame)
        known = self.frames()
        for role, name in (("target", target), ("source", source)):
            if name not in known:
                raise NoTransformExists(f"{role} frame {name!r} does not exist")
        if time_s is not None and not math.isfinite(time_s):
            raise CouldNotExtrapolate(f"lookup time {time_s} is not finite")
        if target == source:
            return Transform.identity(), (time_s or 0.0)
        source_chain = self._chain(source)
        target_chain = self._chain(target)
        if source_chain[-1] != target_chain[-1]:
            raise NoTransformExists(
                f"frames {source!r} (tree rooted at {source_chain[-1]!r}) and {target!r} "
                f"(tree rooted at {target_chain[-1]!r}) are not connected"
            )
        in_target = set(target_chain)
        common = next(f for f in source_chain if f in in_target)
        up_source = source_chain[: source_chain.index(common)]
        up_target = target_chain[: target_chain.index(common)]
        links = [self._links[f] for f in up_source + up_target]
        if time_s is None or time_s == 0.0:
            dynamic = [link.stamps[-1] for link in links if not link.static]
            time_s = min(dynamic) if dynamic else 0.0
            # The latest common time must also be inside every link's range.
            oldest = [link.stamps[0] for link in links if not link.static]
            if oldest and max(oldest) > time_s:
                raise CouldNotExtrapolate(
                    f"{source!r} -> {target!r}: the links have no common time "
                    f"(newest of one {time_s:.6f} s is older than oldest of another {max(oldest):.6f} s)"
                )
        # common <- source: compose upward links, nearest the common ancestor first.
        common_from_source = Transform.identity()
        for f in reversed(up_source):
            common_from_source = common_from_source * self._links[f].at(time_s, f)
        common_from_target = Transform.identity()
        for f in reversed(up_target):
            common_from_target = common_from_target * self._links[f].at(time_s, f)
        return common_from_target.inverse() * common_from_source, time_s
