"""Infrastructure overrides of a route: variable speed limits, advisories, lane closures.

Each override covers a downtrack range ``[start_downtrack_m, end_downtrack_m)`` and
expires at ``expires_at_s`` (seconds of the context clock): it is in force while
``now < expires_at_s``.  A new override with the same ``override_id`` replaces the old
one (how a speed harmonization server updates its command).

How they combine with the route file's own properties:

* speed limit at a downtrack = min(the segment's limit, every variable speed limit and
  every advisory speed covering it): overrides only ever lower the limit;
* closed lanes = the segment's closed lanes from the file plus every lane closure
  covering it;
* advisories are also reported as such (text and speed) for guidance and the UI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Iterable, Iterator

from carma.environment.route.errors import OverrideError

__all__ = ["OverrideType", "RouteOverride", "OverrideSet"]


class OverrideType(IntEnum):
    """Kinds of override (values match the constants of carma_msgs/RouteOverride)."""

    VARIABLE_SPEED_LIMIT = 1
    ADVISORY = 2
    LANE_CLOSURE = 3


@dataclass(frozen=True, slots=True)
class RouteOverride:
    """One override from the infrastructure, in route space."""

    override_id: str
    kind: OverrideType
    start_downtrack_m: float
    end_downtrack_m: float
    expires_at_s: float
    speed_limit_mps: float | None = None     # VSL: required; ADVISORY: optional advisory speed
    closed_lanes: frozenset[int] = field(default_factory=frozenset)  # LANE_CLOSURE: required
    message: str = ""
    source: str = ""
    route_name: str = ""                     # empty: whichever route is active

    def __post_init__(self) -> None:
        where = f"override {self.override_id!r}"
        if not isinstance(self.override_id, str) or not self.override_id:
            raise OverrideError("override id must be a non-empty string")
        try:
            kind = OverrideType(self.kind)
        except ValueError:
            raise OverrideError(f"{where}: unknown type {self.kind!r}") from None
        object.__setattr__(self, "kind", kind)
        for name in ("start_downtrack_m", "end_downtrack_m"):
            if not math.isfinite(getattr(self, name)):
                raise OverrideError(f"{where}: {name} is not finite")
        if not self.end_downtrack_m > self.start_downtrack_m:
            raise OverrideError(
                f"{where}: end_downtrack_m {self.end_downtrack_m} must be greater than "
                f"start_downtrack_m {self.start_downtrack_m}"
            )
        if math.isnan(self.expires_at_s):
            raise OverrideError(f"{where}: expires_at_s is NaN")
        speed = self.speed_limit_mps
        if speed is not None and not (math.isfinite(speed) and speed > 0):
            raise OverrideError(f"{where}: speed_limit_mps must be positive, got {speed}")
        if kind is OverrideType.VARIABLE_SPEED_LIMIT and speed is None:
            raise OverrideError(f"{where}: a variable speed limit needs speed_limit_mps")
        lanes = frozenset(int(lane) for lane in self.closed_lanes)
        if any(lane < 0 for lane in lanes):
            raise OverrideError(f"{where}: closed lane indices must be >= 0, got {sorted(lanes)}")
        if kind is OverrideType.LANE_CLOSURE and not lanes:
            raise OverrideError(f"{where}: a lane closure needs at least one closed lane")
        object.__setattr__(self, "closed_lanes", lanes)

    def covers(self, downtrack_m: float) -> bool:
        return self.start_downtrack_m <= downtrack_m < self.end_downtrack_m

    def in_force(self, now: float | None) -> bool:
        """True while not expired; with ``now`` None every held override counts."""
        return now is None or now < self.expires_at_s


class OverrideSet:
    """The overrides a route currently holds, keyed by id (insertion order; a replacement
    keeps its predecessor's place).

    ``frozen=True`` makes a read-only set (what a shared route and an
    :class:`~carma.environment.route.active.ActiveRoute` hold): adding, removing or
    clearing raises :class:`OverrideError`, expiring drops nothing.
    """

    __slots__ = ("_by_id", "_frozen")

    def __init__(self, overrides: Iterable[RouteOverride] = (), *, frozen: bool = False) -> None:
        self._by_id: dict[str, RouteOverride] = {}
        self._frozen = False
        for override in overrides:
            self.add(override)
        self._frozen = frozen

    @property
    def frozen(self) -> bool:
        return self._frozen

    def _check_writable(self, what: str) -> None:
        if self._frozen:
            raise OverrideError(f"cannot {what}: this override set is read-only (a shared route or an "
                                "active-route snapshot); the route node's OverrideBook holds overrides")

    def __len__(self) -> int:
        return len(self._by_id)

    def __iter__(self) -> Iterator[RouteOverride]:
        return iter(list(self._by_id.values()))

    def add(self, override: RouteOverride) -> None:
        """Add, or replace the override with the same id."""
        self._check_writable(f"add override {override.override_id!r}")
        self._by_id[override.override_id] = override

    def remove(self, override_id: str) -> bool:
        self._check_writable(f"remove override {override_id!r}")
        return self._by_id.pop(override_id, None) is not None

    def clear(self) -> None:
        self._check_writable("clear overrides")
        self._by_id.clear()

    def expire(self, now: float) -> list[RouteOverride]:
        """Drop every override expired at ``now``; return those dropped."""
        gone = [o for o in self._by_id.values() if not o.in_force(now)]
        if gone:
            self._check_writable("expire overrides")
        for o in gone:
            del self._by_id[o.override_id]
        return gone

    def covering(self, downtrack_m: float, now: float | None = None,
                 kinds: Iterable[OverrideType] | None = None) -> list[RouteOverride]:
        wanted = None if kinds is None else set(kinds)
        return [o for o in self._by_id.values()
                if o.covers(downtrack_m) and o.in_force(now)
                and (wanted is None or o.kind in wanted)]

    def speed_cap_mps(self, downtrack_m: float, now: float | None = None) -> float:
        """Lowest speed imposed at ``downtrack_m`` (inf when none)."""
        caps = [o.speed_limit_mps for o in self.covering(downtrack_m, now)
                if o.speed_limit_mps is not None
                and o.kind in (OverrideType.VARIABLE_SPEED_LIMIT, OverrideType.ADVISORY)]
        return min(caps, default=math.inf)

    def closed_lanes(self, downtrack_m: float, now: float | None = None) -> frozenset[int]:
        lanes: set[int] = set()
        for o in self.covering(downtrack_m, now, (OverrideType.LANE_CLOSURE,)):
            lanes |= o.closed_lanes
        return frozenset(lanes)
