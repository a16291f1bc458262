"""The arbitrator (seed: Guidance.Arbitrator): planning horizon, plug-in calls, verification.

:class:`Arbitrator.plan` builds one trajectory: it sizes the planning horizon, asks
every usable strategic plug-in in priority order to fill what it wants (route
following and cruising come last and fill the rest), honours their requests (longer
trajectory, delayed replan, higher priority), verifies the result and retries up to
``max_planning_attempts`` times, shrinking the horizon after each failure.

A plug-in that raises or returns something other than a PlanResponse has its
contribution discarded and is marked faulted (unavailable until the operator
re-activates it) with an alert; the others still fill the trajectory.

Every ``plan_trajectory`` call runs through :meth:`PluginManager.call`: on the plug-in's
worker thread with a wall-time budget (the plug-in's ``planning_budget_s`` or
``ArbitratorParams.plugin_budget_s``).  A plug-in that has not answered when its budget
is spent is left behind: its contribution counts as skipped (outcome ``timeout``), the
arbitrator goes on with the next plug-in at once, and the manager marks the plug-in
unavailable with its reason until its late call has returned and a cooldown passed
(see :mod:`carma.guidance.plugins.manager`).  A call that answers in time gives exactly
what a direct call gives, so simulated runs stay deterministic.  The monotonic ``timer``
passed in measures each call for :class:`PluginCall`; a call it sees over budget is
treated as late too (tests inject a fake timer this way).

:class:`ArbitratorStateMachine` holds the arbitrator's state (CARMA v2 names).
"""

from __future__ import annotations

import enum
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from carma.guidance.errors import GuidanceConfigError, PlanningError
from carma.guidance.plugins.api import PlanResponse
from carma.guidance.plugins.deadline import BUSY, LATE, RAISED
from carma.guidance.plugins.manager import PluginHandle, PluginManager
from carma.guidance.trajectory import (
    Trajectory,
    TrajectoryIssue,
    VerificationLimits,
    verify_trajectory,
)

_log = logging.getLogger(__name__)

#: Arbitrator priority in CARMA v2, highest first.
DEFAULT_PRIORITY: tuple[str, ...] = (
    "TrafficSignal",
    "CooperativeMerge",
    "Platooning",
    "Yield",
    "SpeedHarmonization",
    "RouteFollowing",
    "Cruising",
)

#: Plug-ins that always plan last, in this order, because they fill any empty space.
FILLER_PLUGINS: tuple[str, ...] = ("RouteFollowing", "Cruising")


# ------------------------------------------------------------------ state machine


class ArbitratorState(enum.Enum):
    """States of the arbitrator."""

    INIT = "INIT"
    INITIAL_PLANNING = "INITIAL_PLANNING"
    AWAITING_REPLAN = "AWAITING_REPLAN"
    NORMAL_REPLANNING = "NORMAL_REPLANNING"
    REPLAN_DUE_TO_FAILED_TRAJECTORY = "REPLAN_DUE_TO_FAILED_TRAJECTORY"
    REPLAN_AFTER_COMPLEX_TRAJECTORY = "REPLAN_AFTER_COMPLEX_TRAJECTORY"


class ArbitratorEvent(enum.Enum):
    """Events the arbitrator reacts to."""

    INITIALIZE = "INITIALIZE"
    FINISHED_TRAJECTORY_PLANNING = "FINISHED_TRAJECTORY_PLANNING"
    EXECUTING_COMPLEX_TRAJECTORY = "EXECUTING_COMPLEX_TRAJECTORY"
    TRAJECTORY_COMPLETION_ALERT = "TRAJECTORY_COMPLETION_ALERT"
    TRAJECTORY_FAILED_EXECUTION = "TRAJECTORY_FAILED_EXECUTION"
    COMPLEX_TRAJECTORY_COMPLETION_ALERT = "COMPLEX_TRAJECTORY_COMPLETION_ALERT"
    CLEAN_RESTART = "CLEAN_RESTART"


_S, _E = ArbitratorState, ArbitratorEvent
PLANNING_STATES = frozenset({
    _S.INITIAL_PLANNING,
    _S.NORMAL_REPLANNING,
    _S.REPLAN_DUE_TO_FAILED_TRAJECTORY,
    _S.REPLAN_AFTER_COMPLEX_TRAJECTORY,
})

