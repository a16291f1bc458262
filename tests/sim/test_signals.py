"""The world's signals: fixed-time plans, heads driven by a controller, red violations."""

from __future__ import annotations

import math

import pytest
from conftest import carma, human, run, state

from carma.sim.errors import SimError
from carma.sim.roads import SIGNAL_GREEN, SIGNAL_RED, SIGNAL_YELLOW
from carma.sim.vehicles import VehicleDynamics
from carma.sim.world import MODE_ACCEL


def _group2(world):
    return next(g for g in world.signal_states() if g.group_id == 2)


def test_fixed_time_plan_runs_until_a_controller_takes_the_heads(make_world):
    w = make_world("arterial_signal")
    assert _group2(w).state == SIGNAL_GREEN and not w.signal_controlled(1001)
    run(w, 31.0)
    assert _group2(w).state == SIGNAL_YELLOW
    w.set_signal_heads(1001, {2: (SIGNAL_RED, 5.0), 4: (SIGNAL_GREEN, 5.0)})
    assert w.signal_controlled(1001)
    assert _group2(w).state == SIGNAL_RED and _group2(w).time_to_change_s == pytest.approx(5.0)
    run(w, 40.0)  # the fixed-time plan would have cycled: the heads hold what was set
    g = _group2(w)
    assert g.state == SIGNAL_RED and g.time_to_change_s == 0.0


def test_bad_heads_commands_are_refused(make_world):
    w = make_world("arterial_signal")
    with pytest.raises(SimError, match="no intersection 7"):
        w.set_signal_heads(7, {2: (SIGNAL_RED, 1.0)})
    with pytest.raises(SimError, match="no signal group 9"):
        w.set_signal_heads(1001, {9: (SIGNAL_RED, 1.0)})
    with pytest.raises(SimError, match="state 5"):
        w.set_signal_heads(1001, {2: (5, 1.0)})
    w.set_signal_heads(1001, {2: (SIGNAL_GREEN, math.nan)})
    assert math.isinf(_group2(w).time_to_change_s)


def test_robotic_vehicle_running_red_is_a_violation_humans_stop(make_world):
    w = make_world("arterial_signal")
    w.set_signal_heads(1001, {2: (SIGNAL_RED, 60.0), 4: (SIGNAL_GREEN, 60.0)})
    w.add_vehicle(human("driver", 1, 500.0, 15.0))
    w.add_vehicle(carma("veh1", 0, 520.0, 15.0, VehicleDynamics(actuator_lag_s=0.0)))
    events = []
    for _ in range(300):
        if "veh1" in w.vehicle_ids:  # the robot ignores the light (and leaves the road at 900 m)
            w.set_actuator_command("veh1", MODE_ACCEL, accel_mps2=0.0)
        w.step()
        events += [e for e in w.drain_events() if e.kind == "red_violation"]
    assert [e.vehicle_ids for e in events] == [("veh1",)]
    assert w.red_violations == [{"vehicle": "veh1", "kind": "carma", "intersection_id": 1001, "group_id": 2,
                                 "lane": 0, "time_s": pytest.approx(5.4, abs=0.11), "speed_mps": 15.0}]
    assert state(w, "driver").speed_mps < 0.1 and state(w, "driver").s_m < 600.0
    # crossing on green is no violation
    w.set_signal_heads(1001, {2: (SIGNAL_GREEN, 60.0)})
    run(w, 10.0)
    assert state(w, "driver").s_m > 600.0 and len(w.red_violations) == 1
