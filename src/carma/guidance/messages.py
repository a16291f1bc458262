"""Guidance's messages: what the node reads from its topics and builds for them.

Conversions only, no state: RoadwayObstacleList -> :class:`RoadwayObject`\\ s, HostState
+ RouteState + SystemCapability -> :class:`VehicleState`, a planned trajectory ->
``carma_msgs/TrajectoryPlan``, a guard decision -> ``carma_msgs/SafetyIntervention``, and
the guidance state codes of ``carma_msgs/GuidanceState``.
"""

from __future__ import annotations

import math
from typing import Any

from carma import msgs
from carma.guidance.arbitrator import PlanResult
from carma.guidance.cycle import PublishedPlan
from carma.guidance.maneuvers import ComplexManeuver, Dimension
from carma.guidance.plugins.services import RoadwayObject, VehicleState
from carma.guidance.safety import GuardDecision
from carma.guidance.state_machine import GuidanceState
from carma.guidance.trajectory import Trajectory
from carma.msgs import carma_msgs

__all__ = [
    "MOBILITY_KINDS",
    "STATE_CODES",
    "trajectory_plan_msg",
    "plan_msg",
    "intervention_msg",
    "roadway_objects",
    "vehicle_state",
]

#: Mobility message kinds and types, as the Message node names its topics
#: (``/<veh>/environment/mobility_<kind>_inbound`` and ``..._outbound``).
MOBILITY_KINDS: tuple[tuple[str, Any], ...] = (
    ("request", carma_msgs.MobilityRequest),
    ("response", carma_msgs.MobilityResponse),
    ("path", carma_msgs.MobilityPath),
    ("operation", carma_msgs.MobilityOperation),
)

#: ``carma_msgs/GuidanceState.state`` codes.
STATE_CODES: dict[GuidanceState, int] = {
    GuidanceState.STARTUP: 0,
    GuidanceState.DRIVERS_READY: 1,
    GuidanceState.ACTIVE: 2,
    GuidanceState.ENGAGED: 3,
    GuidanceState.INACTIVE: 4,
    GuidanceState.SHUTDOWN: 5,
}


def trajectory_plan_msg(trajectory: Trajectory, result: PlanResult, now: float, route_name: str,
                        entry_speed_mps: float, reason: str, planning_time_s: float, queued: bool) -> Any:
    """A ``carma_msgs/TrajectoryPlan`` describing ``trajectory``."""
    nan = math.nan
    items = []
    for m in trajectory.maneuvers():
        if isinstance(m, ComplexManeuver):
            items.append(carma_msgs.ManeuverPlan(
                dimension=carma_msgs.ManeuverPlan.COMPLEX, kind=m.kind, planner=m.planner,
                start_dist_m=m.start_dist_m, end_dist_m=m.end_dist_m, start_speed_mps=m.start_speed_mps,
                end_speed_mps=nan, start_lane=m.lane_index, end_lane=m.lane_index))
        elif m.dimension is Dimension.LONGITUDINAL:
            items.append(carma_msgs.ManeuverPlan(
                dimension=carma_msgs.ManeuverPlan.LONGITUDINAL, kind=m.kind, planner=m.planner,
                start_dist_m=m.start_dist_m, end_dist_m=m.end_dist_m,
                start_speed_mps=m.start_speed_mps, end_speed_mps=m.end_speed_mps,  # type: ignore[attr-defined]
                start_lane=-1, end_lane=-1))
        else:
            items.append(carma_msgs.ManeuverPlan(
                dimension=carma_msgs.ManeuverPlan.LATERAL, kind=m.kind, planner=m.planner,
                start_dist_m=m.start_dist_m, end_dist_m=m.end_dist_m, start_speed_mps=nan, end_speed_mps=nan,
                start_lane=m.start_lane, end_lane=m.end_lane))  # type: ignore[attr-defined]
    return carma_msgs.TrajectoryPlan(
        header=msgs.header(now), route_name=route_name, start_dist_m=trajectory.start_dist_m,
        end_dist_m=trajectory.end_dist_m, entry_speed_mps=entry_speed_mps, reason=reason,
        attempts=result.attempts, planning_time_s=planning_time_s, queued=queued,
        planners=list(result.planners), maneuvers=items)


def intervention_msg(decision: GuardDecision, now: float, host_speed_mps: float) -> Any:
    """A ``carma_msgs/SafetyIntervention`` for the guard's ``decision`` (NaN where unknown)."""
    nan = math.nan
    has_object = decision.object_id >= 0
    return carma_msgs.SafetyIntervention(
        header=msgs.header(now), level=int(decision.level), reason=decision.reason or "released",
        object_id=decision.object_id, gap_m=decision.gap_m if has_object else nan,
        safe_gap_m=decision.safe_gap_m if has_object else nan,
        host_speed_mps=host_speed_mps, object_speed_mps=decision.object_speed_mps,
        commanded_speed_mps=decision.command.speed_mps if decision.command is not None else nan,
        decel_mps2=decision.decel_mps2)


def roadway_objects(msg: Any) -> tuple[RoadwayObject, ...]:
    """The objects of a ``carma_msgs/RoadwayObstacleList``, in route space."""
    return tuple(
        RoadwayObject(id=int(o.id), downtrack_m=float(o.downtrack_m), crosstrack_m=float(o.crosstrack_m),
                      speed_mps=float(o.speed_mps), lane_index=int(o.lane_index), length_m=float(o.length_m),
                      width_m=float(o.width_m), static_id=o.static_id, bsm_id=o.bsm_id, gap_m=float(o.gap_m),
                      crosstrack_speed_mps=float(o.crosstrack_speed_mps))
        for o in msg.obstacles)


def vehicle_state(now: float, route_state: Any, speed_mps: float, accel_mps2: float, speed_valid: bool,
                  capabilities: Any) -> VehicleState:
    """The host in route space from the last RouteState (None: not located), the last valid
    host speed and acceleration, and the last SystemCapability (None: assume working)."""
    forward_ok = True if capabilities is None else bool(capabilities.forward_sensing)
    lateral_ok = True if capabilities is None else bool(capabilities.lat_control)
    rs = route_state
    if rs is None:
        return VehicleState(now_s=now, speed_mps=speed_mps, accel_mps2=accel_mps2, valid=False,
                            forward_sensing_ok=forward_ok, lateral_control_ok=lateral_ok)
    return VehicleState(
        now_s=now, downtrack_m=float(rs.downtrack_m), crosstrack_m=float(rs.crosstrack_m),
        speed_mps=speed_mps, accel_mps2=accel_mps2, lane_index=int(rs.lane_index),
        segment_index=int(rs.segment_index), valid=bool(rs.position_valid) and speed_valid,
        forward_sensing_ok=forward_ok, lateral_control_ok=lateral_ok)


def plan_msg(plan: PublishedPlan, now: float, route_name: str) -> Any:
    """The ``carma_msgs/TrajectoryPlan`` of a plan the planning cycle made at ``now``."""
    return trajectory_plan_msg(plan.trajectory, plan.result, now, route_name, plan.entry_speed_mps, plan.reason,
                               plan.planning_time_s, plan.queued)
