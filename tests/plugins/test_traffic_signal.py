"""TrafficSignal: the pass / glide / stop decision, the MAP placement, and the plans."""

from __future__ import annotations

import math

import numpy as np
import pytest

from carma.guidance.plugins import (
    Dimension,
    PiecewiseRoute,
    SlowDown,
    SteadySpeed,
    Trajectory,
    VehicleLimits,
    VehicleState,
)
from carma.msgs import carma_msgs
from carma.plugins.traffic_signal.planning import (
    GREEN,
    RED,
    YELLOW,
    ApproachLimits,
    SignalView,
    decide,
    time_to_cover_s,
)
from carma.plugins.traffic_signal.plugin import (
    TrafficSignalPlugin,
    offset_to_geodetic,
    phase_state,
)

from .fakes import Clock, services

LIMITS = ApproachLimits(speed_limit_mps=17.88, accel_mps2=1.5, comfort_decel_mps2=1.5, max_decel_mps2=2.5,
                        stop_margin_m=4.0, green_margin_s=1.0, clear_margin_s=1.0, min_glide_speed_mps=3.0,
                        lag_s=1.5)


# ---------------------------------------------------------------------- decide()
def test_green_long_enough_passes_short_green_stops():
    assert decide(400.0, 17.88, 600.0, SignalView(GREEN, 20.0, 20.0), LIMITS).kind == "pass"  # 11.2 s away
    d = decide(400.0, 17.88, 600.0, SignalView(GREEN, 8.0, 8.0), LIMITS)
    assert d.kind == "stop" and d.stop_m == 596.0


def test_red_glides_to_arrive_on_green_and_never_before_it():
    d = decide(300.0, 17.88, 600.0, SignalView(RED, 25.0, 25.0), LIMITS)
    assert d.kind == "glide" and 3.0 <= d.glide_speed_mps < 17.88
    v0, v1, b = 17.88, d.glide_speed_mps, LIMITS.comfort_decel_mps2
    t_brake, d_brake = (v0 - v1) / b, (v0 * v0 - v1 * v1) / (2 * b)
    arrival = t_brake + (596.0 - 300.0 - d_brake) / v1
    assert arrival == pytest.approx(26.0, abs=1e-6)  # the latest green start + 1 s margin
    # red ending after the fastest arrival: no constraint
    assert decide(300.0, 10.0, 600.0, SignalView(RED, 5.0, 5.0), LIMITS).kind == "pass"
    # red ending too late to glide at 3 m/s or more: stop
    assert decide(500.0, 17.88, 600.0, SignalView(RED, 60.0, 60.0), LIMITS).kind == "stop"
    # actuated: the latest possible start of green decides
    assert decide(300.0, 17.88, 600.0, SignalView(RED, 5.0, 30.0), LIMITS).kind == "glide"


def test_yellow_passes_only_when_it_clears():
    assert decide(560.0, 17.88, 600.0, SignalView(YELLOW, 3.0, 3.0), LIMITS).kind == "pass"
    assert decide(500.0, 17.88, 600.0, SignalView(YELLOW, 3.0, 3.0), LIMITS).kind == "stop"


def test_lost_spat_is_a_stop_capable_approach():
    assert decide(300.0, 17.88, 600.0, None, LIMITS).kind == "stop"
    # too close to stop within the limit: going on is the only safe choice
    assert decide(590.0, 17.88, 600.0, None, LIMITS).kind == "pass"


def test_time_to_cover():
    assert time_to_cover_s(100.0, 10.0, 10.0, 1.0) == pytest.approx(10.0)
    assert time_to_cover_s(0.0, 0.0, 10.0, 1.0) == 0.0
    assert time_to_cover_s(50.0, 0.0, 100.0, 1.0) == pytest.approx(10.0)


def test_phase_names():
    assert phase_state("protected-Movement-Allowed") == GREEN
    assert phase_state("protected-clearance") == YELLOW
    assert phase_state("stop-And-Remain") == RED
    assert phase_state("unavailable") == "unknown"


# ---------------------------------------------------------------------- the plug-in
LAT0, LON0 = 38.95, -77.15  # the route starts here and runs due north


class NorthRoute(PiecewiseRoute):
    """A straight route due north from (LAT0, LON0) that can place WGS-84 points."""

    def locate_geodetic(self, latitude_deg: float, longitude_deg: float):
        lat = math.radians(LAT0)
        north = math.radians(latitude_deg - LAT0) * 6378137.0 * (1 - 6.69437999014e-3) / (
            1 - 6.69437999014e-3 * math.sin(lat) ** 2) ** 1.5
        east = math.radians(longitude_deg - LON0) * 6378137.0 * math.cos(lat) / math.sqrt(
            1 - 6.69437999014e-3 * math.sin(lat) ** 2)
        return north, -east


def _route():
    return NorthRoute(1000.0, [(0.0, 17.88)], [(0.0, 2, None)], lane_width_m=3.5, reference_lane=0)


