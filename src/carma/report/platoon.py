"""Platoon metrics, measured from topics only (so they work on recordings too).

:class:`PlatoonMetrics` is a metric collector (``attach(ctx)`` / ``finish() -> dict``, the
:class:`carma.sim.runner.MetricCollector` protocol) over every CARMA vehicle's platooning
plug-in topics (``/<veh>/guidance/platooning/info`` and ``.../events``), its outbound
mobility messages, its guidance state, its ground truth (``/<veh>/sim/truth``) and
``/sim/events``.

``finish()`` returns ``{}`` when no platooning message came (a run without the plug-in:
the report then has no platoon keys at all), else ``{"platoons": [...], "vehicles":
{id: {...}}}``; :class:`carma.session.Session` puts the first under the report's top-level
``platoons`` and each vehicle's entry under ``vehicles[id]["platooning"]``.

One entry per platoon id that ever had two or more members:

- ``members``: the platoon as its leader saw it (the ``members`` of the leader's
  PlatooningInfo, leader first), one ``{t_s, members}`` entry per change; a final entry with
  no members marks the time the last vehicle stopped reporting the id (dissolved).
- ``formed_at_s``: the first time its membership reached ``max_size`` (the most members it
  ever had at once): the platoon is formed when everyone who is ever in it together is in it.
- Gaps are true bumper-to-bumper gaps (:mod:`carma.report.truth_track`) from each FOLLOWER
  to the member directly ahead of it in its own ``members`` list, at the stamp of its
  PlatooningInfo; the spacing error is that gap minus the info's ``desired_gap_m`` (the
  plug-in's r + h v).  Every FOLLOWER sample counts, ACC fallback included (a fallback shows).
- ``steady_window_s``: the 20 s before the disturbance when the platoon existed (two or more
  members) at the disturbance, cut to when it first had two members; otherwise the last
  half of the time it had two or more members.  ``time_gap_mean_s`` (true gap / the
  follower's true speed, samples above 1 m/s) and ``gap_error_rms_m`` are over it, all
  followers pooled (``gap_error_rms_by_position_m`` per follower position).  Beside them,
  the plug-in's own view from the info's ``actual_gap_m`` (its radar): ``measured_gap_error_rms_m``
  (measured gap - desired gap) and ``measured_gap_bias_m`` (mean measured - true gap; a
  perception bias shows here and not as control error).  Samples taken
  while the follower's guidance was not ENGAGED (a driver took over) still count, so that a
  run never looks better than it was, and are counted (``steady_samples_not_engaged``,
  ``disturbance_samples_not_engaged``).
- ``disturbance_window_s``: from the first ``speed_disturbance`` event of the run to the end
  of the run or the platoon's first membership change after it, whichever comes first (a
  member leaving opens gaps on purpose); ``max_spacing_error_m`` is the peak |spacing error|
  per follower position 1..n over it (``max_spacing_error_vehicles``: who was there at the
  peak; ``disturbance_vehicle``: the disturbed vehicle) and ``string_stable`` whether the last follower's peak
  is at most the first's (``None`` without a disturbance or with fewer than two followers).
- ``joins`` (``joined`` events), ``leaves`` (``left`` and ``platoon_lost``), ``handovers``
  (``promoted``: the vehicle took the lead from ``other``), ``members_lost`` (the leader
  dropped a silent member), ``negotiations`` (join requests to this platoon's leader by
  outcome, and the leader's answers), ``fallback_time_s`` (per member, time in ACC
  fallback while in this platoon) and ``messages_per_s`` (per member, its whole run's rate).

Per vehicle: ``time_in_state_s``, ``active_s`` (not STANDBY), ``final_state``,
``final_platoon_id``, ``fallback_time_s``, ``messages_sent`` and ``messages_per_s``
(outbound Carma/Platooning operations and requests, plus responses to platooning requests,
per second active) and ``events`` (counts by name).  A vehicle's state holds from one
PlatooningInfo to the next (the plug-in publishes on every change), the last to the end.
Times are seconds since ``time_origin_s`` (set by the session to the run's start).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import partial
from typing import Any, NamedTuple

from carma import msgs
from carma.core.node import Node
from carma.msgs import carma_msgs, topics
from carma.report.truth_track import TruthTrack, true_gap_m

__all__ = ["PLATOONING_STRATEGY", "STATE_NAMES", "STEADY_BEFORE_DISTURBANCE_S", "PlatoonMetrics"]

PLATOONING_STRATEGY = "Carma/Platooning"
#: PlatooningInfo state -> the name the report uses.
STATE_NAMES = {carma_msgs.PlatooningInfo.STANDBY: "standby", carma_msgs.PlatooningInfo.LEADER: "leader",
               carma_msgs.PlatooningInfo.LEADER_WAITING: "leader_waiting",
               carma_msgs.PlatooningInfo.CANDIDATE_FOLLOWER: "candidate_follower",
               carma_msgs.PlatooningInfo.FOLLOWER: "follower"}
_R = carma_msgs.MobilityRequest
#: Plan types of platooning requests (a response carries the plan type it answers).
PLATOON_PLAN_TYPES = frozenset({_R.PLAN_JOIN_PLATOON_AT_REAR, _R.PLAN_PLATOON_FOLLOWER_JOIN,
                                _R.PLAN_JOIN_PLATOON_FROM_FRONT, _R.PLAN_PLATOON_FRONT_JOIN,
                                _R.PLAN_PLATOON_CUT_IN_JOIN, _R.PLAN_PLATOON_DEPARTURE, _R.PLAN_DELETE_MEMBER})
STEADY_BEFORE_DISTURBANCE_S = 20.0
MIN_SPEED_FOR_TIME_GAP_MPS = 1.0
LEAVE_ATTRIBUTION_S = 2.0  # a `left` counts for the platoon the vehicle reported this recently
MAX_PENDING = 500  # gap samples waiting for truth that brackets them
PENDING_WAIT_S = 2.0  # a gap sample waits this long (in truth time) for the truth around it
MAX_LISTED = 50
#: Joiner-side negotiation events, counted for the platoon of the leader asked (other_id).
_JOINER_SIDE = {"join_requested": "requests", "join_accepted": "accepted", "join_rejected": "rejected",
                "join_timed_out": "timed_out", "join_failed": "join_failed"}
#: Leader-side events, counted for the leader's own platoon.
_LEADER_SIDE = {"joiner_accepted": "answers_accepted", "joiner_rejected": "answers_rejected",
                "joiner_arrived": "joiner_arrived", "joiner_wait_ended": "joiner_wait_ended"}


@dataclass(slots=True)
class _Pending:
    t: float
    follower: str
    predecessor: str
    platoon_id: str
    position: int
    desired_m: float
    measured_m: float  # the plug-in's own gap (its radar), NaN when it had none
    engaged: bool | None  # the follower's guidance was ENGAGED (None: no GuidanceState heard)


class _Sample(NamedTuple):
    """One FOLLOWER's gap at the stamp of one of its PlatooningInfo messages."""

    t: float
    position: int
    vehicle: str
    gap_m: float  # true, bumper to bumper
    error_m: float  # true gap - desired gap
    speed_mps: float  # true speed of the follower
    measured_bias_m: float  # the plug-in's gap - true gap (NaN without one)
    measured_error_m: float  # the plug-in's gap - desired gap (NaN without one)
    engaged: bool | None


