"""The traffic signal approach as a pure function: pass, glide or stop.

:func:`decide` looks at one approach -- the host at ``x0`` (route downtrack) with speed
``v0``, the stop line at ``stop_line_m``, the speed limit and the signal as last heard
(:class:`SignalView`: state and the earliest / latest times of its next change, from now)
-- and returns a :class:`Decision`:

* ``pass``: cross without a signal constraint (the rest of the plan, e.g. cruising, is
  free): on green when the host reaches the line, at the limit and the comfort
  acceleration, at least ``clear_margin_s`` before the green's *earliest* end; on
  yellow when it reaches the line before the yellow ends at its current speed; on red
  when even the fastest approach reaches the stop point after the *latest* start of
  green plus ``green_margin_s``; and when it can no longer stop (a dilemma it did not
  plan itself into, e.g. a SPAT that changed).
* ``glide``: on red, slow down at the comfort deceleration to a speed ``glide_speed_mps``
  (at least ``min_glide_speed_mps``) held to the stop point so that it arrives there just
  as the light has turned green: no stop.
* ``stop``: smoothly to a standstill at the stop point (``stop_line_m - stop_margin_m``);
  also whenever the signal is unknown or stale (the *stop-capable approach*: until the
  SPAT says otherwise the host stays able to stand at the stop line).

Times are seconds from now; distances route downtrack metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

__all__ = [
    "GREEN",
    "RED",
    "UNKNOWN",
    "YELLOW",
    "ApproachLimits",
    "Decision",
    "SignalView",
    "decide",
    "stop_decel_mps2",
    "time_to_cover_s",
]

GREEN, YELLOW, RED, UNKNOWN = "green", "yellow", "red", "unknown"


@dataclass(frozen=True, slots=True)
class SignalView:
    """The host's signal group as the last fresh SPAT says: ``state`` (green, yellow, red or
    unknown) and the earliest / latest time of its next change from now [s] (inf: unknown)."""

    state: str
    min_change_s: float
    max_change_s: float = math.inf


@dataclass(frozen=True, slots=True)
class ApproachLimits:
    speed_limit_mps: float
    accel_mps2: float           # comfort acceleration for passing
    comfort_decel_mps2: float   # gliding and planned stops
    max_decel_mps2: float       # the hardest a stop may be planned
    stop_margin_m: float = 4.0  # host reference stands this far before the line
    green_margin_s: float = 1.0
    clear_margin_s: float = 1.0
    min_glide_speed_mps: float = 3.0
    lag_s: float = 0.0          # actuator lag + speed response: braking starts this much earlier


@dataclass(frozen=True, slots=True)
class Decision:
    kind: Literal["pass", "glide", "stop"]
    reason: str
    glide_speed_mps: float = 0.0
    stop_m: float = 0.0


def time_to_cover_s(distance_m: float, v0: float, v_max: float, accel: float) -> float:
    """Time to cover ``distance_m`` from ``v0``, speeding up at ``accel`` to ``v_max``."""
    if distance_m <= 0.0:
        return 0.0
    v0 = max(v0, 0.0)
    v_max = max(v_max, v0, 1e-6)
    if accel <= 0.0:
        return distance_m / max(v0, 1e-6)
    d_acc = (v_max * v_max - v0 * v0) / (2.0 * accel)
    if distance_m <= d_acc:
        v = math.sqrt(v0 * v0 + 2.0 * accel * distance_m)
        return (v - v0) / accel
    return (v_max - v0) / accel + (distance_m - d_acc) / v_max


def stop_decel_mps2(x0: float, v0: float, stop_m: float, lag_s: float = 0.0) -> float:
    """Deceleration that stands the host at ``stop_m`` braking now (after ``lag_s`` at v0)."""
    room = stop_m - x0 - max(v0, 0.0) * lag_s
    if v0 <= 1e-6:
        return 0.0
    if room <= 1e-6:
        return math.inf
    return v0 * v0 / (2.0 * room)


def _glide_speed(distance_m: float, time_s: float, v0: float, decel: float) -> float | None:
    """Speed ``v1`` such that braking at ``decel`` from ``v0`` to ``v1`` then holding it covers
    ``distance_m`` in ``time_s``; None when there is none in ``[0, v0]``."""
    if time_s <= 0.0 or distance_m <= 0.0 or decel <= 0.0:
        return None
    if v0 * time_s <= distance_m:  # already slow enough: hold the speed
        return v0 if v0 > 0.0 else None
    b = 2.0 * decel * time_s - 2.0 * v0
    c = v0 * v0 - 2.0 * decel * distance_m
    disc = b * b - 4.0 * c
    if disc < 0.0:
        return None
    v1 = (-b + math.sqrt(disc)) / 2.0
    if not 0.0 <= v1 <= v0 + 1e-9 or (v0 - v1) / decel > time_s + 1e-9:
        return None
    return v1


def decide(x0: float, v0: float, stop_line_m: float, signal: SignalView | None,
           limits: ApproachLimits) -> Decision:
    """Pass, glide or stop (see the module docstring)."""
    stop_m = stop_line_m - limits.stop_margin_m
    v0 = max(v0, 0.0)
    need = stop_decel_mps2(x0, v0, stop_m, limits.lag_s)
    can_stop = need <= limits.max_decel_mps2 + 1e-9 and x0 <= stop_m + 0.5
    if signal is None or signal.state == UNKNOWN:
        if can_stop:
            return Decision("stop", "no fresh SPAT: stop-capable approach", stop_m=stop_m)
        return Decision("pass", "no fresh SPAT and too close to stop")
    to_line = stop_line_m - x0
    if signal.state == GREEN:
        t_clear = time_to_cover_s(to_line, v0, limits.speed_limit_mps, limits.accel_mps2)
        if t_clear <= signal.min_change_s - limits.clear_margin_s:
            return Decision("pass", f"green: clears the line {signal.min_change_s - t_clear:.1f} s before it ends")
        if can_stop:
            return Decision("stop", "green ends before the line is reached", stop_m=stop_m)
        return Decision("pass", "green ends soon but too close to stop")
    if signal.state == YELLOW:
        t_clear = to_line / max(v0, 1e-6)
        if t_clear <= signal.min_change_s - 0.2:
            return Decision("pass", "yellow: clears the line before red")
        if can_stop:
            return Decision("stop", "yellow: cannot clear before red", stop_m=stop_m)
        return Decision("pass", "yellow: cannot stop (dilemma)")
    # red
    green_at = (signal.max_change_s if math.isfinite(signal.max_change_s) else signal.min_change_s) \
        + limits.green_margin_s
    to_stop = stop_m - x0
    t_fast = time_to_cover_s(to_stop, v0, limits.speed_limit_mps, limits.accel_mps2)
    if to_stop > 0.0 and t_fast >= green_at:
        return Decision("pass", f"red: green {t_fast - green_at:.1f} s before arrival")
    v1 = _glide_speed(to_stop, green_at, v0, limits.comfort_decel_mps2) if math.isfinite(green_at) else None
    if v1 is not None and v1 >= limits.min_glide_speed_mps:
        return Decision("glide", f"red: glide at {v1:.1f} m/s to arrive on green", glide_speed_mps=v1,
                        stop_m=stop_m)
    if can_stop or v0 <= 0.5:
        return Decision("stop", "red: stop at the line", stop_m=stop_m)
    return Decision("stop", "red: cannot stop at the stop point within the limit; braking hardest",
                    stop_m=stop_m)