def _map_message(stop_north_m=600.0):
    ref_lat, ref_lon = offset_to_geodetic(LAT0, LON0, 0.0, stop_north_m)
    inter = carma_msgs.MapIntersection(intersection_id=1001, revision=1, ref_latitude_deg=ref_lat,
                                       ref_longitude_deg=ref_lon, lane_width_m=3.5)
    for lane_id, crosstrack in ((1, 0.0), (2, 3.5)):
        inter.lanes.append(carma_msgs.MapLane(
            lane_id=lane_id, ingress_approach=1, is_vehicle_lane=True, x_m=np.array([-crosstrack, -crosstrack]),
            y_m=np.array([0.0, -250.0]), connecting_lanes=np.array([100], dtype=np.uint8),
            signal_groups=np.array([2], dtype=np.uint8)))
    return carma_msgs.Map(intersections=[inter])


def _spat(now, state, end_s):
    inter = carma_msgs.SpatIntersection(intersection_id=1001)
    inter.signals.append(carma_msgs.SpatSignal(signal_group=2, event_state=state, min_end_s=(now + end_s) % 3600,
                                               min_end_known=True, max_end_s=(now + end_s) % 3600,
                                               max_end_known=True))
    return carma_msgs.Spat(intersections=[inter])


def _plugin(downtrack_m=300.0, speed_mps=17.88, lane=0, clock=None):
    replans = []
    svc = services("TrafficSignal", route=_route(), clock=clock or Clock(100.0),
                   state=VehicleState(downtrack_m=downtrack_m, speed_mps=speed_mps, lane_index=lane, valid=True),
                   limits=VehicleLimits(max_accel_mps2=2.0, max_decel_mps2=2.5, speed_cap_mps=30.0),
                   replan_requester=replans.append)
    plugin = TrafficSignalPlugin(svc)
    return plugin, replans


def test_unavailable_without_a_map_or_far_from_the_signal():
    plugin, _ = _plugin(downtrack_m=100.0)
    plugin.loop()
    assert not plugin.available and not plugin.unavailable_reason
    plugin._on_map(_map_message())
    plugin.loop()
    assert not plugin.available  # 500 m away: beyond approach_range_m
    near, _ = _plugin(downtrack_m=350.0)
    near._on_map(_map_message())
    near.loop()
    assert near.available
    a = near.current_approach()
    assert a.signal_group == 2 and a.stop_line_m == pytest.approx(600.0, abs=0.01) and a.lane_id == 1
    other, _ = _plugin(downtrack_m=350.0, lane=1)
    other._on_map(_map_message())
    assert other.current_approach().lane_id == 2


def _plan(plugin, start=300.0, speed=17.88):
    traj = Trajectory(start, start + 400.0)
    plugin.plan_trajectory(traj, speed)
    return traj


def test_red_plans_a_glide_and_green_leaves_the_plan_free():
    clock = Clock(100.0)
    plugin, replans = _plugin(clock=clock)
    plugin._on_map(_map_message())
    plugin._on_spat(_spat(100.0, "stop-And-Remain", 25.0))
    assert replans  # a new signal state asks for a plan
    traj = _plan(plugin)
    kinds = [type(m) for m in traj.longitudinal]
    assert kinds == [SlowDown, SteadySpeed] and plugin.last_decision.kind == "glide"
    assert traj.longitudinal[-1].end_dist_m == pytest.approx(601.0)
    assert traj.free_spans(Dimension.LONGITUDINAL) == [(pytest.approx(601.0), 700.0)]
    green, _ = _plugin(clock=clock)
    green._on_map(_map_message())
    green._on_spat(_spat(100.0, "protected-Movement-Allowed", 30.0))
    assert not _plan(green).longitudinal and green.last_decision.kind == "pass"


def test_stop_stands_at_the_stop_point_and_stale_spat_stops():
    clock = Clock(100.0)
    plugin, _ = _plugin(downtrack_m=500.0, speed_mps=12.0, clock=clock)
    plugin._on_map(_map_message())
    plugin._on_spat(_spat(100.0, "stop-And-Remain", 60.0))  # gliding would be under 3 m/s
    traj = _plan(plugin, start=500.0, speed=12.0)
    assert plugin.last_decision.kind == "stop"
    stop = [m for m in traj.longitudinal if isinstance(m, SlowDown)][-1]
    assert stop.end_speed_mps == 0.0 and stop.end_dist_m == pytest.approx(596.0)
    assert stop.accel_mps2 >= -1.5 - 1e-9  # comfortable: the brake point is early enough
    assert [type(m) for m in traj.longitudinal] == [SteadySpeed, SlowDown, SteadySpeed]
    assert traj.longitudinal[-1].start_speed_mps == 0.0
    clock.t = 102.0  # 2 s without a SPAT: lost
    plugin.decisions.clear()
    _plan(plugin, start=500.0, speed=12.0)
    assert plugin.decisions[-1][3] == "stop" and "no fresh SPAT" in plugin.decisions[-1][4]


def test_standing_at_the_line_waits_for_green():
    clock = Clock(100.0)
    plugin, _ = _plugin(downtrack_m=596.0, speed_mps=0.0, clock=clock)
    plugin._on_map(_map_message())
    plugin._on_spat(_spat(100.0, "stop-And-Remain", 3.0))
    traj = _plan(plugin, start=596.0, speed=0.0)
    assert [type(m) for m in traj.longitudinal] == [SteadySpeed] and traj.longitudinal[0].start_speed_mps == 0.0
    plugin._on_spat(_spat(100.0, "protected-Movement-Allowed", 30.0))
    assert not _plan(plugin, start=596.0, speed=0.0).longitudinal
