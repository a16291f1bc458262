"""The ramp meter's logic, free of transport: sessions, the approach and hold, the release.

:class:`RampMeter` is what the RSU node (:mod:`.node`) runs every control tick.  It meters
one vehicle at a time through three states (CARMA v2):

``STANDBY``
    no vehicle; the node broadcasts INFO.  A ``MERGE`` request from a vehicle within
    ``accept_range_m`` of the meter opens a session (the node ACKs it); otherwise, or while
    another vehicle is metered, the request is NACKed.
``HOLDING``
    the RSU brings the vehicle to about ``hold_speed_mps`` at the meter (a speed command
    that a ``approach_decel_mps2`` deceleration can follow), then holds it there (speed 0)
    until the release.  From the moment the vehicle is within ``radius_m`` of the meter,
    every tick it asks: if released *now*, when would the vehicle reach
    the merge point?  ``arrival = now + comms_lag_s + response_lag_s + travel_time`` (:func:`travel_time_s`:
    from the vehicle's last STATUS, accelerating at ``min(MAX_ACCEL, release_accel_mps2)``
    to the merge speed, within the ramp's speed limit).  It releases when that arrival is
    a safe one (:meth:`RampMeter.gap_is_safe`; also for an arrival ``arrival_slack_s`` later and
``arrival_slack_mps`` slower, the vehicle may not quite follow) and, when a platoon is passing, inside
    ``[platoon ETA, ETA + arrival_window_s]``.
``COMMANDING``
    released: the RSU commands the merge speed and the acceleration to reach it with until
    the vehicle reports that it left the ramp lane (merged) or passed the end of the merge
    zone.

Every state but STANDBY sends COMMAND at 10 Hz.  A NACK, or no STATUS for ``timeout_s``
(10 s), returns the meter to STANDBY (the vehicle does the same on its side when the
COMMANDs stop).

The gap.  The platoon ETA is when the slot ``join_gap`` behind the platoon's rear reaches
the merge point (rear position and speed from the BSM of the rear vehicle the leader's
INFO names, else from the INFO itself, ``DTD - LENGTH``), with ``join_gap = min_gap_m + join_time_gap_s * speed``.  Without a
platoon to join, any arrival for which every known mainline vehicle keeps its distance is
taken: from the arrival until the lane change is done (``driver_lag_s + lane_change_s``),
the merging vehicle (at the merge speed from the merge point) and each mainline vehicle (at
constant speed) keep ``min_gap_m + time_gap_s * v`` of the one behind, bumper to bumper,
and the new follower, modelled as an IDM driver, need not brake harder than
``follower_safe_decel_mps2`` (:meth:`RampMeter.gap_is_safe`).  Mainline vehicles come from the BSMs the RSU hears and from its
roadside detector (:mod:`.node`); a vehicle both report is counted twice at the same place,
which changes no gap.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

from carma.msgs.cooperative_merge import Command, MergeRequest, Status

__all__ = ["MainlineVehicle", "MeterConfig", "MeterState", "PlatoonRear", "RampMeter", "Session", "travel_time_s"]


class MeterState(enum.Enum):
    STANDBY = "standby"
    HOLDING = "holding"
    COMMANDING = "commanding"


@dataclass(frozen=True)
class MeterConfig:
    """The meter's geometry and timing (SI).  Distances along the ramp are from the meter."""

    merge_dist_m: float            # meter -> merge point
    merge_length_m: float          # merge point -> end of the acceleration lane
    radius_m: float = 5.0          # "at the meter"
    accept_range_m: float = 150.0  # MERGE requests accepted from this far from the meter
    hold_speed_mps: float = 2.2
    approach_decel_mps2: float = 1.5
    release_accel_mps2: float = 2.0
    max_merge_speed_mps: float = 29.0
    ramp_speed_limit_mps: float = math.inf
    ramp_limit_end_m: float = 0.0  # from the meter: where the ramp's speed limit ends
    driver_lag_s: float = 1.3
    comms_lag_s: float = 0.5
    response_lag_s: float = 0.8    # the vehicle's speed-control lag after a new command
    arrival_window_s: float = 1.0
    lane_change_s: float = 4.0
    min_gap_m: float = 5.0
    time_gap_s: float = 1.0
    join_time_gap_s: float = 1.0
    vehicle_length_m: float = 4.8
    timeout_s: float = 10.0
    max_platoon_wait_s: float = 60.0
    stale_track_s: float = 2.0
    arrival_slack_s: float = 1.0           # a gap must also suit an arrival this much later ...
    arrival_slack_mps: float = 2.0         # ... and this much slower
    follower_time_gap_s: float = 1.5       # the RSU's IDM model of a human follower
    follower_accel_mps2: float = 1.0
    follower_decel_mps2: float = 1.67
    follower_safe_decel_mps2: float = 2.0  # the most braking a merge may ask of the new follower
    follower_min_gap_m: float = 2.0


