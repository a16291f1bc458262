"""Yield: slow down to stay out of a conflict the conflict detector found.

The plug-in registers itself as the conflict detector's handler (the CARMA v2
default).  It yields only to road users whose path meets the host's from ahead or
alongside: a follower closing in from behind (every neighbour of the conflict behind
the host where they meet, :attr:`ConflictSpace.from_behind`) is the follower's to
resolve -- braking for it would only make it worse -- so it is ignored: no replan, no
slow-down, no take-over request.

For the earliest conflict ahead it plans a SlowDown to a target speed followed by a
SteadySpeed until the conflict is over, so that the host stays at least ``gap_m``
behind the other vehicle from the conflict's start on.  It picks the highest target
speed (at most the other vehicle's speed) and the gentlest deceleration that do this
within the planner's deceleration limit (``maneuver_planner.limits.max_decel_mps2``,
the host's own limit), modelling the host's response lag
(``limits.actuator_lag_s``, the vehicle's): the host keeps its speed for that
long before the braking bites.  When nothing within the limit is enough it plans the
best effort -- the hardest allowed braking -- and asks the driver to take over, once
per conflict; not when the only neighbour is the leader the host already follows in its
lane (the ACC of every maneuver keeps that gap, with more authority than planning).

The search is :func:`plan_yield`, a pure function.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from carma.guidance.plugins import (
    AlertLevel,
    Dimension,
    InstructionAction,
    InstructionType,
    LongitudinalManeuver,
    PlanResponse,
    PluginError,
    PluginServices,
    SlowDown,
    SteadySpeed,
    StrategicPlugin,
    Trajectory,
)

__all__ = ["YieldPlan", "plan_yield", "response_lag_s", "YieldPlugin"]

_SPEED_EPS_MPS = 1e-6


@dataclass(frozen=True, slots=True)
class YieldPlan:
    """The outcome of :func:`plan_yield`.

    ``decel_mps2`` is the (positive) deceleration to ``target_speed_mps``, reached at
    ``brake_end_m``; the target speed is held until ``hold_end_m``.  ``sufficient`` is
    False for a best-effort plan that does not keep the gap.
    """

    start_dist_m: float
    entry_speed_mps: float
    target_speed_mps: float
    decel_mps2: float
    brake_end_m: float
    hold_end_m: float
    sufficient: bool


def _host_position(t: float, t0: float, d0: float, v0: float, a: float, vt: float) -> float:
    """Host downtrack at ``t``: brake at ``a`` from ``v0`` to ``vt`` from ``(t0, d0)``, then hold
    (before ``t0`` the host holds ``v0``)."""
    dt = t - t0
    if dt < 0.0:
        return d0 + v0 * dt
    if a <= 0.0 or v0 <= vt:
        return d0 + v0 * dt
    t_brake = (v0 - vt) / a
    if dt <= t_brake:
        return d0 + v0 * dt - 0.5 * a * dt * dt
    return d0 + (v0 * v0 - vt * vt) / (2.0 * a) + vt * (dt - t_brake)


def _keeps_gap(t0: float, d0: float, v0: float, a: float, vt: float, t_c: float, d_c: float, v_o: float,
               t_until: float, gap_m: float) -> bool:
    """True when the host (braking at ``a`` from ``v0`` to ``vt`` from ``(t0, d0)``, then
    holding ``vt``) stays ``gap_m`` behind the other vehicle (at ``d_c`` at ``t_c``, moving
    at ``v_o``) over ``[t_c, t_until]``.

    Exact and O(1): the margin ``other - gap - host`` is convex while braking (host
    quadratic, other linear) and linear while holding, so its minimum over the interval
    is at an end, where the braking starts (before it the host holds ``v0``), at the
    switch from braking to holding, or at the braking vertex.
    """
    if t_until < t_c:
        return True
    times = [t_c, t_until, t0]
    if a > 0.0 and v0 > vt:
        t_switch = t0 + (v0 - vt) / a
        times.append(t_switch)
        times.append(t0 + (v0 - v_o) / a)  # where host and other speeds are equal while braking
    for t in times:
        if t_c <= t <= t_until:
            other = d_c + v_o * (t - t_c)
            if _host_position(t, t0, d0, v0, a, vt) > other - gap_m + 1e-9:
                return False
    return True


def plan_yield(start_dist_m: float, start_time_s: float, entry_speed_mps: float,
               conflict_downtrack_m: float, conflict_time_s: float, conflict_end_time_s: float,
               other_speed_mps: float, max_decel_mps2: float, gap_m: float = 10.0,
               speed_step_mps: float = 0.5, response_lag_s: float = 0.0) -> YieldPlan:
    """Slow-down that keeps ``gap_m`` behind a vehicle at ``conflict_downtrack_m`` at ``conflict_time_s``.

    The other vehicle is modelled as moving at ``other_speed_mps`` from the conflict
    point on.  The host is commanded to brake from ``start_dist_m`` at ``start_time_s``
    but, with an actuator lag, keeps ``entry_speed_mps`` for ``response_lag_s`` before the
    deceleration takes effect (a first-order lag delays the speed profile by about its
    time constant).  Candidate target speeds run from ``min(entry, other)`` down to 0 in
    ``speed_step_mps``; for each, the gentlest deceleration up to ``max_decel_mps2`` that
    keeps the gap until ``conflict_end_time_s`` (and until the host has settled) is found
    by bisection.  The first (fastest) feasible target wins; if none is, the best effort
    is braking at ``max_decel_mps2`` to a stop.
    """
    for name, value in (("start_dist_m", start_dist_m), ("start_time_s", start_time_s),
                        ("entry_speed_mps", entry_speed_mps), ("conflict_downtrack_m", conflict_downtrack_m),
                        ("conflict_time_s", conflict_time_s), ("conflict_end_time_s", conflict_end_time_s),
                        ("other_speed_mps", other_speed_mps), ("max_decel_mps2", max_decel_mps2), ("gap_m", gap_m),
                        ("response_lag_s", response_lag_s)):
        if not math.isfinite(value):
            raise PluginError(f"plan_yield: {name} must be finite, got {value!r}")
    if max_decel_mps2 <= 0.0 or speed_step_mps <= 0.0:
        raise PluginError("plan_yield: max_decel_mps2 and speed_step_mps must be > 0")
    if response_lag_s < 0.0:
        raise PluginError(f"plan_yield: response_lag_s must be >= 0, got {response_lag_s!r}")
    v0 = max(entry_speed_mps, 0.0)
    v_o = max(other_speed_mps, 0.0)
    t_c = max(conflict_time_s, start_time_s)
    # where and when the braking takes effect (the commanded start plus the lag)
    t_eff = start_time_s + response_lag_s
    d_eff = start_dist_m + v0 * response_lag_s

    def until(a: float, vt: float) -> float:
        settle = t_eff + ((v0 - vt) / a if a > 0 else 0.0)
        return max(conflict_end_time_s, settle, t_c)

    def feasible(a: float, vt: float) -> bool:
        return _keeps_gap(t_eff, d_eff, v0, a, vt, t_c, conflict_downtrack_m, v_o, until(a, vt), gap_m)

    def make(a: float, vt: float, ok: bool) -> YieldPlan:
        brake_end = start_dist_m + ((v0 * v0 - vt * vt) / (2.0 * a) if a > 0 and v0 > vt else 0.0)
        hold_end = _host_position(until(a, vt), t_eff, d_eff, v0, a, vt)
        return YieldPlan(start_dist_m, v0, vt, a if v0 > vt else 0.0, brake_end, max(hold_end, brake_end), ok)

    top = min(v0, v_o)
    if feasible(0.0, v0) and top >= v0 - _SPEED_EPS_MPS:
        return make(0.0, v0, True)
    candidates = [top - k * speed_step_mps for k in range(int(top / speed_step_mps) + 1)] + [0.0]
    for vt in candidates:
        vt = max(vt, 0.0)
        if vt >= v0 - _SPEED_EPS_MPS:
            if feasible(0.0, v0):
                return make(0.0, v0, True)
            continue
        if not feasible(max_decel_mps2, vt):
            continue
        lo, hi = 0.0, max_decel_mps2
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if feasible(mid, vt):
                hi = mid
            else:
                lo = mid
        return make(hi, vt, True)
    return make(max_decel_mps2, 0.0, False)


def _field(obj: Any, name: str) -> float:
    value = getattr(obj, name)
    return float(value)


def _ids(conflict: Any) -> tuple[str, ...]:
    return tuple(sorted(getattr(conflict, "vehicle_ids", ()) or ()))


def _from_behind(conflict: Any) -> bool:
    """A conflict whose every neighbour is behind the host where they meet (a follower)."""
    return bool(getattr(conflict, "from_behind", False))


def response_lag_s(limits: Any) -> float:
    """The host's actuator response lag from the planner's limits (VehicleLimits validates it)."""
    return float(limits.actuator_lag_s)


class YieldPlugin(StrategicPlugin):
    """Plans a slow-down around conflicts reported by the conflict detector.

    Parameters: ``gap_m`` (10.0) distance to keep behind the other vehicle;
    ``register_as_conflict_handler`` (True) whether to take the detector's handler slot
    on ``initialize``; ``replan_time_tolerance_s`` (0.5) how much earlier than planned
    for a known conflict must start to ask for an immediate replan.  The plug-in is
    available while it holds unexpired conflicts.
    """

    name = "Yield"
    version = "1.0.0"
    description = "Slows down to avoid conflicts with neighbours' planned paths."

    @dataclass(frozen=True)
    class Params:
        """Yield's parameters (``guidance.plugin_params.Yield``)."""

        #: Distance to keep behind the other vehicle [m].
        gap_m: float = field(default=10.0, metadata={"min": 0.0, "unit": "m"})
        #: Take the conflict detector's handler slot on ``initialize``.
        register_as_conflict_handler: bool = True
        #: How much earlier than planned a known conflict must start to ask for an immediate replan [s].
        replan_time_tolerance_s: float = field(default=0.5, metadata={"min": 0.0, "unit": "s"})

    def __init__(self, services: PluginServices) -> None:
        super().__init__(services)
        params = self.params
        self._gap_m = params.gap_m
        self._replan_tolerance_s = params.replan_time_tolerance_s
        self._planned_for: dict[tuple[str, ...], float] = {}
        self._register = params.register_as_conflict_handler
        self._conflicts: list[Any] = []
        self._alerted_for: set[tuple[str, ...]] = set()  # conflicts (by neighbours) already alerted
        self.last_plan: YieldPlan | None = None

    # -- lifecycle ------------------------------------------------------------------
    def initialize(self) -> None:
        detector = self.services.conflict_detector
        if self._register and detector is not None:
            detector.register_handler(self.on_conflicts)

    def loop(self) -> None:
        self._drop_expired()
        self.set_available(bool(self._conflicts))

    def terminate(self) -> None:
        detector = self.services.conflict_detector
        if self._register and detector is not None:
            detector.register_handler(None)

    # -- conflict handler -----------------------------------------------------------
    def on_conflicts(self, conflicts: Sequence[Any]) -> None:
        """Conflict-detector callback: remember the conflicts (ConflictSpace-like objects).

        A conflict the current plan did not yield to -- new neighbours, or one that now
        starts more than ``replan_time_tolerance_s`` earlier than planned for -- asks
        guidance for an immediate replan; one already planned around does not (so the
        plan the host publishes after yielding does not trigger another replan).
        """
        self._conflicts = sorted((c for c in conflicts if not _from_behind(c)),
                                 key=lambda c: _field(c, "start_time_s"))
        self.set_available(bool(self._conflicts))
        news = [c for c in self._conflicts if self._is_new(c)]
        if news:
            first = news[0]
            ids = ", ".join(getattr(first, "vehicle_ids", ()) or ("unknown",))
            self.services.request_replan(f"conflict with {ids} at {_field(first, 'start_downtrack_m'):.0f} m")

    def _is_new(self, conflict: Any) -> bool:
        planned = self._planned_for.get(tuple(sorted(getattr(conflict, "vehicle_ids", ()) or ())))
        return planned is None or _field(conflict, "start_time_s") < planned - self._replan_tolerance_s

    @property
    def conflicts(self) -> tuple[Any, ...]:
        """The conflicts the plug-in currently yields to."""
        return tuple(self._conflicts)

    def _drop_expired(self) -> None:
        now = self.services.now()
        self._conflicts = [c for c in self._conflicts if _field(c, "end_time_s") >= now and not _from_behind(c)]
        # a take-over request is made once per conflict: forget those that are over
        self._alerted_for &= {_ids(c) for c in self._conflicts}

    # -- planning -------------------------------------------------------------------
    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        self._drop_expired()
        spans = trajectory.free_spans(Dimension.LONGITUDINAL)
        if not self._conflicts or not spans:
            return None
        start, span_end = spans[0]
        conflict = next((c for c in self._conflicts if _field(c, "start_downtrack_m") > start), None)
        if conflict is None:
            return None
        entry = expected_entry_speed_mps
        if start > trajectory.start_dist_m:
            planned = trajectory.planned_speed_at(start)
            entry = planned if planned is not None else entry
        now = self.services.now()
        vehicle = self.services.vehicle
        ahead_m = max(start - vehicle.downtrack_m, 0.0) if vehicle.valid else 0.0
        start_time = now + ahead_m / max(entry, 0.1)
        limits = self.services.maneuver_planner.limits
        plan = plan_yield(start, start_time, entry, _field(conflict, "start_downtrack_m"),
                          _field(conflict, "start_time_s"), _field(conflict, "end_time_s"),
                          _field(conflict, "other_speed_mps"), limits.max_decel_mps2, self._gap_m,
                          response_lag_s=response_lag_s(limits))
        self.last_plan = plan
        self._planned_for = {tuple(sorted(getattr(c, "vehicle_ids", ()) or ())): _field(c, "start_time_s")
                             for c in self._conflicts}
        if not plan.sufficient and not self._followed_by_acc(conflict):
            self._alert_insufficient(conflict, plan)
        response = None
        for maneuver in self._maneuvers(plan, span_end, limits.max_decel_mps2, limits.max_accel_mps2):
            trajectory.add_maneuver(maneuver)
        if plan.hold_end_m > span_end + 1e-6 and span_end >= trajectory.end_dist_m - 1e-6:
            response = PlanResponse(longer_trajectory_to_m=plan.hold_end_m)
        return response

    def _maneuvers(self, plan: YieldPlan, span_end: float, max_decel: float,
                   max_accel: float) -> list[LongitudinalManeuver]:
        maneuvers: list[LongitudinalManeuver] = []
        cursor, speed = plan.start_dist_m, plan.entry_speed_mps
        if plan.target_speed_mps < plan.entry_speed_mps - _SPEED_EPS_MPS and plan.brake_end_m > cursor + 0.05:
            end = min(plan.brake_end_m, span_end)
            reach = math.sqrt(max(speed**2 - 2.0 * plan.decel_mps2 * (end - cursor), 0.0))
            maneuvers.append(SlowDown(cursor, end, start_speed_mps=speed, end_speed_mps=reach,
                                      max_accel_mps2=max_decel, planner=self.name))
            cursor, speed = end, reach
        hold_end = min(plan.hold_end_m, span_end)
        if hold_end > cursor + 0.05 and speed > _SPEED_EPS_MPS:
            maneuvers.append(SteadySpeed(cursor, hold_end, start_speed_mps=speed, max_accel_mps2=max_accel,
                                         planner=self.name))
        return maneuvers

    def _followed_by_acc(self, conflict: Any) -> bool:
        """True when every neighbour of the conflict is the leader the host already follows in
        its lane: the ACC in every maneuver (and the forward-collision guard) keeps the gap to
        it with more authority than planning has, so no take-over is asked for."""
        leader = self.services.leader()
        if leader is None:
            return False
        names = {n for n in (getattr(leader, "static_id", ""), getattr(leader, "bsm_id", "")) if n}
        ahead = getattr(conflict, "ahead_vehicle_ids", None)
        ids = tuple(ahead) if ahead is not None else _ids(conflict)
        return bool(ids) and set(ids) <= names

    def _alert_insufficient(self, conflict: Any, plan: YieldPlan) -> None:
        key = _ids(conflict)
        if key in self._alerted_for:
            return
        self._alerted_for.add(key)
        ids = ", ".join(getattr(conflict, "vehicle_ids", ()) or ("unknown",))
        text = (f"Yield: cannot avoid the conflict with {ids} at {_field(conflict, 'start_downtrack_m'):.0f} m "
                f"within {self.services.maneuver_planner.limits.max_decel_mps2:.1f} m/s^2; braking at the limit, "
                f"driver take over if needed")
        self.services.alert(AlertLevel.WARNING, text)
        self.services.ui.instruct(text, InstructionType.ACK_REQUIRED, InstructionAction.TAKE_CONTROL)
        self.services.log.warning(text)
