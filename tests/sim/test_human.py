"""The simulated human driver of a CARMA vehicle: prompted lane changes."""

import pytest
from conftest import carma, human, run, state

from carma.sim.errors import InvalidValueError
from carma.sim.vehicles import HumanDriverParams
from carma.sim.world import ACTION_LANE_CHANGE_LEFT, ACTION_LANE_CHANGE_RIGHT, ACTION_TAKE_CONTROL

DRIVER = HumanDriverParams(reaction_time_s=1.0, reaction_jitter_s=0.0, lane_change_duration_s=4.0,
                           desired_speed_mps=25.0)


def _lane_change_times(world, seconds):
    times = {}
    for _ in range(int(round(seconds / world.config.step_s))):
        world.step()
        for e in world.drain_events():
            times.setdefault(e.kind, e.time_s)
    return times


def test_prompted_lane_change_starts_after_reaction_time(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 25.0, driver=DRIVER))
    run(w, 2.0)
    w.instruct("veh1", ACTION_LANE_CHANGE_LEFT)
    times = _lane_change_times(w, 8.0)
    assert times["lane_change_started"] == pytest.approx(3.0, abs=1e-6)
    assert times["lane_change_completed"] == pytest.approx(7.0, abs=0.11)
    assert state(w, "veh1").road_lane == 2
    assert state(w, "veh1").d_m == pytest.approx(2.5 * 3.7)


def test_lateral_motion_is_smooth_and_heading_follows_it(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 25.0, driver=DRIVER))
    w.instruct("veh1", ACTION_LANE_CHANGE_RIGHT)
    run(w, 2.5)  # 1 s reaction, then 1.5 s of a 4 s lane change
    t = state(w, "veh1")
    road_heading = 60.0
    assert 1.0 * 3.7 < t.d_m < 1.5 * 3.7
    assert t.heading_deg > road_heading  # turning right: clockwise of the road heading


def test_prompted_driver_waits_while_target_lane_occupied(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 25.0, driver=DRIVER))
    w.add_vehicle(human("beside", 2, 505.0, 25.0, desired_mps=25.0))  # alongside, left lane
    w.instruct("veh1", ACTION_LANE_CHANGE_LEFT)
    times = _lane_change_times(w, 10.0)
    assert "lane_change_started" not in times
    assert state(w, "veh1").road_lane == 1


def test_prompted_driver_goes_once_the_lane_clears(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 25.0, driver=DRIVER))
    w.add_vehicle(human("beside", 2, 505.0, 25.0, desired_mps=32.0))  # pulls away
    w.instruct("veh1", ACTION_LANE_CHANGE_LEFT)
    times = _lane_change_times(w, 20.0)
    assert times["lane_change_started"] > 2.0
    assert state(w, "veh1").road_lane == 2
    assert w.collision_count == 0


def test_prompt_abandoned_after_timeout(make_world):
    w = make_world()
    driver = HumanDriverParams(reaction_time_s=0.5, reaction_jitter_s=0.0, prompt_timeout_s=3.0,
                               desired_speed_mps=25.0)
    w.add_vehicle(carma("veh1", 2, 500.0, 25.0, driver=driver))
    w.instruct("veh1", ACTION_LANE_CHANGE_LEFT)  # there is no lane left of lane 2
    times = _lane_change_times(w, 5.0)
    assert times["lane_change_abandoned"] == pytest.approx(3.5, abs=0.11)


def test_take_control_instruction_disengages_after_the_take_over_reaction_time(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 25.0, driver=DRIVER))  # takeover_reaction_s 1.2 s by default
    w.instruct("veh1", ACTION_TAKE_CONTROL)
    for _ in range(11):  # 1.1 s: the robotic controller still drives
        w.set_actuator_command("veh1", 1, 25.0)
        w.step()
        assert not state(w, "veh1").driver_override
    w.instruct("veh1", ACTION_TAKE_CONTROL)  # asked again: the take-over already coming is not delayed
    w.set_actuator_command("veh1", 1, 25.0)
    w.step()
    w.step()
    t = state(w, "veh1")
    assert t.driver_override and not t.actuators_enabled


