"""Hand-made situations for the built-in plug-in tests: a route, a router, a detector."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from carma.guidance.plugins import (
    ManeuverPlanner,
    PiecewiseRoute,
    PluginServices,
    RoadwayObject,
    VehicleLimits,
    VehicleState,
)


def FakeRoute(limits: Sequence[tuple[float, float]] = ((0.0, 25.0),), length: float = 5000.0, lanes: int = 3,
              required: Sequence[tuple[float, float, int]] = ()) -> PiecewiseRoute:
    """Speed limits as ``(start_m, limit_mps)`` steps; ``lanes`` lanes, 3.7 m wide, the route
    line on lane 0's centre; required lanes as ``(start_m, end_m, lane)`` stretches."""
    steps: list[tuple[float, int, int | None]] = [(0.0, lanes, None)]
    for start, end, lane in sorted(required):
        if steps[-1][0] == start:
            steps.pop()
        steps += [(start, lanes, lane), (end, lanes, None)]
    return PiecewiseRoute(length, limits, steps, lane_width_m=3.7, reference_lane=0)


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


def deliver(router: Any, msg: Any, now: float) -> None:
    """Hand one received mobility message to ``router`` by its type (as the guidance node does)."""
    from carma.msgs import carma_msgs

    if isinstance(msg, carma_msgs.MobilityRequest):
        router.handle_request(msg, now)
    elif isinstance(msg, carma_msgs.MobilityResponse):
        router.handle_response(msg, now)
    elif isinstance(msg, carma_msgs.MobilityOperation):
        router.handle_operation(msg, now)
    elif isinstance(msg, carma_msgs.MobilityPath):
        router.handle_path(msg, now)