#: (state, event) -> next state; other pairs are ignored (v2 behaviour).
ARBITRATOR_TRANSITIONS: dict[tuple[ArbitratorState, ArbitratorEvent], ArbitratorState] = {
    (_S.INIT, _E.INITIALIZE): _S.INITIAL_PLANNING,
    **{(s, _E.FINISHED_TRAJECTORY_PLANNING): _S.AWAITING_REPLAN for s in PLANNING_STATES},
    **{(s, _E.EXECUTING_COMPLEX_TRAJECTORY): _S.AWAITING_REPLAN for s in PLANNING_STATES},
    (_S.AWAITING_REPLAN, _E.TRAJECTORY_COMPLETION_ALERT): _S.NORMAL_REPLANNING,
    (_S.AWAITING_REPLAN, _E.TRAJECTORY_FAILED_EXECUTION): _S.REPLAN_DUE_TO_FAILED_TRAJECTORY,
    (_S.AWAITING_REPLAN, _E.COMPLEX_TRAJECTORY_COMPLETION_ALERT): _S.REPLAN_AFTER_COMPLEX_TRAJECTORY,
    **{(s, _E.CLEAN_RESTART): _S.INIT for s in ArbitratorState if s is not _S.INIT},
}
del _S, _E


class ArbitratorStateMachine:
    """Holds the arbitrator state; ignored events leave it unchanged."""

    def __init__(self) -> None:
        self._state = ArbitratorState.INIT

    @property
    def state(self) -> ArbitratorState:
        """Current state."""
        return self._state

    @property
    def planning(self) -> bool:
        """True in a state that needs a new trajectory."""
        return self._state in PLANNING_STATES

    def handle(self, event: ArbitratorEvent) -> bool:
        """Apply ``event``; True when it changed the state."""
        nxt = ARBITRATOR_TRANSITIONS.get((self._state, event))
        if nxt is None:
            return False
        self._state = nxt
        return True


# ------------------------------------------------------------------ horizon


@dataclass(frozen=True)
class HorizonParams:
    """Planning-horizon policy (v2: 50 m initial, x1.25 on success, x0.5 on failure).

    The length is kept within ``[max(min_m, min_time_s * v), max(max_time_s * v, initial_m)]``
    (v2 aimed at about 10-30 s of travel) and never above ``max_m``.
    """

    initial_m: float = 50.0
    growth: float = 1.25
    shrink: float = 0.5
    min_m: float = 25.0
    max_m: float = 2000.0
    min_time_s: float = 10.0
    max_time_s: float = 30.0

    def __post_init__(self) -> None:
        values = {k: getattr(self, k) for k in ("initial_m", "growth", "shrink", "min_m", "max_m", "min_time_s", "max_time_s")}
        for key, value in values.items():
            if not math.isfinite(value) or value <= 0:
                raise GuidanceConfigError(f"guidance horizon.{key} must be a finite number > 0, got {value!r}")
        if self.growth < 1.0:
            raise GuidanceConfigError(f"guidance horizon.growth must be >= 1, got {self.growth}")
        if self.shrink >= 1.0:
            raise GuidanceConfigError(f"guidance horizon.shrink must be < 1, got {self.shrink}")
        if not self.min_m <= self.initial_m <= self.max_m:
            raise GuidanceConfigError("guidance horizon: need min_m <= initial_m <= max_m")
        if self.min_time_s > self.max_time_s:
            raise GuidanceConfigError("guidance horizon: min_time_s must be <= max_time_s")


class PlanningHorizon:
    """How far ahead to plan: grows on success, shrinks on failure, bounded by travel time."""

    def __init__(self, params: HorizonParams | None = None) -> None:
        self.params = params or HorizonParams()
        self._length_m = self.params.initial_m

    def bounds_m(self, speed_mps: float) -> tuple[float, float]:
        """``(lower, upper)`` horizon length at ``speed_mps`` [m]."""
        p = self.params
        v = max(speed_mps, 0.0)
        upper = min(max(p.max_time_s * v, p.initial_m), p.max_m)
        lower = min(max(p.min_m, p.min_time_s * v), upper)
        return lower, upper

    def length_m(self, speed_mps: float) -> float:
        """Current horizon length clamped to the bounds at ``speed_mps`` [m]."""
        lower, upper = self.bounds_m(speed_mps)
        return min(max(self._length_m, lower), upper)

    def succeeded(self, speed_mps: float) -> None:
        """Grow after a plan that verified."""
        self._length_m = self.length_m(speed_mps) * self.params.growth
        self._length_m = min(self._length_m, self.bounds_m(speed_mps)[1])

    def failed(self, speed_mps: float) -> None:
        """Shrink after a plan that failed."""
        self._length_m = max(self.length_m(speed_mps) * self.params.shrink, self.params.min_m)

    def reset(self) -> None:
        """Back to the initial length."""
        self._length_m = self.params.initial_m


# ------------------------------------------------------------------ arbitrator