def test_take_over_reaction_time_is_validated():
    with pytest.raises(InvalidValueError, match="takeover_reaction_s"):
        HumanDriverParams(takeover_reaction_s=-1.0)


def test_reaction_time_jitter_comes_from_the_seed(make_world):
    def start_time(seed):
        w = make_world(seed=seed)
        w.add_vehicle(carma("veh1", 1, 500.0, 25.0,
                            driver=HumanDriverParams(reaction_time_s=1.0, reaction_jitter_s=1.0)))
        w.instruct("veh1", ACTION_LANE_CHANGE_LEFT)
        return _lane_change_times(w, 4.0)["lane_change_started"]
    assert start_time(3) == start_time(3)
    assert 1.0 <= start_time(3) <= 2.1
    assert {start_time(s) for s in range(1, 6)} != {start_time(3)}


# -- merging from low speed at a lane end (freeway_onramp: lane 0 ends at 700 m) ----------

def _standing_at_lane_end(make_world, follower_gap_m, follower_mps=27.0, driver=None):
    """veh1 stopped (human driving) at 690 m in the ending lane 0, one car in lane 1 behind it."""
    w = make_world(road="freeway_onramp")
    drv = driver or HumanDriverParams(reaction_time_s=0.5, reaction_jitter_s=0.0, lane_change_duration_s=3.0)
    w.add_vehicle(carma("veh1", 0, 690.0, 0.0, driver=drv))
    w.add_vehicle(human("follower", 1, 690.0 - 4.5 - follower_gap_m, follower_mps, desired_mps=follower_mps))
    return w


def test_human_merges_from_a_stop_into_a_gap_a_person_would_take(make_world):
    # 140 m behind at 27 m/s: IDM's desired gap (a full time headway plus the speed term)
    # refuses it, but the follower needs only ~2.3 m/s^2 after a 1 s reaction.
    w = _standing_at_lane_end(make_world, 140.0)
    times = _lane_change_times(w, 12.0)
    assert times["lane_change_started"] < 1.0  # the human leaves the ending lane on its own
    assert state(w, "veh1").road_lane == 1
    assert w.collision_count == 0


def test_human_from_a_stop_refuses_a_gap_too_short_to_brake_for(make_world):
    w = _standing_at_lane_end(make_world, 50.0)
    times = _lane_change_times(w, 1.5)
    assert "lane_change_started" not in times


def test_kinematic_gap_check_only_at_low_speed(make_world):
    # 80 m behind, host at 8.5 m/s: above low_speed_merge_mps the MOBIL (IDM) criterion rules
    w = make_world(road="freeway_onramp")
    drv = HumanDriverParams(reaction_time_s=0.5, reaction_jitter_s=0.0, low_speed_merge_mps=8.0)
    w.add_vehicle(carma("veh1", 0, 500.0, 8.5, driver=drv))
    w.add_vehicle(human("follower", 1, 500.0 - 4.5 - 80.0, 27.0, desired_mps=27.0))
    w.instruct("veh1", ACTION_LANE_CHANGE_LEFT)
    assert "lane_change_started" not in _lane_change_times(w, 1.0)
    w2 = make_world(road="freeway_onramp")
    w2.add_vehicle(carma("veh1", 0, 500.0, 8.5, driver=HumanDriverParams(
        reaction_time_s=0.5, reaction_jitter_s=0.0, low_speed_merge_mps=10.0)))
    w2.add_vehicle(human("follower", 1, 500.0 - 4.5 - 80.0, 27.0, desired_mps=27.0))
    w2.instruct("veh1", ACTION_LANE_CHANGE_LEFT)
    assert "lane_change_started" in _lane_change_times(w2, 1.0)


def test_low_speed_merge_parameters_are_validated():
    with pytest.raises(Exception, match="low_speed_merge_mps"):
        HumanDriverParams(low_speed_merge_mps=-1.0)