@dataclass
class _Platoon:
    platoon_id: str
    changes: list[tuple[float, tuple[str, ...]]] = field(default_factory=list)
    reporters: set[str] = field(default_factory=set)
    joins: list[dict] = field(default_factory=list)
    leaves: list[dict] = field(default_factory=list)
    handovers: list[dict] = field(default_factory=list)
    members_lost: list[dict] = field(default_factory=list)
    negotiations: dict[str, int] = field(default_factory=dict)
    fallback_s: dict[str, float] = field(default_factory=dict)
    samples: list[_Sample] = field(default_factory=list)

    def count(self, key: str) -> None:
        self.negotiations[key] = self.negotiations.get(key, 0) + 1


@dataclass
class _Vehicle:
    state: int | None = None
    platoon_id: str = ""
    fallback: bool = False
    last_info_t: float | None = None
    time_in_state: dict[str, float] = field(default_factory=dict)
    fallback_s: float = 0.0
    group_platoon: str = ""  # the last platoon id it reported with two or more members
    group_t: float = -math.inf
    sent: int = 0
    platoon_requests_in: set[str] = field(default_factory=set)  # plan ids of platooning requests heard
    events: dict[str, int] = field(default_factory=dict)
    engaged: bool | None = None  # guidance ENGAGED, from GuidanceState (None until one is heard)


