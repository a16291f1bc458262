"""The speed harmonization algorithm: ramped variable speed advisories upstream of a bottleneck.

Input: the traffic state the server receives, i.e. the latest status of every registered
vehicle (position along the corridor, speed, report time).  Output: one advisory speed per
vehicle.  The algorithm is a pure function of that state (:func:`estimate_queue`,
:func:`advisory_speed`, :func:`rate_limited`); the service calls it when a vehicle asks for
its command.

1. **Where the slow zone starts (the queue tail).**  A fresh report (younger than
   ``status_timeout_s``) is *slow* when its speed is below ``slow_speed_ratio`` x the
   corridor's speed limit at its position.  Slow reports inside the detection window --
   from ``detection_range_m`` upstream of the configured bottleneck to its end, or the whole
   corridor when no bottleneck is configured -- mark congestion; the queue tail is the most
   upstream of them and the queue speed the median of their speeds.  A configured bottleneck
   (``bottleneck_downtrack_m``, ``bottleneck_length_m``, ``bottleneck_speed_mps``: a lane drop,
   a work zone) is a slow zone even when nobody reports from it yet: its start is the tail
   when no slow report is further upstream, and the target speed is the lower of the
   measured queue speed and ``bottleneck_speed_mps`` (default: the lowest speed limit inside
   the bottleneck).  Confidence: 1.0 when the tail comes from reports, ``configured_confidence``
   when only from the configuration.  Without either, there is no advisory (the speed limit,
   confidence 0).

2. **The advisory ramp.**  For a vehicle ``d`` metres upstream of the tail, the advisory is
   the speed from which a vehicle decelerating at ``advisory_decel_mps2`` reaches the target
   speed ``queue_buffer_m`` before the tail::

       v(d) = sqrt(v_target^2 + 2 * advisory_decel_mps2 * max(d - queue_buffer_m, 0))

   so the approach is one gentle, continuous deceleration instead of a late hard brake at
   the back of the queue (the shockwave speed harmonization removes).  Beyond
   ``control_distance_m`` upstream there is no advisory (the speed limit).  Inside the slow
   zone (from the tail to the end of the bottleneck) the advisory is the target speed;
   downstream of the bottleneck it is the speed limit again.

3. **Bounds.**  Every advisory is clipped to [``min_speed_mps``, the corridor's speed limit
   at the vehicle]: never above the limit, never below the floor.

4. **Limited change per vehicle.**  A vehicle's command moves towards the new advisory by
   at most ``command_decel_mps2`` (down) / ``command_accel_mps2`` (up) times the time since
   its previous command (:func:`rate_limited`), so a queue that appears or clears does not
   become a step in what the driver is told.

Parameters (:class:`AlgorithmParams`, SI units in the names) are validated when the server
loads its configuration.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

__all__ = ["AlgorithmParams", "Report", "QueueEstimate", "estimate_queue", "bottleneck_limit", "advisory_speed",
           "rate_limited"]


@dataclass(frozen=True)
class AlgorithmParams:
    """Parameters of the advisory algorithm (see the module docstring)."""

    #: Start of a known bottleneck along the corridor [m]; None: detect the slow zone from reports only.
    bottleneck_downtrack_m: float | None = field(default=None, metadata={"min": 0.0, "unit": "m"})
    #: Length of the bottleneck [m] (the advisory holds the target speed over it).
    bottleneck_length_m: float = field(default=300.0, metadata={"min": 0.0, "unit": "m"})
    #: Speed through the bottleneck [m/s]; None: the lowest corridor speed limit inside it.
    bottleneck_speed_mps: float | None = field(default=None, metadata={"min": 0.0, "unit": "m/s"})
    #: Slow reports are looked for this far upstream of a configured bottleneck [m].
    detection_range_m: float = field(default=1500.0, metadata={"min": 0.0, "unit": "m"})
    #: A report slower than this fraction of the local speed limit is congested.
    slow_speed_ratio: float = field(default=0.6, metadata={"min": 0.0, "max": 1.0})
    #: Advisories are given this far upstream of the queue tail [m].
    control_distance_m: float = field(default=1200.0, metadata={"min": 0.0, "unit": "m"})
    #: Deceleration the advisory ramp is built with [m/s^2].
    advisory_decel_mps2: float = field(default=0.3, metadata={"min": 0.01, "unit": "m/s^2"})
    #: The target speed is reached this far upstream of the tail [m].
    queue_buffer_m: float = field(default=100.0, metadata={"min": 0.0, "unit": "m"})
    #: Lowest advisory [m/s].
    min_speed_mps: float = field(default=5.0, metadata={"min": 0.0, "unit": "m/s"})
    #: Reports older than this are not part of the traffic state [s].
    status_timeout_s: float = field(default=3.0, metadata={"min": 0.1, "unit": "s"})
    #: Largest decrease of one vehicle's command per second [m/s^2].
    command_decel_mps2: float = field(default=1.0, metadata={"min": 0.01, "unit": "m/s^2"})
    #: Largest increase of one vehicle's command per second [m/s^2].
    command_accel_mps2: float = field(default=0.5, metadata={"min": 0.01, "unit": "m/s^2"})
    #: Confidence of an advisory from the configured bottleneck alone (no slow reports).
    configured_confidence: float = field(default=0.8, metadata={"min": 0.0, "max": 1.0})


@dataclass(frozen=True)
class Report:
    """One vehicle's latest status as the algorithm sees it."""

    vehicle_id: str
    downtrack_m: float
    speed_mps: float
    time_s: float


