"""The forward-collision guard: a safety envelope under every plan (docs/SAFETY.md).

Pure and time-injected: :meth:`ForwardCollisionGuard.step` takes what the host senses
(its speed and acceleration, the objects ahead in route space) and the command the
trajectory executor produced (or ``None`` when it has none) and returns the command to
send plus an intervention level.  The guidance node sits it between the executor and the
``SpeedAccel`` publisher.

The model
---------
For each object in the host's path the guard computes the *needed deceleration*
``b_req``: the smallest constant deceleration that, applied after the response time
``rho`` (the vehicle's actuator lag plus sensing and command latency; the host keeps its
current acceleration meanwhile, as in RSS), keeps the bumper-to-bumper gap at or above
``standstill_m`` at every future instant while the object keeps decelerating at its
estimated rate ``b_obj`` (from the change of its tracked speed) to a stop.  When both come
to rest this is RSS's longitudinal safe distance (Shalev-Shwartz et al. 2017)::

    d_safe(b) = v_h*rho + a*rho^2/2 + (v_h + a*rho)^2 / (2 b) - v_o^2 / (2 b_obj) + standstill_m

with the front vehicle's braking ``b_obj`` measured instead of assumed; when the object
does not stop first (a slower leader, a cut-in) the minimum gap is reached when the speeds
match, which the guard evaluates exactly (piecewise-constant accelerations).

Levels (hysteresis: a level is held ``release_s`` after its need goes away)::

    b_req <= limit_fraction * comfort              NONE: the plan's command goes through
    cooperative and b_plan >= limit_fraction*b_req and b_req <= comfort
                                                   NONE: a CACC plan braking on fresh data
    b_req <= comfort                               LIMIT: speed lowered, comfort braking
    b_req <= emergency_fraction * max_decel        BRAKE: up to the vehicle's full braking
    more (or not avoidable)                        EMERGENCY_STOP: full braking to a stop
    gap <= contact_gap_m to an object in path      COLLISION

An object the guidance plug-in follows cooperatively on fresh data (``GuardInput.cooperative_ids``:
a platoon member's CACC, whose plan brakes on its predecessor's *sent* acceleration before
the radar sees the deceleration) is judged by the plan, not only the state: ``b_plan``
(:meth:`ForwardCollisionGuard.plan_decel_mps2`) is the braking the command about to be sent
is sure to have built through the actuator lag by the end of the response time, and keeps
while it is held (``b_plan >= b_req``: the plan, held, is inside the envelope).  Up to
comfort the band is the plan's: the guard passes a plan that covers at least
``limit_fraction`` of the need, and while a level is held after the need alone asks for no
level it adds no braking to the plan; it acts only on a shortfall.  Above comfort no plan can answer
(plans are capped below it) and BRAKE and EMERGENCY_STOP act exactly as for any object.
Every other object keeps the standard levels exactly.  Why: docs/SAFETY.md, "Plans that
already brake".
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from carma.guidance.errors import GuidanceError
from carma.core.vehicle import speed_loop_accel_mps2
from carma.guidance.maneuvers import LongitudinalCommand

__all__ = [
    "InterventionLevel",
    "GuardParams",
    "GuardError",
    "GuardObject",
    "GuardInput",
    "GuardDecision",
    "ForwardCollisionGuard",
    "min_future_gap_m",
    "required_decel_mps2",
    "safe_gap_m",
]

#: Futures are evaluated up to this long [s] (a host that never brakes).
_HORIZON_S = 60.0


class InterventionLevel(enum.IntEnum):
    """Values of ``carma_msgs/SafetyIntervention.level``."""

    NONE = 0
    LIMIT = 1
    BRAKE = 2
    EMERGENCY_STOP = 3
    COLLISION = 4


class GuardError(GuidanceError):
    """The guard was configured or fed wrongly."""


@dataclass(frozen=True)
class GuardParams:
    """Settings of the guard; magnitudes are positive (m, s, m/s^2)."""

    response_time_s: float = 0.8
    comfort_decel_mps2: float = 3.0
    max_decel_mps2: float = 8.0
    max_accel_mps2: float = 2.5
    host_width_m: float = 1.9
    standstill_m: float = 2.0
    lateral_margin_m: float = 0.3
    cut_in_horizon_s: float = 1.5
    limit_fraction: float = 0.8
    emergency_fraction: float = 0.9
    release_s: float = 1.0
    speed_gain_per_s: float = 1.0
    brake_margin: float = 1.2
    contact_gap_m: float = 0.05
    stopped_speed_mps: float = 0.1
    object_accel_time_constant_s: float = 0.6
    object_timeout_s: float = 2.0
    #: The actuator's first-order lag [s], part of ``response_time_s``: a braking command
    #: already sent builds up through it during the response time.
    actuator_lag_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("response_time_s", "standstill_m", "lateral_margin_m", "cut_in_horizon_s", "release_s",
                     "contact_gap_m", "stopped_speed_mps", "object_accel_time_constant_s", "actuator_lag_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise GuardError(f"GuardParams.{name} must be finite and >= 0, got {value!r}")
        for name in ("comfort_decel_mps2", "max_decel_mps2", "max_accel_mps2", "host_width_m", "speed_gain_per_s",
                     "object_timeout_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise GuardError(f"GuardParams.{name} must be finite and > 0, got {value!r}")
        if self.comfort_decel_mps2 > self.max_decel_mps2:
            raise GuardError(f"GuardParams: comfort_decel_mps2 {self.comfort_decel_mps2} exceeds "
                             f"max_decel_mps2 {self.max_decel_mps2}")
        if not 0.0 < self.limit_fraction <= 1.0 or not 0.0 < self.emergency_fraction <= 1.0:
            raise GuardError("GuardParams: limit_fraction and emergency_fraction must be in (0, 1]")
        if self.brake_margin < 1.0:
            raise GuardError(f"GuardParams.brake_margin must be >= 1, got {self.brake_margin}")


@dataclass(frozen=True)
class GuardObject:
    """An object in route space, relative to the host.

    ``gap_m``: bumper-to-bumper distance along the route (negative: overlapping);
    ``crosstrack_m`` and ``crosstrack_speed_mps`` positive to the left."""

    id: int
    gap_m: float
    speed_mps: float
    lane_index: int
    crosstrack_m: float
    width_m: float = 1.8
    crosstrack_speed_mps: float = 0.0


@dataclass(frozen=True)
class GuardInput:
    """What the guard sees at ``now_s``; ``path_lanes``: the host's lane and, during a lane
    change, the lane it is entering."""

    now_s: float
    host_speed_mps: float
    host_accel_mps2: float
    host_crosstrack_m: float
    path_lanes: frozenset[int]
    objects: tuple[GuardObject, ...]
    command: LongitudinalCommand | None
    #: Ids of objects the host follows cooperatively on fresh data (a platoon member's CACC);
    #: empty for every other vehicle, which keeps the standard envelope.
    cooperative_ids: frozenset[int] = frozenset()


@dataclass(frozen=True)
class GuardDecision:
    """The command to send (``None``: nothing to send) and why."""

    command: LongitudinalCommand | None
    level: InterventionLevel
    safety_override: bool = False
    reason: str = ""
    object_id: int = -1
    gap_m: float = math.nan
    safe_gap_m: float = math.nan
    object_speed_mps: float = math.nan
    needed_decel_mps2: float = 0.0
    decel_mps2: float = 0.0
    stopped: bool = False
    #: The braking the plan's command is sure to reach by the end of the response time [m/s^2].
    plan_decel_mps2: float = 0.0
    #: The deciding object is followed cooperatively (the cooperative envelope applied).
    cooperative: bool = False


# --------------------------------------------------------------------------- the model


def min_future_gap_m(gap_m: float, host_speed_mps: float, host_accel_mps2: float, object_speed_mps: float,
                     object_decel_mps2: float, response_time_s: float, decel_mps2: float) -> float:
    """Smallest future gap [m] when the host keeps ``host_accel_mps2`` for ``response_time_s``
    and then brakes at ``decel_mps2`` to a stop, while the object brakes at
    ``object_decel_mps2`` (0: constant speed) to a stop."""
    return _Future(host_speed_mps, host_accel_mps2, object_speed_mps, object_decel_mps2,
                   response_time_s).min_gap_m(gap_m, decel_mps2)


class _Future:
    """The host's and the object's motion for one set of inputs; :meth:`min_gap_m` evaluates
    one host deceleration.  The pieces that do not depend on the deceleration are computed
    once, so the bisection in :func:`required_decel_mps2` pays only for what changes.  Every
    expression keeps the operation order of the closed forms, so the result is the same
    float whichever entry point computed it."""

    __slots__ = ("v_h", "v_o", "b_o", "rho", "a", "v1", "x_rho", "t_os")

    def __init__(self, host_speed_mps: float, host_accel_mps2: float, object_speed_mps: float,
                 object_decel_mps2: float, response_time_s: float) -> None:
        v_h = max(host_speed_mps, 0.0)
        b_o = max(object_decel_mps2, 0.0)
        rho = max(response_time_s, 0.0)
        a = host_accel_mps2
        if a < 0.0 and v_h + a * rho < 0.0:  # already braking to a stop within the response time
            rho = v_h / -a
        self.v_h, self.a, self.rho, self.b_o = v_h, a, rho, b_o
        self.v_o = v_o = max(object_speed_mps, 0.0)
        self.v1 = v_h + a * rho
        self.x_rho = v_h * rho + 0.5 * a * rho * rho
        self.t_os = v_o / b_o if b_o > 0.0 else _HORIZON_S

    def min_gap_m(self, gap_m: float, decel_mps2: float) -> float:
        """Smallest future gap [m] from ``gap_m`` when the host brakes at ``decel_mps2``."""
        v_h, a, rho, v_o, b_o, v1, t_os = self.v_h, self.a, self.rho, self.v_o, self.b_o, self.v1, self.t_os
        d = decel_mps2
        t_hs = rho + (v1 / d if d > 0.0 else _HORIZON_S)
        end = min(max(t_hs, t_os), _HORIZON_S)
        breaks = sorted({0.0, min(rho, end), min(t_hs, end), min(t_os, end), end})
        candidates = list(breaks)
        previous = breaks[0]
        for tb in breaks[1:]:
            ta, previous = previous, tb
            if tb - ta <= 1e-12:
                continue
            eps = 1e-9 * (tb - ta)
            t = ta + eps  # relative speed (object - host) just after ta and just before tb
            ra = ((v_o - b_o * t if v_o - b_o * t > 0.0 else 0.0) if t < t_os else 0.0) - (
                v_h + a * t if t <= rho else ((v1 - d * (t - rho) if v1 - d * (t - rho) > 0.0 else 0.0)
                                              if t < t_hs else 0.0))
            t = tb - eps
            rb = ((v_o - b_o * t if v_o - b_o * t > 0.0 else 0.0) if t < t_os else 0.0) - (
                v_h + a * t if t <= rho else ((v1 - d * (t - rho) if v1 - d * (t - rho) > 0.0 else 0.0)
                                              if t < t_hs else 0.0))
            if ra < 0.0 < rb or rb < 0.0 < ra:  # relative speed changes sign: a closest approach
                candidates.append(ta + (tb - ta) * ra / (ra - rb))
        x_rho = self.x_rho
        best = math.inf
        for t in candidates:
            tt = t if t < t_os else t_os
            if t <= rho:
                host = v_h * t + 0.5 * a * t * t
            else:
                tau = (t if t < t_hs else t_hs) - rho
                host = x_rho + v1 * tau - 0.5 * d * tau * tau
            g = gap_m + (v_o * tt - 0.5 * b_o * tt * tt) - host
            if g < best:
                best = g
        return best


def required_decel_mps2(gap_m: float, host_speed_mps: float, host_accel_mps2: float, object_speed_mps: float,
                        object_decel_mps2: float, response_time_s: float, standstill_m: float,
                        max_decel_mps2: float) -> float:
    """Smallest deceleration [m/s^2] after the response time that keeps the gap >= ``standstill_m``;
    ``inf`` when even ``max_decel_mps2`` does not."""
    future = _Future(host_speed_mps, host_accel_mps2, object_speed_mps, object_decel_mps2, response_time_s)
    return _required_decel(future, gap_m, standstill_m, max_decel_mps2)


def _required_decel(future: _Future, gap_m: float, standstill_m: float, max_decel_mps2: float) -> float:
    # the gap's minimum does not fall as the host brakes harder, so: no braking needed, not
    # enough braking, or a bisection between (30 halvings: below 1e-8 m/s^2)
    if future.min_gap_m(gap_m, 0.0) >= standstill_m:
        return 0.0
    if future.min_gap_m(gap_m, max_decel_mps2) < standstill_m:
        return math.inf
    low, high = 0.0, max_decel_mps2
    for _ in range(30):
        mid = 0.5 * (low + high)
        if future.min_gap_m(gap_m, mid) >= standstill_m:
            high = mid
        else:
            low = mid
    return high


def safe_gap_m(host_speed_mps: float, host_accel_mps2: float, object_speed_mps: float, object_decel_mps2: float,
               response_time_s: float, standstill_m: float, decel_mps2: float) -> float:
    """The smallest gap [m] from which braking at ``decel_mps2`` after the response time keeps
    ``standstill_m`` (RSS's safe distance when both stop; >= ``standstill_m``)."""
    closest = min_future_gap_m(0.0, host_speed_mps, host_accel_mps2, object_speed_mps, object_decel_mps2,
                               response_time_s, decel_mps2)
    return max(standstill_m - closest, standstill_m)


# --------------------------------------------------------------------------- the guard


@dataclass
class _Track:
    time_s: float
    speed_mps: float
    accel_mps2: float = 0.0


@dataclass
class _Assessment:
    need: float
    obj: GuardObject
    object_decel: float
    reason: str
    cooperative: bool = False


@dataclass
class ForwardCollisionGuard:
    """Checks every longitudinal command against what is ahead (see the module docstring)."""

    params: GuardParams = field(default_factory=GuardParams)

    def __post_init__(self) -> None:
        self._tracks: dict[int, _Track] = {}
        self._level = InterventionLevel.NONE
        self._level_since_s = -math.inf
        self._last_need_s = -math.inf
        self._latched: InterventionLevel | None = None

    @property
    def level(self) -> InterventionLevel:
        """The level of the last decision."""
        return self._level

    def reset(self) -> None:
        """Forget latches and hysteresis (guidance re-engaged); object speed history is kept."""
        self._level = InterventionLevel.NONE
        self._level_since_s = -math.inf
        self._last_need_s = -math.inf
        self._latched = None

    # ----------------------------------------------------------------- objects
    def _object_decel(self, obj: GuardObject, now: float) -> float:
        track = self._tracks.get(obj.id)
        if track is None:
            self._tracks[obj.id] = _Track(now, obj.speed_mps)
            return 0.0
        dt = now - track.time_s
        if dt > 0.0:
            raw = (obj.speed_mps - track.speed_mps) / dt
            tc = self.params.object_accel_time_constant_s
            weight = 1.0 - math.exp(-dt / tc) if tc > 0.0 else 1.0
            track.accel_mps2 += (raw - track.accel_mps2) * weight
            track.time_s, track.speed_mps = now, obj.speed_mps
        return max(-track.accel_mps2, 0.0)

    def _in_path(self, obj: GuardObject, inputs: GuardInput) -> str:
        p = self.params
        half = 0.5 * (p.host_width_m + obj.width_m) + p.lateral_margin_m
        offset = obj.crosstrack_m - inputs.host_crosstrack_m
        if abs(offset) < half:
            return "in path"
        if obj.lane_index in inputs.path_lanes:
            return "in lane"
        moving_in = obj.crosstrack_speed_mps * offset < 0.0
        if moving_in and abs(offset + obj.crosstrack_speed_mps * p.cut_in_horizon_s) < half:
            return "cutting in"
        return ""

    def response_accel_mps2(self, inputs: GuardInput) -> float:
        """The host's acceleration assumed during the response time.

        The acceleration moves from the present one toward the one the command asks for
        (the speed loop's ``gain * (v_cmd - v)`` within the command's limits) through the
        actuator's first-order lag; its mean over the response time ``rho`` is
        ``a_cmd + (a_now - a_cmd) (tau / rho) (1 - exp(-rho / tau))``.  Braking counts only
        when the host brakes now *and* the command keeps braking (a platoon member that brakes
        on its predecessor's sent deceleration before the radar sees it), and never more than
        the present braking plus what the lag builds.  Anything else -- no command, a command
        that releases the brake -- is taken as no braking, as before: the current
        acceleration when positive, else zero.
        """
        p = self.params
        now_accel = inputs.host_accel_mps2
        command = inputs.command
        if command is not None and now_accel < 0.0:
            commanded = speed_loop_accel_mps2(command.speed_mps, inputs.host_speed_mps, command.max_accel_mps2,
                                              command.decel_limit_mps2, p.speed_gain_per_s)
            if commanded < now_accel:
                rho, tau = p.response_time_s, p.actuator_lag_s
                if rho <= 0.0 or tau <= 0.0:
                    return commanded
                return commanded + (now_accel - commanded) * (tau / rho) * (1.0 - math.exp(-rho / tau))
            if commanded < 0.0:
                return now_accel  # releasing toward a lighter braking: the present one bounds it
        return min(max(now_accel, 0.0), p.max_accel_mps2)

    def plan_decel_mps2(self, inputs: GuardInput) -> float:
        """The braking [m/s^2, >= 0] the plan's command is sure of after the response time.

        The command asks the speed loop for ``a_cmd = gain * (v_cmd - v)`` within its limits;
        the acceleration moves there from the present one through the actuator lag ``tau``,
        reaching ``a_rho = a_cmd + (a_now - a_cmd) exp(-rho / tau)`` at the end of the response
        time.  Braking harder (``a_cmd < a_now``) it keeps building after ``rho``, so ``-a_rho``
        is sure while the command holds; releasing, it keeps falling to ``-a_cmd``.  No command,
        or one that does not brake: 0.  Nothing is credited during the response time that
        :meth:`response_accel_mps2` does not credit, so a plan with ``b_plan >= b_req`` keeps
        the envelope's gap if held; the guard checks again every period.
        """
        p = self.params
        command = inputs.command
        if command is None:
            return 0.0
        commanded = speed_loop_accel_mps2(command.speed_mps, inputs.host_speed_mps, command.max_accel_mps2,
                                          command.decel_limit_mps2, p.speed_gain_per_s)
        if commanded >= 0.0:
            return 0.0
        rho, tau = p.response_time_s, p.actuator_lag_s
        reached = commanded if rho <= 0.0 or tau <= 0.0 else \
            commanded + (inputs.host_accel_mps2 - commanded) * math.exp(-rho / tau)
        return max(-max(commanded, reached), 0.0)

    def _assess(self, inputs: GuardInput) -> tuple[_Assessment | None, GuardObject | None]:
        """The deciding object and any contact.  Objects followed cooperatively and the others
        are ranked separately (their levels have different thresholds); the one whose level is
        higher decides, the need breaking ties."""
        p = self.params
        now = inputs.now_s
        worst: _Assessment | None = None
        worst_coop: _Assessment | None = None
        contact: GuardObject | None = None
        plan = self._plan_decel = self.plan_decel_mps2(inputs)
        accel = self._response_accel = self.response_accel_mps2(inputs)  # _decide reports it too
        for obj in inputs.objects:
            b_obj = self._object_decel(obj, now)
            how = self._in_path(obj, inputs)
            if not how:
                continue
            if obj.gap_m <= p.contact_gap_m and how == "in path":
                if contact is None or obj.gap_m < contact.gap_m:
                    contact = obj
                continue
            if obj.gap_m <= p.contact_gap_m:
                continue  # beside the host in the next lane: not a contact in our path
            # already closer than standstill_m (stopped close behind): keep at least half of it
            margin = min(p.standstill_m, max(0.5 * obj.gap_m, p.contact_gap_m))
            future = _Future(inputs.host_speed_mps, accel, obj.speed_mps, b_obj, p.response_time_s)
            coop = obj.id in inputs.cooperative_ids
            best = worst_coop if coop else worst
            if best is not None and (best.need == math.inf or future.min_gap_m(obj.gap_m, best.need) >= margin):
                continue  # braking as hard as for the worst so far is enough: it stays the worst
            need = _required_decel(future, obj.gap_m, margin, p.max_decel_mps2)
            if best is None or need > best.need:
                if coop:
                    worst_coop = _Assessment(need, obj, b_obj, how, True)
                else:
                    worst = _Assessment(need, obj, b_obj, how)
        for stale in [k for k, t in self._tracks.items() if now - t.time_s > p.object_timeout_s]:
            del self._tracks[stale]
        if worst_coop is not None:
            key_coop = (self._raw_level(worst_coop.need, plan, True), worst_coop.need)
            if worst is None or key_coop > (self._raw_level(worst.need, plan, False), worst.need):
                worst = worst_coop
        return worst, contact

    # ----------------------------------------------------------------- decision
    def _raw_level(self, need: float, plan_decel: float = 0.0, cooperative: bool = False) -> InterventionLevel:
        """The level a need asks for, given the plan's sure braking (module docstring)."""
        p = self.params
        if need > p.emergency_fraction * p.max_decel_mps2:
            return InterventionLevel.EMERGENCY_STOP
        if need > p.comfort_decel_mps2:
            return InterventionLevel.BRAKE
        if cooperative and plan_decel >= p.limit_fraction * need:
            # a CACC plan braking on fresh data: the comfort band is its own (a plan with
            # b_plan >= need is inside the envelope; 80 % is the standard envelope's reserve)
            return InterventionLevel.NONE
        if need > p.limit_fraction * p.comfort_decel_mps2:
            return InterventionLevel.LIMIT
        return InterventionLevel.NONE

    def step(self, inputs: GuardInput) -> GuardDecision:
        """The command to send now and the intervention level."""
        p = self.params
        now, v = inputs.now_s, max(inputs.host_speed_mps, 0.0)
        worst, contact = self._assess(inputs)
        stopped = v <= p.stopped_speed_mps
        need = worst.need if worst is not None else 0.0
        if contact is not None:
            self._latched = InterventionLevel.COLLISION
        raw = self._raw_level(need, self._plan_decel, worst is not None and worst.cooperative)
        if raw >= InterventionLevel.EMERGENCY_STOP and self._latched is None:
            self._latched = InterventionLevel.EMERGENCY_STOP
        if raw > InterventionLevel.NONE:
            self._last_need_s = now
        finished = False
        if self._latched is not None:
            level = self._latched
            if level is InterventionLevel.EMERGENCY_STOP and stopped:
                self._latched = None  # the stop is done; the node disengages on seeing `stopped`
                finished = True
        elif raw >= self._level or now - self._last_need_s >= p.release_s:
            level = raw
        else:
            level = self._level  # hysteresis: hold the level for release_s after the need fell
        if level != self._level:
            self._level_since_s = now
        self._level = level
        decision = self._decide(inputs, level, need, worst, contact, stopped,
                                passes=raw is InterventionLevel.NONE and self._latched is None)
        if finished:  # no hysteresis after a completed emergency stop
            self._level = InterventionLevel.NONE
            self._last_need_s = -math.inf
        return decision

    def _decide(self, inputs: GuardInput, level: InterventionLevel, need: float, worst: _Assessment | None,
                contact: GuardObject | None, stopped: bool, passes: bool = False) -> GuardDecision:
        """``passes``: the current need alone asks for no level (a held level)."""
        p = self.params
        v = max(inputs.host_speed_mps, 0.0)
        candidate = inputs.command
        plan = self._plan_decel
        cooperative = worst is not None and worst.cooperative and contact is None
        obj = contact if contact is not None else (worst.obj if worst is not None else None)
        details: dict = {}
        if obj is not None:
            b_obj = worst.object_decel if worst is not None and worst.obj is obj else 0.0
            details = dict(object_id=obj.id, gap_m=obj.gap_m, object_speed_mps=obj.speed_mps,
                           safe_gap_m=safe_gap_m(v, self._response_accel,
                                                 obj.speed_mps, b_obj, p.response_time_s, p.standstill_m,
                                                 p.max_decel_mps2))
        if level is InterventionLevel.NONE:
            return GuardDecision(candidate, level, False, "", needed_decel_mps2=need, stopped=stopped,
                                 plan_decel_mps2=plan, cooperative=cooperative, **details)
        if level >= InterventionLevel.EMERGENCY_STOP:
            decel = p.max_decel_mps2
        elif passes and cooperative:
            # a held level over a cooperative plan whose need alone asks for no level (it is
            # below the LIMIT threshold, or the plan covers 80 % of it): keep the level (no
            # acceleration) but add no braking to the plan's -- the guard acts only on a
            # shortfall.  Braking at 1.2 x such a need opened the gap beyond the CACC's
            # (follower 1's peak 0.43 -> 1.03 m, bench_platoon seed 3).
            decel = 0.0
        elif level is InterventionLevel.BRAKE:
            decel = min(need * p.brake_margin, p.max_decel_mps2)
        else:
            # As hard as needed (with the margin), never by a floor: while a level is held
            # after its need fell, a floor would brake harder than the object asks for, and
            # in a string each follower would then see a harder-braking leader than the one
            # before it (measured: -2.0 -> -4.7 m/s^2 over five ACC followers with floors).
            decel = min(need * p.brake_margin, p.comfort_decel_mps2)
        # the controller's speed loop gives gain * (target - v), clamped to the decel limit:
        # aim below v by twice the needed step so the clamp, not the loop, sets the braking
        target = 0.0 if level >= InterventionLevel.EMERGENCY_STOP else max(v - 2.0 * decel / p.speed_gain_per_s, 0.0)
        if candidate is not None:
            speed = min(candidate.speed_mps, target)
            limit = decel if speed < candidate.speed_mps else max(decel, candidate.decel_limit_mps2)
            command = LongitudinalCommand(speed, candidate.max_accel_mps2, candidate.acc_active, limit)
        else:
            command = LongitudinalCommand(target, p.max_accel_mps2, False, decel)
        what = "contact with" if contact is not None else (worst.reason if worst is not None else "")
        if obj is not None:
            reason = (f"{level.name}: object {obj.id} {what}, gap {obj.gap_m:.1f} m, "
                      f"{obj.speed_mps:.1f} m/s vs host {v:.1f} m/s; needs {need:.1f} m/s^2")
        else:
            reason = f"{level.name}: holding the stop"
        return GuardDecision(command, level, True, reason, needed_decel_mps2=need, decel_mps2=decel,
                             stopped=stopped, plan_decel_mps2=plan, cooperative=cooperative, **details)