class _PlatoonMetricsNode(Node):
    """Subscribes every CARMA vehicle's platooning topics and truth; owned by :class:`PlatoonMetrics`."""

    def on_configure(self) -> None:
        owner: PlatoonMetrics = self.params["owner"]
        for v in owner.vehicle_ids:
            for spec, callback in ((topics.SIM_TRUTH, owner.on_truth),
                                   (topics.PLATOONING_INFO, owner.on_info),
                                   (topics.PLATOONING_EVENTS, owner.on_event),
                                   (topics.MOBILITY_OPERATION_OUTBOUND, owner.on_operation_out),
                                   (topics.MOBILITY_REQUEST_OUTBOUND, owner.on_request_out),
                                   (topics.MOBILITY_REQUEST_INBOUND, owner.on_request_in),
                                   (topics.MOBILITY_RESPONSE_OUTBOUND, owner.on_response_out),
                                   (topics.GUIDANCE_STATE, owner.on_guidance_state)):
                self.create_subscription(spec.msg_type, spec.under(v), partial(callback, v))
        self.create_subscription(topics.SIM_EVENTS.msg_type, topics.SIM_EVENTS.name, owner.on_sim_event)


def _rnd(value: float | None, digits: int = 4) -> float | None:
    return None if value is None or not math.isfinite(value) else round(value, digits)