@dataclass(frozen=True)
class QueueEstimate:
    """Where the slow zone starts and ends, its target speed and where the estimate came from.

    ``source`` is ``"reports"`` (slow vehicles reported it), ``"configured"`` (the configured
    bottleneck alone) or ``"none"`` (no slow zone: no advisories)."""

    tail_m: float
    end_m: float
    target_speed_mps: float
    source: str
    slow_reports: int = 0


NO_QUEUE = QueueEstimate(math.inf, math.inf, math.inf, "none")


def estimate_queue(reports: Iterable[Report], now_s: float, params: AlgorithmParams,
                   speed_limit_at: Callable[[float], float]) -> QueueEstimate:
    """The slow zone from the fresh ``reports`` and the configured bottleneck (step 1)."""
    b0 = params.bottleneck_downtrack_m
    b_end = math.inf if b0 is None else b0 + params.bottleneck_length_m
    lo = -math.inf if b0 is None else b0 - params.detection_range_m
    slow = [r for r in reports
            if now_s - r.time_s <= params.status_timeout_s and lo <= r.downtrack_m <= b_end
            and r.speed_mps < params.slow_speed_ratio * speed_limit_at(r.downtrack_m)]
    configured_speed = math.inf
    if b0 is not None:
        configured_speed = (params.bottleneck_speed_mps if params.bottleneck_speed_mps is not None
                            else bottleneck_limit(b0, params.bottleneck_length_m, speed_limit_at))
    if slow:
        tail = min(r.downtrack_m for r in slow)
        speed = statistics.median(r.speed_mps for r in slow)
        end = b_end if b0 is not None else max(r.downtrack_m for r in slow)
        if b0 is not None and b0 < tail:
            tail = b0  # the bottleneck itself is slow: the zone starts no later than it
        return QueueEstimate(tail, end, min(speed, configured_speed), "reports", len(slow))
    if b0 is not None:
        return QueueEstimate(b0, b_end, configured_speed, "configured")
    return NO_QUEUE


def bottleneck_limit(start_m: float, length_m: float, speed_limit_at: Callable[[float], float]) -> float:
    """The lowest speed limit inside the bottleneck (sampled every 10 m from 1 m past its start,
    so a limit that changes right at the start is the bottleneck's, not the approach's)."""
    points = [start_m + min(1.0, length_m)]
    points += [start_m + x for x in range(10, int(length_m), 10)]
    return min(speed_limit_at(x) for x in points)


def advisory_speed(downtrack_m: float, queue: QueueEstimate, params: AlgorithmParams,
                   speed_limit_mps: float) -> float:
    """The advisory speed at ``downtrack_m`` (steps 2 and 3); ``speed_limit_mps`` is the limit there."""
    limit = speed_limit_mps
    if queue.source == "none" or downtrack_m >= queue.end_m:
        return limit
    d = queue.tail_m - downtrack_m
    if d > params.control_distance_m:
        return limit
    target = max(queue.target_speed_mps, 0.0)
    if d <= 0.0:
        v = target
    else:
        v = math.sqrt(target * target + 2.0 * params.advisory_decel_mps2 * max(d - params.queue_buffer_m, 0.0))
    return min(max(v, params.min_speed_mps), limit)


def rate_limited(previous_mps: float | None, advisory_mps: float, dt_s: float, params: AlgorithmParams,
                 speed_limit_mps: float) -> float:
    """The new command: ``advisory_mps`` approached from ``previous_mps`` at the command rates
    (step 4), never above the limit."""
    if previous_mps is None or dt_s <= 0.0:
        out = advisory_mps if previous_mps is None else previous_mps
    elif advisory_mps < previous_mps:
        out = max(advisory_mps, previous_mps - params.command_decel_mps2 * dt_s)
    else:
        out = min(advisory_mps, previous_mps + params.command_accel_mps2 * dt_s)
    return min(out, speed_limit_mps)