@dataclass(frozen=True)
class ArbitratorParams:
    """Arbitrator settings (CARMA v2 defaults)."""

    priority: tuple[str, ...] = DEFAULT_PRIORITY
    max_planning_attempts: int = 5
    plugin_budget_s: float = 0.1
    horizon: HorizonParams = field(default_factory=HorizonParams)
    limits: VerificationLimits = field(default_factory=VerificationLimits)
    max_extension_m: float = 1000.0

    def __post_init__(self) -> None:
        if not isinstance(self.max_planning_attempts, int) or self.max_planning_attempts < 1:
            raise GuidanceConfigError(
                f"guidance max_planning_attempts must be an int >= 1, got {self.max_planning_attempts!r}"
            )
        if not math.isfinite(self.plugin_budget_s) or self.plugin_budget_s <= 0:
            raise GuidanceConfigError(f"guidance plugin_budget_s must be > 0, got {self.plugin_budget_s!r}")
        if len(set(self.priority)) != len(self.priority):
            raise GuidanceConfigError(f"guidance priority lists a plug-in twice: {list(self.priority)}")
        if self.max_extension_m < 0:
            raise GuidanceConfigError("guidance max_extension_m must be >= 0")


@dataclass(frozen=True)
class PluginCall:
    """One plug-in call during planning, for logs and the benchmark."""

    plugin: str
    elapsed_s: float
    outcome: str  # "ok", "raised", "timeout", "bad_response"
    response: PlanResponse | None = None


@dataclass(frozen=True)
class PlanResult:
    """The outcome of :meth:`Arbitrator.plan`.

    ``trajectory`` is None when every attempt failed; ``issues`` then holds the last
    attempt's verification issues.  ``replan_at_s`` is the earliest delayed replan a
    plug-in asked for.
    """

    trajectory: Trajectory | None
    attempts: int
    issues: tuple[TrajectoryIssue, ...] = ()
    calls: tuple[PluginCall, ...] = ()
    replan_at_s: float | None = None
    planners: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """True when a verified trajectory was produced."""
        return self.trajectory is not None


