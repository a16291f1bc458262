"""Hand-made situations for the built-in plug-in tests: a route, a router, a detector."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from carma.guidance.plugins import PluginServices, RoadwayObject, VehicleLimits, ManeuverPlanner, VehicleState


@dataclass
class FakeRoute:
    """Speed limits as ``(start_m, limit_mps)`` steps; lanes; optional required lanes."""

    limits: Sequence[tuple[float, float]] = ((0.0, 25.0),)
    length: float = 5000.0
    lanes: int = 3
    required: Sequence[tuple[float, float, int]] = ()  # (start_m, end_m, lane)

    @property
    def length_m(self) -> float:
        return self.length

    def speed_limit_at(self, downtrack_m: float, now: float) -> float:
        value = self.limits[0][1]
        for start, limit in self.limits:
            if downtrack_m >= start:
                value = limit
        return value

    def lane_count_at(self, downtrack_m: float) -> int:
        return self.lanes

    def required_lane_at(self, downtrack_m: float) -> int | None:
        for start, end, lane in self.required:
            if start <= downtrack_m < end:
                return lane
        return None


@dataclass
class Clock:
    t: float = 0.0

    def __call__(self) -> float:
        return self.t


@dataclass
class Alerts:
    raised: list[tuple[Any, str]] = field(default_factory=list)

    def __call__(self, level: Any, text: str) -> None:
        self.raised.append((level, text))


def services(name: str = "plugin", route: Any = None, state: VehicleState | None = None,
             objects: Sequence[RoadwayObject] = (), clock: Clock | None = None, alerts: Alerts | None = None,
             limits: VehicleLimits | None = None, **kwargs: Any) -> PluginServices:
    st = state or VehicleState(valid=True)
    return PluginServices(
        name=name,
        clock=clock or Clock(),
        route_provider=lambda: route,
        vehicle_state_provider=lambda: st,
        roadway_provider=lambda: objects,
        maneuver_planner=ManeuverPlanner(limits or VehicleLimits()),
        alert=alerts or Alerts(),
        **kwargs,
    )
