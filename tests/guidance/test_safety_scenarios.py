"""Representative rear-end cases of bench/bench_safety.py with the whole platform (short runs),
and the cut-in event in the world alone.  The full matrix is the bench's job."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from carma.sim.events import CutIn
from carma.sim.errors import InvalidValueError
from carma.sim.scenario import build_world, parse_scenario

_BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_safety.py"
_spec = importlib.util.spec_from_file_location("bench_safety", _BENCH)
bench = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("bench_safety", bench)
_spec.loader.exec_module(bench)

# Until the interface manager publishes SystemCapability (the "sensing" work), guidance
# engages only when told the drivers are ready at start; with it, this changes nothing.
READY = ("veh1.guidance.drivers_ready_at_start=true",)


def test_leader_braking_at_8_to_a_stop_is_not_rear_ended() -> None:
    out = bench.run_case(bench.Case("brake8", 20.0, 101, READY))
    assert out.engaged and not out.errors
    assert not out.collision_engaged and not out.collision_any
    assert out.min_gap_m > 1.0
    assert out.max_level >= 2  # the guard, not ACC's comfort braking, stopped it


def test_a_stopped_car_met_at_35_m_s_is_stopped_behind_at_the_standstill_gap() -> None:
    """Without a take-over, guidance itself stops the car behind a stationary one: the guard's
    standstill gap (2 m) is kept in ground truth, not only in the tracker's picture.  Before,
    the radar-only stopped car was reported facing north (its length across the road) and the
    car stopped 0.6 m behind it, the guard believing 2.0 m."""
    case = bench.Case("stationary", 35.0, 101, READY + ("veh1.guidance.takeover_on_intervention=false",))
    out = bench.run_case(case)
    assert out.engaged and not out.errors and not out.collision_any
    assert out.min_gap_m > 1.5


def test_leader_braking_with_a_1_s_actuator_lag_is_not_rear_ended() -> None:
    case = bench.Case("brake6", 15.0, 102, READY + ("veh1.characteristics.actuator_lag_s=1.0",), lag_s=1.0)
    out = bench.run_case(case)
    assert out.engaged and not out.collision_engaged and out.min_gap_m > 0.5


def _cut_in_world(time_gap_s: float = 0.5):
    case = bench.Case("cutin", 20.0, 101)
    data = bench.scenario_dict(case)
    data["vehicles"][0]["type"] = "human"  # the world alone: the host is a human-driven car
    data["vehicles"][0].pop("route")
    data["vehicles"][0].pop("config")
    data["events"] = [{"type": "speed_disturbance", "vehicle": "veh1", "at_s": 0.0, "target_speed_mps": 20.0,
                       "hold_s": 1e4}]
    scenario = parse_scenario(data, "test")
    world = build_world(scenario, 101)
    world.schedule(CutIn("veh1", 8.0, "cutter", time_gap_s=time_gap_s, duration_s=2.5))
    return world


def test_the_cut_in_starts_at_its_time_gap_ahead_of_the_host() -> None:
    world = _cut_in_world()
    started = None
    for _ in range(400):
        world.step()
        events = [e for e in world.drain_events() if e.kind == "lane_change_started" and "cutter" in e.vehicle_ids]
        if events:
            truth = {t.vehicle_id: t for t in world.truth()}
            host, cutter = truth["veh1"], truth["cutter"]
            started = (cutter.s_m - cutter.length_m - host.s_m) / host.speed_mps
            break
    assert started is not None and 0.4 <= started <= 0.5
    for _ in range(30):
        world.step()
    truth = {t.vehicle_id: t for t in world.truth()}
    assert truth["cutter"].road_lane == truth["veh1"].road_lane  # now in the host's lane


def test_a_cut_in_needs_two_vehicles_and_positive_times() -> None:
    with pytest.raises(InvalidValueError, match="itself"):
        CutIn("veh1", 1.0, "veh1")
    with pytest.raises(InvalidValueError, match="time_gap_s"):
        CutIn("veh1", 1.0, "cutter", time_gap_s=0.0)


def test_a_cut_in_event_in_a_scenario_file_is_validated() -> None:
    data = bench.scenario_dict(bench.Case("cutin", 20.0, 101))
    scenario = parse_scenario(data, "test")
    (cut,) = [e for e in scenario.events if isinstance(e, CutIn)]
    assert (cut.vehicle_id, cut.cutter_id, cut.time_gap_s) == ("veh1", "cutter", 0.5)
    data["events"][0]["time_gap_s"] = -1.0
    with pytest.raises(Exception, match="time_gap_s"):
        parse_scenario(data, "test")


def test_a_cut_in_at_half_a_second_is_not_rear_ended() -> None:
    # The near-range radar beam keeps the cutter in view and fusion follows it across.
    out = bench.run_case(bench.Case("cutin", 15.0, 101))   # as the bench runs it
    assert out.engaged and not out.errors
    assert not out.collision_engaged and not out.collision_any
    assert out.min_gap_any_m > 0.5        # to the cutter, also after the hand-over
    assert out.max_level >= 2