class Arbitrator:
    """Plans trajectories from the usable strategic plug-ins of a :class:`PluginManager`."""

    def __init__(
        self,
        plugins: PluginManager,
        params: ArbitratorParams | None = None,
        timer: Callable[[], float] = time.perf_counter,
        lane_count_at: Callable[[float], int | None] | None = None,
        speed_limit_at: Callable[[float], float | None] | None = None,
    ) -> None:
        self.plugins = plugins
        self.params = params or ArbitratorParams()
        self.horizon = PlanningHorizon(self.params.horizon)
        self.state_machine = ArbitratorStateMachine()
        self._timer = timer
        self._priority: list[str] = list(self.params.priority)
        # tactical calls made through the manager use the same budget as strategic ones
        plugins.planning_budget_s = self.params.plugin_budget_s
        self.lane_count_at = lane_count_at
        self.speed_limit_at = speed_limit_at
        #: ``(downtrack, lane) -> lane``: the route's renumbering where lanes to the right end
        #: (see :func:`verify_trajectory`); set by the planning cycle with its route.
        self.renumbered_lane: Callable[[float, int], int] | None = None

    @property
    def priority(self) -> tuple[str, ...]:
        """The current priority order (changes when a plug-in asks for higher priority)."""
        return tuple(self._priority)

    def planning_order(self) -> list[str]:
        """Names of the usable strategic plug-ins in the order they will be asked to plan.

        Listed plug-ins come in priority order, unlisted ones after them by name, and
        the fillers (route following, then cruising) always last.
        """
        return [h.name for h in self._ordered_handles()]

    def _ordered_handles(self) -> list[PluginHandle]:
        handles = self.plugins.usable_strategic(self._priority)
        rest = [h for h in handles if h.name not in FILLER_PLUGINS]
        fillers = sorted((h for h in handles if h.name in FILLER_PLUGINS), key=lambda h: FILLER_PLUGINS.index(h.name))
        return rest + fillers

    def _raise_priority(self, name: str) -> None:
        if name in FILLER_PLUGINS:
            return  # fillers always plan last so the horizon is always filled
        if name in self._priority:
            self._priority.remove(name)
        self._priority.insert(0, name)

    def plan(
        self,
        start_dist_m: float,
        entry_speed_mps: float,
        now: float,
        route_length_m: float | None = None,
        entry_lane: int | None = None,
    ) -> PlanResult:
        """Build and verify a trajectory starting at ``start_dist_m`` with ``entry_speed_mps``.

        Raises :class:`PlanningError` only for impossible inputs (no room left on the
        route); failing plans come back with ``ok`` False after the configured attempts.
        """
        if not (math.isfinite(start_dist_m) and math.isfinite(entry_speed_mps)) or entry_speed_mps < 0:
            raise PlanningError(f"arbitrator: bad planning start {start_dist_m!r} m at {entry_speed_mps!r} m/s")
        route_end = math.inf if route_length_m is None else route_length_m
        if route_end - start_dist_m <= 0.5:
            raise PlanningError(
                f"arbitrator: no route left to plan from {start_dist_m:.1f} m (route ends at {route_end:.1f} m)"
            )
        calls: list[PluginCall] = []
        issues: tuple[TrajectoryIssue, ...] = ()
        requested_end: float | None = None
        attempt = 0
        while attempt < self.params.max_planning_attempts:
            attempt += 1
            end = start_dist_m + self.horizon.length_m(entry_speed_mps)
            if requested_end is not None:
                end = max(end, requested_end)
            end = min(end, route_end)
            trajectory = Trajectory(start_dist_m, end, entry_lane=entry_lane)
            replan_at: float | None = None
            wants_longer: float | None = None
            planners: list[str] = []
            for handle in self._ordered_handles():
                work = trajectory.copy()
                budget = self.plugins.planning_budget_for(handle)
                t0 = self._timer()
                result = self.plugins.call(handle, "plan_trajectory", handle.plugin.plan_trajectory,  # type: ignore[attr-defined]
                                           (work, entry_speed_mps), budget)
                elapsed = self._timer() - t0
                if result.outcome in (LATE, BUSY):  # left behind: its plan counts as skipped
                    calls.append(PluginCall(handle.name, max(elapsed, result.elapsed_s), "timeout"))
                    continue
                if result.outcome == RAISED:  # untrusted plug-in code
                    exc = result.error
                    calls.append(PluginCall(handle.name, elapsed, "raised"))
                    self.plugins.mark_faulted(handle.name, f"plan_trajectory raised {type(exc).__name__}: {exc}")
                    continue
                nested = result.record.nested_s if result.record is not None else 0.0
                if elapsed - nested > budget:  # answered, but the injected timer says too late
                    calls.append(PluginCall(handle.name, elapsed, "timeout"))
                    self.plugins.mark_late(handle, "plan_trajectory", budget, elapsed)
                    continue
                response = result.value
                if response is not None and not isinstance(response, PlanResponse):
                    calls.append(PluginCall(handle.name, elapsed, "bad_response"))
                    self.plugins.mark_faulted(
                        handle.name, f"plan_trajectory returned {type(response).__name__}, not PlanResponse"
                    )
                    continue
                calls.append(PluginCall(handle.name, elapsed, "ok", response))
                if len(work.maneuvers()) != len(trajectory.maneuvers()):
                    planners.append(handle.name)
                trajectory = work
                if response is None:
                    continue
                if response.higher_priority:
                    self._raise_priority(handle.name)
                if response.delayed_replan_ms is not None:
                    at = now + response.delayed_replan_ms / 1000.0
                    replan_at = at if replan_at is None else min(replan_at, at)
                if response.longer_trajectory_to_m is not None and response.longer_trajectory_to_m > end + 1e-6:
                    wants_longer = max(wants_longer or 0.0, response.longer_trajectory_to_m)
            if wants_longer is not None and requested_end is None:
                limit = min(route_end, start_dist_m + self.horizon.bounds_m(entry_speed_mps)[1] + self.params.max_extension_m)
                target = min(wants_longer, limit)
                if target > end + 1e-6:
                    requested_end = target
                    _log.debug("arbitrator: replanning to %.1f m on a plug-in's request", target)
                    attempt -= 1
                    continue  # a longer-trajectory request is not a failure
            found = verify_trajectory(
                trajectory,
                entry_speed_mps,
                self.params.limits,
                entry_lane=entry_lane,
                lane_count_at=self.lane_count_at,
                renumbered_lane=self.renumbered_lane,
                speed_limit_at=self.speed_limit_at,
            )
            if not found:
                self.horizon.succeeded(entry_speed_mps)
                return PlanResult(trajectory, attempt, (), tuple(calls), replan_at, tuple(planners))
            issues = tuple(found)
            self.horizon.failed(entry_speed_mps)
            _log.warning("arbitrator: attempt %d failed verification: %s", attempt, "; ".join(map(str, issues[:3])))
        return PlanResult(None, attempt, issues, tuple(calls))


__all__ = [
    "DEFAULT_PRIORITY",
    "FILLER_PLUGINS",
    "ArbitratorState",
    "ArbitratorEvent",
    "ARBITRATOR_TRANSITIONS",
    "PLANNING_STATES",
    "ArbitratorStateMachine",
    "HorizonParams",
    "PlanningHorizon",
    "ArbitratorParams",
    "PluginCall",
    "PlanResult",
    "Arbitrator",
]