@dataclass(frozen=True)
class MainlineVehicle:
    """A vehicle in the lane the ramp merges into: front bumper downtrack (mainline metres)."""

    key: str
    downtrack_m: float
    speed_mps: float
    length_m: float
    stamp_s: float

    def at(self, t_s: float) -> float:
        return self.downtrack_m + self.speed_mps * (t_s - self.stamp_s)


@dataclass(frozen=True)
class PlatoonRear:
    """A platoon's rear (rear bumper, mainline metres) and speed, from its leader's INFO."""

    platoon_id: str
    rear_downtrack_m: float
    speed_mps: float
    size: int
    stamp_s: float

    def at(self, t_s: float) -> float:
        return self.rear_downtrack_m + self.speed_mps * (t_s - self.stamp_s)


@dataclass
class Session:
    """The vehicle being metered."""

    vehicle_id: str
    plan_id: str
    request: MergeRequest
    started_s: float
    last_heard_s: float
    status: Status | None = None
    status_s: float = 0.0
    released_s: float | None = None
    target_speed_mps: float = 0.0
    accel_mps2: float = 0.0
    platoon_id: str = ""
    eta_s: float | None = None
    planned_arrival_s: float | None = None


def travel_time_s(dist_m: float, speed_mps: float, accel_mps2: float, target_mps: float,
                  cap_until_m: float = 0.0, cap_mps: float = math.inf, step_s: float = 0.05,
                  max_s: float = 120.0) -> tuple[float, float]:
    """``(time, speed on arrival)`` to cover ``dist_m`` from ``speed_mps``: speed up (or down) at
    ``accel_mps2`` toward ``target_mps``, never above ``cap_mps`` for the first ``cap_until_m``."""
    if dist_m <= 0.0:
        return 0.0, speed_mps
    s, v, t = 0.0, max(speed_mps, 0.0), 0.0
    while s < dist_m and t < max_s:
        limit = min(target_mps, cap_mps) if s < cap_until_m else target_mps
        if v < limit:
            v_next = min(v + accel_mps2 * step_s, limit)
        else:
            v_next = max(v - accel_mps2 * step_s, limit)
        ds = 0.5 * (v + v_next) * step_s
        if s + ds >= dist_m and ds > 0.0:
            frac = (dist_m - s) / ds
            return t + frac * step_s, v + frac * (v_next - v)
        s, v, t = s + ds, v_next, t + step_s
    return (t if s >= dist_m else math.inf), v