class PlatoonMetrics:
    """Platoon metrics of the CARMA vehicles ``vehicle_ids`` (see the module docstring).

    ``lengths_m`` (vehicle id -> length [m], e.g. from the vehicle characteristics) is used
    when a truth message carries no length."""

    name = "platoons"

    def __init__(self, vehicle_ids: Iterable[str], lengths_m: dict[str, float] | None = None) -> None:
        self.vehicle_ids = list(vehicle_ids)
        if len(set(self.vehicle_ids)) != len(self.vehicle_ids):
            raise ValueError(f"platoon metrics: vehicle ids repeat: {self.vehicle_ids}")
        lengths = dict(lengths_m or {})
        self.tracks = {v: TruthTrack(v, default_length_m=lengths.get(v)) for v in self.vehicle_ids}
        self.vehicles = {v: _Vehicle() for v in self.vehicle_ids}
        self.platoons: dict[str, _Platoon] = {}
        self.disturbance: tuple[float, str] | None = None  # (time, vehicle) of the first one
        self.time_origin_s = 0.0
        self._pending: list[_Pending] = []
        self._newest_truth_s = -math.inf
        self._seen = False  # any platooning message at all
        self._ctx: Any = None

    def attach(self, ctx: Any) -> None:
        self._ctx = ctx
        ctx.add_node(_PlatoonMetricsNode, "platoons", "/report", {"owner": self})

    def _platoon(self, platoon_id: str) -> _Platoon:
        p = self.platoons.get(platoon_id)
        if p is None:
            p = self.platoons[platoon_id] = _Platoon(platoon_id)
        return p

    def _rel(self, t: float) -> float:
        return round(t - self.time_origin_s, 3)

    # ------------------------------------------------------------------ inputs
    def on_truth(self, vehicle_id: str, msg: Any) -> None:
        track = self.tracks[vehicle_id]
        track.add(msg)
        self._newest_truth_s = max(self._newest_truth_s, track.latest_s)
        if self._pending:
            self._resolve(final=False)

    def on_sim_event(self, msg: Any) -> None:
        if self.disturbance is None and (msg.kind == carma_msgs.SimEvent.SPEED_DISTURBANCE
                                         or msg.kind_name == "speed_disturbance"):
            self.disturbance = (msgs.to_seconds(msg.header.stamp), ", ".join(msg.vehicle_ids))

    def on_info(self, vehicle_id: str, msg: Any) -> None:
        self._seen = True
        t = msgs.to_seconds(msg.header.stamp)
        v = self.vehicles[vehicle_id]
        if v.last_info_t is not None and t > v.last_info_t:
            self._accrue(vehicle_id, v, t - v.last_info_t)
        v.last_info_t = t if v.last_info_t is None else max(t, v.last_info_t)
        state, platoon_id = int(msg.state), msg.platoon_id
        if platoon_id != v.platoon_id and v.platoon_id in self.platoons:
            self._stop_reporting(vehicle_id, v.platoon_id, t)
        v.state, v.platoon_id, v.fallback = state, platoon_id, bool(msg.fallback)
        if not platoon_id:
            return
        p = self._platoon(platoon_id)
        p.reporters.add(vehicle_id)
        members = tuple(msg.members) or (vehicle_id,)
        if len(members) >= 2 and state != carma_msgs.PlatooningInfo.CANDIDATE_FOLLOWER:
            v.group_platoon, v.group_t = platoon_id, t
        position = int(msg.host_position)
        leading = position == 0 and members[0] == vehicle_id and state in (
            carma_msgs.PlatooningInfo.LEADER, carma_msgs.PlatooningInfo.LEADER_WAITING)
        if leading and (not p.changes or p.changes[-1][1] != members):  # the leader's view is the membership
            p.changes.append((t, members))
        if (state == carma_msgs.PlatooningInfo.FOLLOWER and 1 <= position < len(members)
                and math.isfinite(msg.desired_gap_m)):
            predecessor = members[position - 1]
            if predecessor in self.tracks and predecessor != vehicle_id:
                self._pending.append(_Pending(t, vehicle_id, predecessor, platoon_id, position,
                                              float(msg.desired_gap_m), float(msg.actual_gap_m), v.engaged))
                if len(self._pending) > MAX_PENDING:
                    del self._pending[0]
                self._resolve(final=False)

    def _accrue(self, vehicle_id: str, v: _Vehicle, dt: float) -> None:
        """The time since the vehicle's previous info, in the state (and fallback) it reported."""
        if v.state is None:
            return
        name = STATE_NAMES.get(v.state, str(v.state))
        v.time_in_state[name] = v.time_in_state.get(name, 0.0) + dt
        if v.fallback:
            v.fallback_s += dt
            if v.platoon_id:
                p = self._platoon(v.platoon_id)
                p.fallback_s[vehicle_id] = p.fallback_s.get(vehicle_id, 0.0) + dt

    def _stop_reporting(self, vehicle_id: str, platoon_id: str, t: float) -> None:
        """The vehicle no longer reports ``platoon_id``; when nobody does, the platoon ended."""
        p = self.platoons[platoon_id]
        p.reporters.discard(vehicle_id)
        if not p.reporters and p.changes and p.changes[-1][1]:
            p.changes.append((t, ()))

    def on_event(self, vehicle_id: str, msg: Any) -> None:
        self._seen = True
        t, name, other = msgs.to_seconds(msg.header.stamp), msg.event, msg.other_id
        v = self.vehicles[vehicle_id]
        v.events[name] = v.events.get(name, 0) + 1
        entry = {"t_s": self._rel(t), "vehicle": vehicle_id, "other": other}
        if name in _JOINER_SIDE:
            asked = self.vehicles.get(other)
            if asked is not None and asked.platoon_id:
                self._platoon(asked.platoon_id).count(_JOINER_SIDE[name])
        elif name == "joined" and msg.platoon_id:
            p = self._platoon(msg.platoon_id)
            entry["other"] = other or _leader_other_than(p, vehicle_id)  # the leader of the platoon joined
            p.joins.append(entry)
        elif name in _LEADER_SIDE and msg.platoon_id:
            self._platoon(msg.platoon_id).count(_LEADER_SIDE[name])
        elif name in ("left", "platoon_lost"):
            if v.group_platoon and t - v.group_t <= LEAVE_ATTRIBUTION_S:
                self._platoon(v.group_platoon).leaves.append(dict(entry, event=name))
        elif name == "promoted":
            platoon_id = msg.platoon_id or v.group_platoon
            if platoon_id:
                p = self._platoon(platoon_id)
                entry["other"] = other or _leader_other_than(p, vehicle_id)  # the leader it took over from
                p.handovers.append(entry)
        elif name == "member_lost" and msg.platoon_id:
            p = self._platoon(msg.platoon_id)
            if p.changes and p.changes[-1][1][:1] == (vehicle_id,):  # the leader's word, not every member's
                p.members_lost.append({"t_s": self._rel(t), "vehicle": other, "other": vehicle_id})

    def on_guidance_state(self, vehicle_id: str, msg: Any) -> None:
        self.vehicles[vehicle_id].engaged = msg.state_name == "ENGAGED"

    def on_operation_out(self, vehicle_id: str, msg: Any) -> None:
        if msg.strategy == PLATOONING_STRATEGY:
            self.vehicles[vehicle_id].sent += 1

    def on_request_out(self, vehicle_id: str, msg: Any) -> None:
        if msg.strategy == PLATOONING_STRATEGY:
            self.vehicles[vehicle_id].sent += 1

    def on_request_in(self, vehicle_id: str, msg: Any) -> None:
        if msg.strategy == PLATOONING_STRATEGY:
            heard = self.vehicles[vehicle_id].platoon_requests_in
            heard.add(msg.m_header.plan_id)
            if len(heard) > 1000:
                heard.clear()  # bounded; a response follows its request within seconds

    def on_response_out(self, vehicle_id: str, msg: Any) -> None:
        v = self.vehicles[vehicle_id]
        if msg.m_header.plan_id in v.platoon_requests_in or int(msg.plan_type) in PLATOON_PLAN_TYPES:
            v.sent += 1

    # ------------------------------------------------------------------ gap samples
    def _resolve(self, final: bool) -> None:
        """Measure the pending samples whose time both vehicles' truth now covers (at the end
        of the run, also those just past the newest truth, within one step)."""
        keep = []
        for s in self._pending:
            a, b = self.tracks[s.follower], self.tracks[s.predecessor]
            if not final and any(track.latest_s is None or track.latest_s < s.t - 1e-6 for track in (a, b)):
                if s.t >= self._newest_truth_s - PENDING_WAIT_S:
                    keep.append(s)  # the truth for this time has not come yet
                continue  # else that vehicle's truth stopped (it left the world): no sample
            fa, fb = a.at(s.t), b.at(s.t)
            if final:
                fa = fa if fa is not None else _latest_within(a, s.t)
                fb = fb if fb is not None else _latest_within(b, s.t)
            if fa is not None and fb is not None:  # else a gap in the truth: no sample
                gap = true_gap_m(fa, fb)
                self._platoon(s.platoon_id).samples.append(_Sample(
                    s.t, s.position, s.follower, gap, gap - s.desired_m, fa.speed_mps, s.measured_m - gap,
                    s.measured_m - s.desired_m, s.engaged))
        self._pending = keep

    # ------------------------------------------------------------------ output
    @staticmethod
    def merge_into(report: dict[str, Any], section: dict[str, Any]) -> None:
        """Put a :meth:`finish` result into a scenario report: ``report["platoons"]`` and
        ``report["vehicles"][id]["platooning"]``; nothing when ``section`` is empty."""
        if not section:
            return
        report["platoons"] = section["platoons"]
        for vehicle_id, summary in section["vehicles"].items():
            report.setdefault("vehicles", {}).setdefault(vehicle_id, {})["platooning"] = summary

    def finish(self) -> dict[str, Any]:
        """The platoon section (see the module docstring); ``{}`` when no platooning data came."""
        if not self._seen:
            return {}
        self._resolve(final=True)
        end = self._end_time()
        vehicles = {vid: self._vehicle_summary(vid, v, end) for vid, v in self.vehicles.items()
                    if v.state is not None or v.events}
        rates = {vid: s["messages_per_s"] for vid, s in vehicles.items()}
        platoons = [self._platoon_summary(p, end, rates) for p in self.platoons.values()
                    if max((len(m) for _, m in p.changes), default=0) >= 2]
        platoons.sort(key=lambda entry: (entry["members"][0]["t_s"], entry["platoon_id"]))
        return {"platoons": platoons, "vehicles": vehicles}

    def _end_time(self) -> float:
        latest = [v.last_info_t for v in self.vehicles.values() if v.last_info_t is not None]
        now = self._ctx.now() if self._ctx is not None else -math.inf
        return max([now, *latest])

    def _vehicle_summary(self, vehicle_id: str, v: _Vehicle, end: float) -> dict[str, Any]:
        times = dict(v.time_in_state)
        fallback = v.fallback_s
        if v.state is not None and v.last_info_t is not None and end > v.last_info_t:
            name = STATE_NAMES.get(v.state, str(v.state))
            times[name] = times.get(name, 0.0) + end - v.last_info_t
            fallback += (end - v.last_info_t) if v.fallback else 0.0
        active = sum(s for name, s in times.items() if name != "standby")
        return {
            "time_in_state_s": {name: round(times[name], 3) for name in STATE_NAMES.values() if name in times},
            "active_s": round(active, 3),
            "final_state": STATE_NAMES.get(v.state, "") if v.state is not None else "",
            "final_platoon_id": v.platoon_id,
            "fallback_time_s": round(fallback, 3),
            "messages_sent": v.sent,
            "messages_per_s": _rnd(v.sent / active if active > 0 else None, 2),
            "events": dict(sorted(v.events.items())),
        }

    def _platoon_summary(self, p: _Platoon, end: float, rates: dict[str, float | None]) -> dict[str, Any]:
        sizes = [len(m) for _, m in p.changes]
        max_size = max(sizes)
        formed = next(t for t, m in p.changes if len(m) == max_size)
        start = next(t for t, m in p.changes if len(m) >= 2)
        # the end of its existence: when it last dropped below two members, else the run's end
        last = max(i for i, n in enumerate(sizes) if n >= 2)
        stop = p.changes[last + 1][0] if last + 1 < len(p.changes) else end
        steady, disturbed = self._windows(p, start, stop, end)
        in_steady = [s for s in p.samples if steady[0] <= s.t <= steady[1]]
        by_position: dict[int, list[float]] = {}
        for s in in_steady:
            by_position.setdefault(s.position, []).append(s.error_m)
        gaps = [s.gap_m / s.speed_mps for s in in_steady if s.speed_mps > MIN_SPEED_FOR_TIME_GAP_MPS]
        measured = [s for s in in_steady if math.isfinite(s.measured_error_m)]
        out: dict[str, Any] = {
            "platoon_id": p.platoon_id,
            "members": [{"t_s": self._rel(t), "members": list(m)} for t, m in p.changes[:MAX_LISTED]],
            "formed_at_s": self._rel(formed),
            "max_size": max_size,
            "steady_window_s": [self._rel(steady[0]), self._rel(steady[1])],
            "steady_samples": len(in_steady),
            "steady_samples_not_engaged": sum(1 for s in in_steady if s.engaged is False),
            "time_gap_mean_s": _rnd(sum(gaps) / len(gaps) if gaps else None),
            "gap_error_rms_m": _rnd(_rms([s.error_m for s in in_steady])),
            "gap_error_rms_by_position_m": [_rnd(_rms(by_position.get(k, [])))
                                            for k in range(1, max(by_position, default=0) + 1)],
            # the plug-in's own view (its radar gap, PlatooningInfo.actual_gap_m): control error
            # as it saw it, and how far its gap was from the truth
            "measured_gap_error_rms_m": _rnd(_rms([s.measured_error_m for s in measured])),
            "measured_gap_bias_m": _rnd(sum(s.measured_bias_m for s in measured) / len(measured)
                                        if measured else None),
        }
        out.update(self._disturbance_summary(p, disturbed))
        members = sorted({v for _, m in p.changes for v in m})
        out.update({
            "joins": p.joins[:MAX_LISTED], "leaves": p.leaves[:MAX_LISTED],
            "handovers": p.handovers[:MAX_LISTED], "members_lost": p.members_lost[:MAX_LISTED],
            "negotiations": {key: p.negotiations.get(key, 0) for key in
                             (*_JOINER_SIDE.values(), *_LEADER_SIDE.values())},
            "fallback_time_s": {v: round(p.fallback_s.get(v, 0.0), 3) for v in members},
            "messages_per_s": {v: rates.get(v) for v in members},
        })
        return out

    def _windows(self, p: _Platoon, start: float, stop: float, end: float
                 ) -> tuple[tuple[float, float], tuple[float, float] | None]:
        """(steady-state window, disturbance window or None) of one platoon."""
        if self.disturbance is not None:
            t_d = self.disturbance[0]
            at_disturbance = [m for t, m in p.changes if t <= t_d + 1e-9]
            if at_disturbance and len(at_disturbance[-1]) >= 2:
                later = [t for t, _ in p.changes if t > t_d + 1e-9]
                return ((max(t_d - STEADY_BEFORE_DISTURBANCE_S, start), t_d),
                        (t_d, min([end, *later[:1]])))
        return (start + 0.5 * (stop - start), stop), None

    def _disturbance_summary(self, p: _Platoon, window: tuple[float, float] | None) -> dict[str, Any]:
        if window is None:
            return {"disturbance_window_s": None, "disturbance_vehicle": None, "max_spacing_error_m": None,
                    "max_spacing_error_vehicles": None, "string_stable": None, "disturbance_samples_not_engaged": 0}
        peaks: dict[int, tuple[float, str]] = {}
        not_engaged = 0
        for s in p.samples:
            if not window[0] <= s.t <= window[1]:
                continue
            not_engaged += s.engaged is False
            if abs(s.error_m) > peaks.get(s.position, (-1.0, ""))[0]:
                peaks[s.position] = (abs(s.error_m), s.vehicle)
        n = max(peaks, default=0)
        values = [peaks[k][0] if k in peaks else None for k in range(1, n + 1)]
        stable = None
        if n >= 2 and values[0] is not None:
            stable = values[-1] <= values[0]
        return {"disturbance_window_s": [self._rel(window[0]), self._rel(window[1])],
                "disturbance_vehicle": self.disturbance[1] if self.disturbance else None,
                "max_spacing_error_m": [_rnd(x) for x in values],
                "max_spacing_error_vehicles": [peaks[k][1] if k in peaks else None for k in range(1, n + 1)],
                "string_stable": stable, "disturbance_samples_not_engaged": not_engaged}


def _leader_other_than(p: _Platoon, vehicle_id: str) -> str:
    """The platoon's latest leader (as its membership shows) that is not ``vehicle_id``."""
    return next((m[0] for _, m in reversed(p.changes) if m and m[0] != vehicle_id), "")


def _latest_within(track: TruthTrack, t: float, step_s: float = 0.15) -> Any:
    """The newest truth of ``track`` when ``t`` is at most one step after it (end of a run)."""
    latest = track.latest_s
    return track.at(latest) if latest is not None and 0.0 <= t - latest <= step_s else None


def _rms(values: list[float]) -> float | None:
    return math.sqrt(sum(x * x for x in values) / len(values)) if values else None
