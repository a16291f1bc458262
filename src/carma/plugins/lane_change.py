"""Lane Change: the tactical plug-in that plans a change into an adjacent lane.

Asked (usually by Route Following) to plan within ``[start, end]`` of a trajectory, it

1. picks the lane one step toward the target (the caller's ``target_lane``, else the
   route's required lane at ``end``);
2. checks the target lane in the fused objects (route space): a vehicle that comes
   within ``min_gap_m + time_gap_s * speed`` of the host during the change makes a
   conflict possible;
3. with no possible conflict, adds the LaneChange maneuver at once;
4. otherwise broadcasts a MobilityRequest (strategy ``"Carma/LaneChange"``, plan type
   changeLaneLeft/Right, with the host's intended path) through the mobility router
   and waits ``negotiation_wait_s``.  If no NACK arrives (silence on a broadcast means
   yes: the neighbours will make room), the next planning adds the change.  A NACK
   delays the next attempt by ``retry_delay_s``; after ``max_attempts`` NACKs it gives
   up and alerts the operator.

It also answers other hosts' lane-change requests: one whose path conflicts with this
host's plan is NACKed (reason planConflict); a conflict-free one is left unanswered
when broadcast (silence means yes) and ACKed when addressed to this host.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

from carma.guidance.plugins import (
    AlertLevel,
    Dimension,
    InstructionAction,
    InstructionType,
    LaneChange,
    PluginError,
    PluginServices,
    RoadwayObject,
    TacticalPlugin,
    Trajectory,
)
from carma.msgs import carma_msgs

__all__ = [
    "LANE_CHANGE_STRATEGY",
    "PLAN_TYPE_CHANGE_LANE_LEFT",
    "PLAN_TYPE_CHANGE_LANE_RIGHT",
    "NegotiationState",
    "target_lane_conflicts",
    "LaneChangePlugin",
]

#: Lower bound of a parameter that must be > 0 (``carma.core.params`` bounds are inclusive).
_POSITIVE = 1e-9
#: Mobility strategy string of lane-change negotiations.
LANE_CHANGE_STRATEGY = "Carma/LaneChange"
#: MobilityRequest plan types (CARMA's J2735-style extension).
PLAN_TYPE_CHANGE_LANE_LEFT = carma_msgs.MobilityRequest.PLAN_CHANGE_LANE_LEFT
PLAN_TYPE_CHANGE_LANE_RIGHT = carma_msgs.MobilityRequest.PLAN_CHANGE_LANE_RIGHT


class NegotiationState(enum.Enum):
    """Where the plug-in is with the current lane change."""

    IDLE = "idle"              # nothing asked yet
    WAITING = "waiting"        # request out, waiting for NACKs
    CLEARED = "cleared"        # no NACK: go ahead
    REJECTED = "rejected"      # NACKed: retry after a delay
    GAVE_UP = "gave_up"        # NACKed too often


@dataclass(frozen=True, slots=True)
class _Window:
    """The host's motion during a planned change (relative to now)."""

    start_time_s: float
    end_time_s: float


def target_lane_conflicts(objects: list[RoadwayObject] | tuple[RoadwayObject, ...], target_lane: int,
                          host_downtrack_m: float, host_speed_mps: float, start_time_s: float,
                          end_time_s: float, min_gap_m: float, time_gap_s: float,
                          host_length_m: float = 4.5, step_s: float = 0.1) -> list[RoadwayObject]:
    """Objects in ``target_lane`` that come too close to the host while it changes lanes.

    Host and objects are extrapolated at constant speed over ``[start_time_s,
    end_time_s]`` (seconds from now).  Too close: the bumper-to-bumper gap falls below
    ``min_gap_m + time_gap_s * speed`` of whichever vehicle is behind.
    """
    hits: list[RoadwayObject] = []
    n = max(int(math.ceil((end_time_s - start_time_s) / step_s)), 0) + 1
    for obj in objects:
        if obj.lane_index != target_lane:
            continue
        for k in range(n):
            t = start_time_s + k * step_s
            host = host_downtrack_m + host_speed_mps * t
            other = obj.downtrack_m + obj.speed_mps * t
            half = 0.5 * (host_length_m + obj.length_m)
            if other >= host:
                gap, follower_speed = other - host - half, host_speed_mps
            else:
                gap, follower_speed = host - other - half, obj.speed_mps
            if gap < min_gap_m + time_gap_s * max(follower_speed, 0.0):
                hits.append(obj)
                break
    return hits


