"""The guidance planning cycle: plan, queue, execute and track while engaged.

:class:`PlanningCycle` is guidance's worker, free of topics and of any clock: the node
calls :meth:`PlanningCycle.step` once per executor period with the time and what it
knows of the host and its surroundings, publishes what the returned
:class:`CycleOutput` says (the plan, alerts, operator instructions, the commands after
the forward-collision guard), then calls :meth:`PlanningCycle.finish` so tracking and
the shared host path see the period through.  The cycle alone drives the arbitrator's
state machine (CARMA v2 names):

* :meth:`engage` (guidance ENGAGED) restarts it into INITIAL_PLANNING; :meth:`stop`
  (guidance leaves ENGAGED) drops every trajectory, stops announcing a host path and
  restarts it into INIT.
* Replans: when tracking reports 75 % of the trajectory consumed (NORMAL_REPLANNING:
  the new plan is *queued* behind the executing one, starting where it ends), when a
  plug-in's delayed replan falls due, and when a plug-in asks (:meth:`request_replan`,
  at most once per ``replan_min_interval_s``); both replace the executing trajectory
  from where the host is (REPLAN_DUE_TO_FAILED_TRAJECTORY).
* Route end: within 0.5 m of the end of the route nothing is planned.
* A plan that fails keeps executing the current trajectory; with nothing to execute the
  cycle asks the operator to take control and guidance to disengage.

The leader the ACC follows (and the shared host path is capped by) is the nearest
object ahead in the host's lane (:func:`choose_leader`).  Planning time is measured
with the injected monotonic ``timer`` (the node passes ``time.perf_counter``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from carma.guidance.acc import AccController
from carma.guidance.arbitrator import (
    Arbitrator,
    ArbitratorEvent,
    ArbitratorState,
    PlanResult,
)
from carma.guidance.errors import GuidanceConfigError, PlanningError
from carma.guidance.executor import ExecutorOutput, TrajectoryExecutor
from carma.guidance.host_path import HostPathSharer, HostPlanSink
from carma.guidance.maneuvers import LateralAction, LateralCommand, ManeuverInputs
from carma.guidance.params import GuidanceParams
from carma.guidance.plugins.manager import PluginManager
from carma.guidance.plugins.route import RouteView
from carma.guidance.plugins.services import (
    AlertLevel,
    InstructionAction,
    InstructionType,
    RoadwayObject,
    VehicleState,
)
from carma.guidance.tracking import TrackingEvent, TrajectoryTracker
from carma.guidance.trajectory import Trajectory

__all__ = [
    "CycleLog",
    "Instruction",
    "Alert",
    "PublishedPlan",
    "CycleOutput",
    "PlanningCycle",
    "choose_leader",
    "lateral_within_capability",
]

_TRACKING_TO_ARBITRATOR = {
    TrackingEvent.COMPLETION: ArbitratorEvent.TRAJECTORY_COMPLETION_ALERT,
    TrackingEvent.COMPLEX_COMPLETION: ArbitratorEvent.COMPLEX_TRAJECTORY_COMPLETION_ALERT,
    TrackingEvent.FAILED: ArbitratorEvent.TRAJECTORY_FAILED_EXECUTION,
}

#: Nothing is planned when less than this much route is left ahead of the planning start [m].
ROUTE_END_MARGIN_M = 0.5

#: How close [m] a maneuver boundary must be to a lane's end for the renumbering there.
_RENUMBER_TOLERANCE_M = 0.5


class CycleLog(Protocol):
    """The logger the cycle writes to (the node's)."""

    def info(self, msg: str) -> None: ...
    def warn(self, msg: str) -> None: ...
    def error(self, msg: str) -> None: ...


@dataclass(frozen=True)
class Instruction:
    """An operator instruction to publish."""

    text: str
    kind: InstructionType = InstructionType.INFO
    action: InstructionAction = InstructionAction.NONE


@dataclass(frozen=True)
class Alert:
    """A SystemAlert to raise (``level`` is a ``carma_msgs/SystemAlert`` type)."""

    level: AlertLevel
    text: str


@dataclass(frozen=True)
class PublishedPlan:
    """A new trajectory to announce on the plan topic.

    ``reason`` is the arbitrator state that asked for it, ``queued`` whether it runs after
    the executing one, ``planning_time_s`` the injected timer's measure of the planning.
    """

    trajectory: Trajectory
    result: PlanResult
    entry_speed_mps: float
    reason: str
    planning_time_s: float
    queued: bool


@dataclass
class CycleOutput:
    """What one :meth:`PlanningCycle.step` asks the node to do, in this order.

    Publish ``plan`` (if any), raise ``alerts``, send ``instructions``; then, if
    ``disengage``, disengage guidance (nothing else this period), else put ``commands``
    (empty when not engaged) through the forward-collision guard to the controllers and
    call :meth:`PlanningCycle.finish`.  ``message`` (when set) is guidance's new status text.
    """

    plan: PublishedPlan | None = None
    alerts: list[Alert] = field(default_factory=list)
    instructions: list[Instruction] = field(default_factory=list)
    disengage: bool = False
    commands: ExecutorOutput = field(default_factory=lambda: ExecutorOutput(None, None))
    message: str | None = None


def choose_leader(vehicle: VehicleState, objects: Sequence[RoadwayObject]) -> tuple[float, float] | None:
    """``(gap_m, speed_mps)`` of the nearest object ahead in the host's lane, or None.

    The gap is the object's bumper-to-bumper ``gap_m`` when it has one, else the
    downtrack difference.
    """
    lane = vehicle.lane_index
    best: tuple[float, float] | None = None
    for obj in objects:
        if obj.lane_index != lane or obj.downtrack_m <= vehicle.downtrack_m:
            continue
        gap = obj.gap_m if obj.gap_m is not None else obj.downtrack_m - vehicle.downtrack_m
        if best is None or gap < best[0]:
            best = (gap, obj.speed_mps)
    return best


def lateral_within_capability(lateral: LateralCommand | None, vehicle: VehicleState) -> LateralCommand | None:
    """``lateral``, or lane keeping when the vehicle has no lateral control: never start
    (or keep asking for) a lane change that cannot be executed."""
    if lateral is not None and not vehicle.lateral_control_ok and lateral.action is not LateralAction.KEEP_LANE:
        return LateralCommand(LateralAction.KEEP_LANE, vehicle.lane_index, lateral.end_downtrack_m)
    return lateral


def _end_lane(trajectory: Trajectory | None) -> int | None:
    if trajectory is None:
        return None
    if trajectory.complex_maneuver is not None:
        return trajectory.complex_maneuver.lane_index
    return trajectory.lateral[-1].end_lane if trajectory.lateral else None


class PlanningCycle:
    """Guidance's planning cycle (see the module doc); one per vehicle.

    ``arbitrator``, ``executor``, ``tracker`` and ``host_path`` are the components it
    drives; ``timer`` a monotonic clock [s] for planning time only; ``log`` the node's
    logger.  ``replan_min_interval_s``: least time between two plug-in-requested replans;
    ``command_lookahead_s``: how far ahead along the plan the speed command looks.
    """

    def __init__(self, arbitrator: Arbitrator, executor: TrajectoryExecutor, tracker: TrajectoryTracker,
                 host_path: HostPathSharer, *, timer: Callable[[], float], log: CycleLog,
                 replan_min_interval_s: float, command_lookahead_s: float) -> None:
        for name, value in (("replan_min_interval_s", replan_min_interval_s),
                            ("command_lookahead_s", command_lookahead_s)):
            if not (math.isfinite(value) and value >= 0.0):
                raise GuidanceConfigError(f"planning cycle: {name} must be a finite number >= 0, got {value!r}")
        self.arbitrator = arbitrator
        self.executor = executor
        self.tracker = tracker
        self.host_path = host_path
        self._timer = timer
        self._log = log
        self.replan_min_interval_s = replan_min_interval_s
        self.command_lookahead_s = command_lookahead_s
        # the arbitrator verifies lane indices against the route the cycle follows
        arbitrator.lane_count_at = self.lane_count_at
        arbitrator.renumbered_lane = self.renumbered_lane
        self.engaged = False
        self.route: RouteView | None = None
        self.route_name = ""
        self.route_length_m: float | None = None
        self.replan_at_s: float | None = None
        self._replan_request: tuple[str, str] | None = None
        self._last_requested_replan_s = -math.inf
        self._leader: tuple[float, float] | None = None
        self.last_output: ExecutorOutput | None = None
        self.last_plan: PlanResult | None = None
        self.plan_count = 0
        self.planning_failures = 0
        self.last_plan_time_s: float | None = None

    @classmethod
    def build(cls, params: GuidanceParams, plugins: PluginManager, host_plan_sink: HostPlanSink | None,
              timer: Callable[[], float], log: CycleLog) -> PlanningCycle:
        """The cycle of guidance configured by ``params`` (already resolved against the vehicle),
        planning with the loaded ``plugins`` and sharing the host path with ``host_plan_sink``."""
        p = params
        executor = TrajectoryExecutor(AccController(p.acc_params()),
                                      command_limits=(p.accel_limit_mps2, p.decel_limit_mps2))
        return cls(Arbitrator(plugins, p.arbitrator_params(), timer), executor, TrajectoryTracker(p.tracking_params()),
                   HostPathSharer(host_plan_sink, p.host_path_tolerance_m, p.host_path_period_s, log), timer=timer,
                   log=log, replan_min_interval_s=p.plugin_replan_min_interval_s,
                   command_lookahead_s=p.command_lookahead_s)

    # ------------------------------------------------------------------ inputs
    @property
    def arbitrator_state(self) -> ArbitratorState:
        """The arbitrator's state now."""
        return self.arbitrator.state_machine.state

    def set_route(self, route: RouteView | None, name: str, length_m: float | None) -> None:
        """The route being followed (None: none, or one guidance has no geometry for) and its length [m]."""
        self.route = route
        self.route_name = name
        self.route_length_m = length_m if length_m is not None and length_m > 0 else None

    def lane_count_at(self, downtrack_m: float) -> int | None:
        """Lanes of the followed route at ``downtrack_m`` (None: unknown)."""
        route = self.route
        if route is None:
            return None
        try:
            return int(route.lane_count_at(downtrack_m))
        except Exception:
            return None

    def renumbered_lane(self, downtrack_m: float, lane: int) -> int:
        """The number just after ``downtrack_m`` of the lane numbered ``lane`` just before it:
        lower by the lanes to its right that end there (lanes count from the rightmost
        present).  Unchanged when the route is unknown or says nothing."""
        route = self.route
        if route is None or lane <= 0:
            return lane
        tol = _RENUMBER_TOLERANCE_M
        ended = 0
        for k in range(lane):
            try:
                end = route.lane_end_m(downtrack_m - tol, k)
            except Exception:
                return lane
            if end is not None and abs(end - downtrack_m) <= tol:
                ended += 1
        return lane - ended

    def request_replan(self, plugin: str, reason: str) -> None:
        """A plug-in asks for a new plan now; kept only while engaged (the latest wins)."""
        if self.engaged:
            self._replan_request = (plugin, str(reason))

    # ------------------------------------------------------------------ engagement
    def engage(self) -> None:
        """Guidance engaged: plan from scratch at the next step."""
        self.engaged = True
        arb = self.arbitrator.state_machine
        arb.handle(ArbitratorEvent.CLEAN_RESTART)
        arb.handle(ArbitratorEvent.INITIALIZE)

    def stop(self, now: float, reset_horizon: bool = False) -> None:
        """Guidance is no longer engaged: drop the trajectories and the host path.

        ``reset_horizon``: also start the planning horizon from its initial length (guidance
        went back to DRIVERS_READY)."""
        self.engaged = False
        self.executor.abort()
        self.tracker.track(None)
        self.replan_at_s = None
        self._replan_request = None
        self.host_path.clear(now)
        self.arbitrator.state_machine.handle(ArbitratorEvent.CLEAN_RESTART)
        if reset_horizon:
            self.arbitrator.horizon.reset()

    # ------------------------------------------------------------------ the period
    def step(self, now: float, vehicle: VehicleState, objects: Sequence[RoadwayObject]) -> CycleOutput:
        """One executor period: replan when due, then compute the commands (see :class:`CycleOutput`)."""
        out = CycleOutput()
        if not self.engaged:
            self._replan_request = None
            return out
        self._leader = choose_leader(vehicle, objects)
        arb = self.arbitrator.state_machine
        if self._replan_request is not None:
            if arb.planning:
                self._replan_request = None  # the plan about to be made answers it
            elif (arb.state is ArbitratorState.AWAITING_REPLAN
                  and now - self._last_requested_replan_s >= self.replan_min_interval_s):
                plugin, reason = self._replan_request
                self._replan_request = None
                self._last_requested_replan_s = now
                self._log.info(f"replanning now at the request of {plugin}: {reason}")
                self.replan_at_s = None
                arb.handle(ArbitratorEvent.TRAJECTORY_FAILED_EXECUTION)  # replan from here, now
        if self.replan_at_s is not None and now >= self.replan_at_s and arb.state is ArbitratorState.AWAITING_REPLAN:
            self.replan_at_s = None
            arb.handle(ArbitratorEvent.TRAJECTORY_FAILED_EXECUTION)  # replan from here, now
        if arb.planning:
            self._plan(now, vehicle, out)
            if out.disengage:
                return out
        self._execute(now, vehicle, out)
        return out

    def finish(self, now: float, vehicle: VehicleState) -> None:
        """After the commands of this period went out: tracking, then the shared host path."""
        out = self.last_output
        acc_active = out.longitudinal.acc_active if out is not None and out.longitudinal is not None else False
        event = self.tracker.update(now, vehicle.downtrack_m, vehicle.speed_mps, acc_active,
                                    next_queued=self.executor.queued is not None)
        if event is not None:
            self.arbitrator.state_machine.handle(_TRACKING_TO_ARBITRATOR[event])
        if self.host_path.refresh_due(now, vehicle.downtrack_m):
            self._share_host_path(now, vehicle, same_plan=True)

    # ------------------------------------------------------------------ internals
    def _plan(self, now: float, vehicle: VehicleState, out: CycleOutput) -> None:
        arb = self.arbitrator.state_machine
        reason = arb.state
        current = self.executor.current
        speed = vehicle.speed_mps
        queued = False
        start, entry = vehicle.downtrack_m, speed
        if reason is ArbitratorState.NORMAL_REPLANNING and current is not None and current.complex_maneuver is None:
            if current.end_dist_m > vehicle.downtrack_m:
                start = current.end_dist_m
                end_speed = current.end_speed_mps()
                entry = end_speed if end_speed is not None else speed
                queued = True
        route_length = self.route_length_m
        if route_length is not None and route_length - start <= ROUTE_END_MARGIN_M:
            arb.handle(ArbitratorEvent.FINISHED_TRAJECTORY_PLANNING)  # end of the route: nothing to plan
            return
        lane = vehicle.lane_index if not queued else _end_lane(current)
        detail = ""
        t0 = self._timer()
        try:
            result = self.arbitrator.plan(start, entry, now, route_length_m=route_length,
                                          entry_lane=lane if lane is not None and lane >= 0 else None)
        except PlanningError as exc:
            result = PlanResult(None, 0)
            detail = str(exc)
            out.message = detail
        planning_time = self._timer() - t0
        self.last_plan = result
        if not result.ok or result.trajectory is None:
            self.planning_failures += 1
            detail = "; ".join(str(i) for i in result.issues[:2]) or detail
            message = f"planning failed after {result.attempts} attempts: {detail}"
            out.message = message
            self._log.warn(message)
            out.alerts.append(Alert(AlertLevel.WARNING, f"guidance {message}"))
            arb.handle(ArbitratorEvent.FINISHED_TRAJECTORY_PLANNING)
            if self.executor.current is None:
                out.instructions.append(Instruction("Guidance could not plan a trajectory: take control",
                                                    InstructionType.ACK_REQUIRED, InstructionAction.TAKE_CONTROL))
                out.disengage = True
            return
        trajectory = result.trajectory
        self.plan_count += 1
        self.last_plan_time_s = now
        if queued:
            self.executor.queue(trajectory)
        else:
            self.executor.run(trajectory)
            self.tracker.track(trajectory)
        if result.replan_at_s is not None:
            self.replan_at_s = result.replan_at_s
        out.plan = PublishedPlan(trajectory, result, entry, reason.value, planning_time, queued)
        self._share_host_path(now, vehicle)
        arb.handle(ArbitratorEvent.EXECUTING_COMPLEX_TRAJECTORY if trajectory.complex_maneuver is not None
                   else ArbitratorEvent.FINISHED_TRAJECTORY_PLANNING)

    def _share_host_path(self, now: float, vehicle: VehicleState, same_plan: bool = False) -> None:
        cap = math.inf
        out, leader = self.last_output, self._leader
        if out is not None and out.longitudinal is not None and out.longitudinal.acc_active and leader is not None:
            cap = max(leader[1], 0.0)
        self.host_path.share(now, self.executor.current, self.executor.queued, vehicle.downtrack_m,
                             vehicle.crosstrack_m, vehicle.speed_mps, cap, self.route, same_plan=same_plan)

    def _execute(self, now: float, vehicle: VehicleState, out: CycleOutput) -> None:
        leader = self._leader
        inputs = ManeuverInputs(
            downtrack_m=vehicle.downtrack_m, speed_mps=vehicle.speed_mps, now_s=now,
            leader_gap_m=None if leader is None else leader[0],
            leader_speed_mps=None if leader is None else leader[1],
            lookahead_s=self.command_lookahead_s)
        try:
            commands = self.executor.step(inputs)
        except Exception as exc:  # a complex maneuver's real-time code failed
            self._log.error(f"trajectory execution failed: {exc}")
            out.alerts.append(Alert(AlertLevel.WARNING, f"guidance execution failed: {exc}"))
            self.executor.abort()
            self.tracker.track(None)
            self.arbitrator.state_machine.handle(ArbitratorEvent.TRAJECTORY_FAILED_EXECUTION)
            commands = ExecutorOutput(None, None)  # no plan command: the guard still watches ahead
        self.last_output = commands
        if commands.switched_trajectory:
            self.tracker.track(self.executor.current)
        out.commands = commands
