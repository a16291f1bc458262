"""Footprint overlap (oriented rectangles) and collision events."""

import math

import numpy as np
import pytest
from conftest import carma, human, state

from carma.sim.collision import overlapping_pairs, rectangles_overlap
from carma.sim.events import SpeedDisturbance
from carma.sim.vehicles import VehicleDynamics
from carma.sim.world import MODE_ACCEL


def _overlap(c2, yaw2, c1=(0.0, 0.0), yaw1=0.0, size1=(4.0, 2.0), size2=(4.0, 2.0)):
    return bool(rectangles_overlap(np.array([c1]), np.array([yaw1]), np.array([size1[0]]),
                                   np.array([size1[1]]), np.array([c2]), np.array([yaw2]),
                                   np.array([size2[0]]), np.array([size2[1]]))[0])


@pytest.mark.parametrize("c2, yaw2, expected", [
    ((3.9, 0.0), 0.0, True),          # nose to tail, overlapping by 0.1 m
    ((4.1, 0.0), 0.0, False),         # 0.1 m apart
    ((0.0, 1.9), 0.0, True),          # side by side, touching sides overlap
    ((0.0, 2.1), 0.0, False),
    ((3.0, 3.0), math.pi / 4, False),  # diagonal neighbour: bounding circles overlap, boxes do not
    ((2.5, 1.5), math.pi / 2, True),  # T-bone
    ((0.0, 0.0), 1.0, True),          # same place
])
def test_rectangles_overlap_cases(c2, yaw2, expected):
    assert _overlap(c2, yaw2) is expected


def test_separating_axis_of_the_rotated_box_matters():
    # the first box's axes do not separate these, only the rotated box's axis does
    assert _overlap((3.5, 2.5), math.radians(40.0), size2=(4.0, 1.0)) is False


def test_overlapping_pairs_returns_sorted_index_pairs():
    centres = np.array([[0.0, 0.0], [100.0, 0.0], [3.0, 0.0], [103.5, 0.5], [50.0, 50.0]])
    yaw = np.zeros(5)
    pairs = overlapping_pairs(centres, yaw, np.full(5, 4.0), np.full(5, 2.0))
    assert pairs == [(0, 2), (1, 3)]


def test_rear_end_collision_is_reported_once_and_vehicles_stop(make_world):
    w = make_world()
    w.add_vehicle(human("stopped", 1, 600.0, 0.0))
    w.schedule(SpeedDisturbance("stopped", 0.0, 0.0, hold_s=1e4))
    w.add_vehicle(carma("veh1", 1, 540.0, 15.0, VehicleDynamics(actuator_lag_s=0.0)))
    collisions = []
    for _ in range(100):
        w.set_actuator_command("veh1", MODE_ACCEL, accel_mps2=0.0)  # robot ignores the car
        w.step()
        collisions += [e for e in w.drain_events() if e.kind == "collision"]
    assert len(collisions) == 1 and w.collision_count == 1
    assert set(collisions[0].vehicle_ids) == {"stopped", "veh1"}
    assert collisions[0].data["relative_speed_mps"] == pytest.approx(15.0)
    assert collisions[0].time_s == pytest.approx(3.7, abs=0.11)  # 55.2 m gap at 15 m/s
    assert state(w, "veh1").crashed and state(w, "veh1").speed_mps == 0.0


def test_collision_policy_continue_lets_vehicles_drive_on(make_world):
    w = make_world(collision_policy="continue")
    w.add_vehicle(human("slow", 1, 600.0, 5.0, desired_mps=5.0))
    w.add_vehicle(carma("veh1", 1, 590.0, 15.0, VehicleDynamics(actuator_lag_s=0.0)))
    for _ in range(30):
        w.set_actuator_command("veh1", MODE_ACCEL, accel_mps2=0.0)
        w.step()
    assert w.collision_count == 1
    assert state(w, "veh1").speed_mps == pytest.approx(15.0)


def test_vehicles_in_adjacent_lanes_do_not_collide(make_world):
    w = make_world()
    w.add_vehicle(human("a", 0, 600.0, 20.0, desired_mps=20.0))
    w.add_vehicle(human("b", 1, 600.0, 20.0, desired_mps=20.0))
    for _ in range(50):
        w.step()
    assert w.collision_count == 0