class LaneChangePlugin(TacticalPlugin):
    """Plans lane changes, negotiating through mobility requests when a conflict is possible.

    Parameters: ``negotiation_wait_s`` (1.5), ``retry_delay_s`` (3.0), ``max_attempts``
    (3), ``min_gap_m`` (5.0), ``time_gap_s`` (1.0), ``lane_width_m`` (3.7: used for the
    requested path only where the route cannot give the target lane's centre),
    ``cleared_valid_s`` (5.0: how long a cleared negotiation stays usable),
    ``respond_to_requests`` (True: answer other hosts' lane-change requests).
    """

    name = "LaneChange"
    version = "1.0.0"
    description = "Tactical lane change into an adjacent lane, negotiated over mobility messages."

    @dataclass(frozen=True)
    class Params:
        """LaneChange's parameters (``guidance.plugin_params.LaneChange``)."""

        #: How long to wait for answers to a lane-change request [s] (> 0).
        negotiation_wait_s: float = field(default=1.5, metadata={"min": _POSITIVE, "unit": "s"})
        #: How long to wait after a refused negotiation before asking again [s].
        retry_delay_s: float = field(default=3.0, metadata={"min": 0.0, "unit": "s"})
        #: Negotiations per lane change before giving up.
        max_attempts: int = field(default=3, metadata={"min": 1})
        #: Gap always kept to a vehicle in the target lane [m].
        min_gap_m: float = field(default=5.0, metadata={"min": 0.0, "unit": "m"})
        #: Time gap kept to a vehicle in the target lane, on top of ``min_gap_m`` [s].
        time_gap_s: float = field(default=1.0, metadata={"min": 0.0, "unit": "s"})
        #: Lane width for the requested path where the route cannot give the target lane's centre [m] (> 0).
        lane_width_m: float = field(default=3.7, metadata={"min": _POSITIVE, "unit": "m"})
        #: How long a cleared negotiation stays usable [s] (> 0).
        cleared_valid_s: float = field(default=5.0, metadata={"min": _POSITIVE, "unit": "s"})
        #: Answer other hosts' lane-change requests.
        respond_to_requests: bool = True

    def __init__(self, services: PluginServices) -> None:
        super().__init__(services)
        p = self.params
        self.wait_s = p.negotiation_wait_s
        self.retry_delay_s = p.retry_delay_s
        self.max_attempts = p.max_attempts
        self.min_gap_m = p.min_gap_m
        self.time_gap_s = p.time_gap_s
        self.lane_width_m = p.lane_width_m
        self.cleared_valid_s = p.cleared_valid_s
        self._respond = p.respond_to_requests
        #: Why the plug-in is unavailable beyond the obvious (empty: it is not limited).
        self.limitation = ""
        self._reset()

    def _reset(self) -> None:
        self.state = NegotiationState.IDLE
        self._key: tuple[int, int] | None = None
        self._plan_id: str | None = None
        self._state_since_s = -math.inf
        self._retry_at_s = -math.inf
        self._nacks = 0
        self.last_nacked_by: tuple[str, ...] = ()

    # -- lifecycle ------------------------------------------------------------------
    def initialize(self) -> None:
        router = self.services.mobility_router
        if self._respond and router is not None:
            router.register_request_handler(LANE_CHANGE_STRATEGY, self.on_lane_change_request)

    def loop(self) -> None:
        vehicle = self.services.vehicle
        lateral_ok = bool(getattr(vehicle, "lateral_control_ok", True))
        self.limitation = "" if lateral_ok else "lateral control unavailable: no lane changes"
        reason = ("no active route" if self.services.route is None else
                  "the host is not located on the route" if not vehicle.valid else self.limitation)
        self.set_available(self.services.route is not None and vehicle.valid and lateral_ok, reason)

    def suspend(self) -> None:
        self._cancel()

    def terminate(self) -> None:
        self._cancel()
        router = self.services.mobility_router
        if router is not None:
            router.unregister(self.on_lane_change_request)

    def _cancel(self) -> None:
        router = self.services.mobility_router
        if self._plan_id is not None and router is not None:
            router.cancel_request(self._plan_id)
        self._reset()

    # -- the tactical interface -----------------------------------------------------
    def pending_delay_ms(self) -> int | None:
        """While waiting on a negotiation or a retry: ms until planning again is useful."""
        now = self.services.now()
        if self.state is NegotiationState.WAITING:
            return max(int(math.ceil((self._state_since_s + self.wait_s - now) * 1000.0)), 0) + 100
        if self.state is NegotiationState.REJECTED:
            return max(int(math.ceil((self._retry_at_s - now) * 1000.0)), 0)
        return None

    def plan_subtrajectory(self, trajectory: Trajectory, start_dist_m: float, end_dist_m: float,
                           target_lane: int | None = None) -> bool:
        """Add one lane change toward ``target_lane`` (default: the route's required lane at
        ``end_dist_m``) within ``[start, end]``; True when added."""
        if target_lane is not None and (isinstance(target_lane, bool) or not isinstance(target_lane, int)
                                        or target_lane < 0):
            raise PluginError(f"LaneChange: target_lane must be an int >= 0, got {target_lane!r}")
        route = self.services.route
        vehicle = self.services.vehicle
        if not getattr(vehicle, "lateral_control_ok", True):
            return False  # nothing could execute it (see loop: the plug-in is unavailable)
        from_lane = trajectory.lane_before(start_dist_m, vehicle.lane_index)
        target = target_lane
        if target is None and route is not None:
            target = route.required_lane_at(max(end_dist_m - 1e-3, start_dist_m))
        if target is None or target == from_lane:
            return False
        to_lane = from_lane + (1 if target > from_lane else -1)
        if route is not None and not 0 <= to_lane < route.lane_count_at(start_dist_m):
            return False
        entry = trajectory.planned_speed_at(start_dist_m)
        speed = entry if entry is not None else vehicle.speed_mps
        planner = self.services.maneuver_planner
        length = planner.lane_change_length_m(max(speed, 0.0))
        if start_dist_m + length > end_dist_m + 1e-6 or not trajectory.is_free(
                Dimension.LATERAL, start_dist_m, start_dist_m + length):
            return False
        key = (from_lane, to_lane)
        if self._key != key:
            self._cancel()
            self._key = key
        now = self.services.now()
        if self.state is NegotiationState.GAVE_UP:
            return False
        if self.state is NegotiationState.WAITING:
            return False
        if self.state is NegotiationState.REJECTED and now < self._retry_at_s:
            return False
        if self.state is NegotiationState.CLEARED and now - self._state_since_s > self.cleared_valid_s:
            self.state = NegotiationState.IDLE
        if self.state is not NegotiationState.CLEARED:
            ahead_m = max(start_dist_m - vehicle.downtrack_m, 0.0)
            v = max(vehicle.speed_mps, 0.1)
            window = _Window(ahead_m / v, ahead_m / v + length / v)
            conflicts = target_lane_conflicts(list(self.services.tracked_objects()), to_lane, vehicle.downtrack_m,
                                              vehicle.speed_mps, window.start_time_s, window.end_time_s,
                                              self.min_gap_m, self.time_gap_s)
            if conflicts:
                self._negotiate(from_lane, to_lane, start_dist_m, length, now)
                return False
        trajectory.add_maneuver(LaneChange(start_dist_m, start_dist_m + length, from_lane=from_lane,
                                           to_lane=to_lane, planner=self.name))
        self._reset()
        return True

    # -- negotiation ----------------------------------------------------------------
    def _negotiate(self, from_lane: int, to_lane: int, start_dist_m: float, length_m: float, now: float) -> None:
        router = self.services.mobility_router
        if router is None:
            # Nobody to ask: treat as a refusal and try again later.
            self._on_rejected(now, ())
            return
        vehicle = self.services.vehicle
        v = max(vehicle.speed_mps, 0.1)
        c0 = vehicle.crosstrack_m
        c1 = self._lane_center(start_dist_m + length_m, to_lane, c0 + (to_lane - from_lane) * self.lane_width_m)
        t_start = max(start_dist_m - vehicle.downtrack_m, 0.0) / v
        t_end = t_start + length_m / v
        path = [(now, vehicle.downtrack_m, c0), (now + t_start, vehicle.downtrack_m + v * t_start, c0),
                (now + t_end, vehicle.downtrack_m + v * t_end, c1),
                (now + max(t_end, 6.0) + 0.1, vehicle.downtrack_m + v * (max(t_end, 6.0) + 0.1), c1)]
        path = [p for i, p in enumerate(path) if i == 0 or p[0] > path[i - 1][0] + 1e-9]
        plan_type = PLAN_TYPE_CHANGE_LANE_LEFT if to_lane > from_lane else PLAN_TYPE_CHANGE_LANE_RIGHT
        self.state = NegotiationState.WAITING
        self._state_since_s = now
        self._plan_id = router.request(LANE_CHANGE_STRATEGY, plan_type, now, path=path,
                                       params=f"from_lane:{from_lane},to_lane:{to_lane}",
                                       on_outcome=self._on_outcome, timeout_s=self.wait_s)
        self.services.log.info(f"LaneChange: possible conflict in lane {to_lane}; asked neighbours (plan {self._plan_id})")

    def _lane_center(self, downtrack_m: float, lane: int, fallback_m: float) -> float:
        route = self.services.route
        if route is None:
            return fallback_m
        try:
            return float(route.lane_center_crosstrack_m(downtrack_m, lane))
        except Exception:  # the lane does not exist there (the route's own error type)
            return fallback_m

    def _on_outcome(self, outcome: Any) -> None:
        now = self.services.now()
        if getattr(outcome, "plan_id", None) != self._plan_id:
            return
        self._plan_id = None
        if outcome.accepted:
            self.state = NegotiationState.CLEARED
            self._state_since_s = now
            self.services.request_replan(f"lane change into lane {self._key[1] if self._key else '?'} cleared")
        else:
            self._on_rejected(now, tuple(getattr(outcome, "nacked_by", ())))

    def _on_rejected(self, now: float, nacked_by: tuple[str, ...]) -> None:
        self._nacks += 1
        self.last_nacked_by = nacked_by
        self._state_since_s = now
        if self._nacks >= self.max_attempts:
            self.state = NegotiationState.GAVE_UP
            text = (f"LaneChange: gave up the change into lane {self._key[1] if self._key else '?'} after "
                    f"{self._nacks} refusals; change lanes manually if needed")
            self.services.alert(AlertLevel.CAUTION, text)
            self.services.ui.instruct(text, InstructionType.ACK_REQUIRED, InstructionAction.NONE)
            self.services.log.warning(text)
        else:
            self.state = NegotiationState.REJECTED
            self._retry_at_s = now + self.retry_delay_s

    # -- the response side ----------------------------------------------------------
    def on_lane_change_request(self, request: Any, conflicts: Any) -> bool | None:
        """Mobility-router handler: NACK a lane change whose path conflicts with the host plan."""
        if conflicts:
            return False
        router = self.services.mobility_router
        if router is not None and router.is_broadcast_message(request):
            return None
        return True