@dataclass
class RampMeter:
    """See the module docstring.  ``merge_downtrack_m``: the merge point on the mainline."""

    config: MeterConfig
    merge_downtrack_m: float
    state: MeterState = MeterState.STANDBY
    session: Session | None = None
    #: ``(t_s, kind, vehicle, detail)`` of every session event (for the report and tests).
    events: list[tuple[float, str, str, str]] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=lambda: {"sessions": 0, "accepted": 0, "refused": 0,
                                                              "released": 0, "merged": 0, "timeouts": 0,
                                                              "nacks": 0})

    # ------------------------------------------------------------------ sessions
    def on_merge_request(self, vehicle_id: str, plan_id: str, request: MergeRequest, now: float) -> tuple[bool, str]:
        """Open a session for ``vehicle_id``; ``(accepted, why not)``."""
        s = self.session
        if s is not None and s.vehicle_id == vehicle_id:
            return True, ""  # a repeat of the request we accepted (its answer was lost)
        if s is not None:
            self.counts["refused"] += 1
            return False, f"metering {s.vehicle_id}"
        if request.dist_m > self.config.accept_range_m:
            self.counts["refused"] += 1
            return False, f"{request.dist_m:.1f} m from the meter (accepted within {self.config.accept_range_m:.0f} m)"
        if request.dist_m < -self.config.radius_m:
            self.counts["refused"] += 1
            return False, "past the meter"
        self.session = Session(vehicle_id, plan_id, request, now, now)
        self.state = MeterState.HOLDING
        self.counts["sessions"] += 1
        self.counts["accepted"] += 1
        self._event(now, "accepted", vehicle_id, f"{request.dist_m:.1f} m from the meter")
        return True, ""

    def on_status(self, vehicle_id: str, status: Status, now: float) -> None:
        s = self.session
        if s is None or s.vehicle_id != vehicle_id:
            return
        s.status, s.status_s, s.last_heard_s = status, now, now

    def on_nack(self, vehicle_id: str, now: float) -> None:
        """The vehicle refused (or cancelled) the session."""
        s = self.session
        if s is not None and s.vehicle_id == vehicle_id:
            self.counts["nacks"] += 1
            self._end(now, "nack", "the vehicle refused")

    def _end(self, now: float, kind: str, detail: str) -> None:
        s = self.session
        if s is not None:
            self._event(now, kind, s.vehicle_id, detail)
        self.session = None
        self.state = MeterState.STANDBY

    def _event(self, now: float, kind: str, vehicle: str, detail: str) -> None:
        self.events.append((now, kind, vehicle, detail))

    # ------------------------------------------------------------------ the control tick
    def step(self, now: float, mainline: list[MainlineVehicle], platoons: list[PlatoonRear]) -> Command | None:
        """Advance one tick; the COMMAND to send to the metered vehicle (None in STANDBY)."""
        s = self.session
        if s is None:
            return None
        cfg = self.config
        if now - s.last_heard_s > cfg.timeout_s:
            self.counts["timeouts"] += 1
            self._end(now, "timeout", f"no STATUS for {now - s.last_heard_s:.1f} s")
            return None
        st = s.status
        if st is None:  # accepted, no STATUS yet: slow toward the meter from where the request said
            return Command(self._approach_speed(s.request.dist_m), cfg.approach_decel_mps2, 0.0)
        if st.lane != 0:
            self.counts["merged"] += 1
            self._end(now, "merged", f"in lane {st.lane}")
            return None
        if st.merge_dist_m < -cfg.merge_length_m:
            self._end(now, "passed", "past the end of the merge zone in the ramp lane")
            return None
        if self.state is MeterState.HOLDING:
            # Released only from the meter (CARMA v2: brought to about hold_speed_mps there first).
            age = max(now - s.status_s, 0.0)
            at_meter = st.meter_dist_m - st.speed_mps * age <= cfg.radius_m
            if at_meter and self._try_release(now, s, st, mainline, platoons):
                self.state = MeterState.COMMANDING
                s.released_s = now
                self.counts["released"] += 1
                eta = "" if s.eta_s is None else f", platoon ETA {s.eta_s:.1f} s"
                self._event(now, "released", s.vehicle_id,
                            f"arrival {s.planned_arrival_s:.1f} s at {s.target_speed_mps:.1f} m/s{eta}")
            else:
                speed = 0.0 if st.meter_dist_m <= 0.0 else self._approach_speed(st.meter_dist_m)
                return Command(speed, cfg.approach_decel_mps2, 0.0)
        return Command(s.target_speed_mps, s.accel_mps2, 0.0)

    def _approach_speed(self, meter_dist_m: float) -> float:
        cfg = self.config
        return math.sqrt(cfg.hold_speed_mps**2 + 2.0 * cfg.approach_decel_mps2 * max(meter_dist_m, 0.0))

    def _try_release(self, now: float, s: Session, st: Status, mainline: list[MainlineVehicle],
                     platoons: list[PlatoonRear]) -> bool:
        cfg = self.config
        accel = min(s.request.max_accel_mps2, cfg.release_accel_mps2)
        # Where the vehicle is now: its STATUS moved on at its speed for the time since.
        age = max(now - s.status_s, 0.0)
        dist = st.merge_dist_m - st.speed_mps * age
        cap_until = max(cfg.ramp_limit_end_m - (cfg.merge_dist_m - dist), 0.0)
        fresh = [v for v in mainline if now - v.stamp_s <= cfg.stale_track_s]
        platoon = self._platoon_to_join(now, platoons)
        if platoon is not None:
            speed = min(platoon.speed_mps, cfg.max_merge_speed_mps)
        else:
            near = sorted(fresh, key=lambda v: abs(v.at(now) - self.merge_downtrack_m))[:4]
            speed = (min(sum(v.speed_mps for v in near) / len(near), cfg.max_merge_speed_mps) if near
                     else cfg.max_merge_speed_mps)
        speed = max(speed, cfg.hold_speed_mps)
        t, v_arr = travel_time_s(dist, st.speed_mps, accel, speed, cap_until, cfg.ramp_speed_limit_mps)
        if not math.isfinite(t):
            return False
        arrival = now + cfg.comms_lag_s + cfg.response_lag_s + t
        eta = None
        if platoon is not None:
            gap = cfg.min_gap_m + cfg.join_time_gap_s * platoon.speed_mps
            eta = now + (self.merge_downtrack_m - (platoon.at(now) - gap)) / max(platoon.speed_mps, 0.1)
            if arrival < eta:
                # Too early for the platoon's end: hold, unless it is still far upstream of the meter
                # (the vehicle then waits at the meter: never release before the ETA allows it).
                return False
            if arrival > eta + cfg.arrival_window_s:
                eta = None  # missed this platoon: any safe gap will do
        # Safe as planned, and still safe if the vehicle comes late and slow (it may not quite
        # follow the commanded acceleration, a command may be lost).
        if not (self.gap_is_safe(arrival, v_arr, fresh) and self.gap_is_safe(
                arrival + cfg.arrival_slack_s, max(v_arr - cfg.arrival_slack_mps, cfg.hold_speed_mps), fresh)):
            return False
        s.target_speed_mps = speed
        s.accel_mps2 = accel
        s.platoon_id = platoon.platoon_id if (platoon is not None and eta is not None) else ""
        s.eta_s = eta
        s.planned_arrival_s = arrival
        return True

    def _platoon_to_join(self, now: float, platoons: list[PlatoonRear]) -> PlatoonRear | None:
        """The platoon whose end the vehicle can still meet: its slot has not passed the merge
        point yet and reaches it within ``max_platoon_wait_s``."""
        cfg = self.config
        best: tuple[float, PlatoonRear] | None = None
        for p in platoons:
            if now - p.stamp_s > cfg.stale_track_s or p.speed_mps <= 0.5:
                continue
            gap = cfg.min_gap_m + cfg.join_time_gap_s * p.speed_mps
            wait = (self.merge_downtrack_m - (p.at(now) - gap)) / p.speed_mps
            if -cfg.arrival_window_s <= wait <= cfg.max_platoon_wait_s and (best is None or wait < best[0]):
                best = (wait, p)
        return None if best is None else best[1]

    def gap_is_safe(self, arrival_s: float, speed_mps: float, mainline: list[MainlineVehicle],
                    step_s: float = 0.25) -> bool:
        """True when every mainline vehicle keeps its distance while the merging vehicle, at
        the merge point at ``arrival_s`` and ``speed_mps``, waits for its driver and changes
        into their lane (from the arrival for ``driver_lag_s + lane_change_s``).

        Ahead of the merging vehicle, a vehicle must stay ``min_gap_m + time_gap_s * v`` away
        (plus what closing in on it at ``follower_decel_mps2`` takes).  Behind it, the new
        follower -- a human driver, modelled as IDM (``follower_*``) -- must not need to brake
        harder than ``follower_safe_decel_mps2``, and keep ``min_gap_m + time_gap_s * v``."""
        cfg = self.config
        n = math.ceil((cfg.driver_lag_s + cfg.lane_change_s) / step_s) + 1
        for v in mainline:
            for k in range(n):
                t = arrival_s + k * step_s
                host = self.merge_downtrack_m + speed_mps * (t - arrival_s)
                other = v.at(t)
                if other >= host:
                    closing = max(speed_mps - v.speed_mps, 0.0)
                    need = (cfg.min_gap_m + cfg.time_gap_s * speed_mps
                            + closing * closing / (2.0 * cfg.follower_decel_mps2))
                    if other - v.length_m - host < need:
                        return False
                else:
                    gap = host - cfg.vehicle_length_m - other
                    if gap < cfg.min_gap_m + cfg.time_gap_s * v.speed_mps or \
                            _idm_accel(v.speed_mps, speed_mps, gap, cfg) < -cfg.follower_safe_decel_mps2:
                        return False
        return True

    def report(self) -> dict[str, Any]:
        """Counts and events (for the session report)."""
        return {"state": self.state.value, "counts": dict(self.counts),
                "events": [{"t_s": round(t, 3), "event": k, "vehicle": v, "detail": d} for t, k, v, d in self.events]}


def _idm_accel(v_mps: float, leader_mps: float, gap_m: float, cfg: MeterConfig) -> float:
    """IDM acceleration of a follower at ``v_mps`` behind a leader at ``leader_mps``, ``gap_m`` ahead
    (the free-road term left out: the follower is at its desired speed)."""
    if gap_m <= 0.0:
        return -math.inf
    s_star = cfg.follower_min_gap_m + max(v_mps * cfg.follower_time_gap_s + v_mps * (v_mps - leader_mps)
                                          / (2.0 * math.sqrt(cfg.follower_accel_mps2 * cfg.follower_decel_mps2)), 0.0)
    return -cfg.follower_accel_mps2 * (s_star / gap_m) ** 2
