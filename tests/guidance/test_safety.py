"""The forward-collision guard (pure): the safe-distance model, levels, hysteresis, latches."""

from __future__ import annotations

import math

import pytest

from carma.guidance.maneuvers import LongitudinalCommand
from carma.guidance.safety import (
    ForwardCollisionGuard,
    GuardError,
    GuardInput,
    GuardObject,
    GuardParams,
    InterventionLevel,
    min_future_gap_m,
    required_decel_mps2,
    safe_gap_m,
)

P = GuardParams(response_time_s=0.8, comfort_decel_mps2=3.0, max_decel_mps2=8.0, standstill_m=2.0)
CRUISE = LongitudinalCommand(25.0, 2.0, max_decel_mps2=2.4)


def ahead(gap: float, speed: float, *, id_: int = 1, lane: int = 1, crosstrack: float = 0.0,
          crosstrack_speed: float = 0.0) -> GuardObject:
    return GuardObject(id_, gap, speed, lane, crosstrack, 1.8, crosstrack_speed)


def inputs(now: float, speed: float, objects=(), command=CRUISE, accel: float = 0.0) -> GuardInput:
    return GuardInput(now_s=now, host_speed_mps=speed, host_accel_mps2=accel, host_crosstrack_m=0.0,
                      path_lanes=frozenset({1}), objects=tuple(objects), command=command)


# --------------------------------------------------------------------- the model
def _sampled_min_gap(gap, v_h, a, v_o, b_o, rho, d, dt=1e-3, horizon=60.0):
    """The same future by time stepping (an independent check of the closed form)."""
    x_h = x_o = 0.0
    best = gap
    t = 0.0
    while t < horizon:
        acc_h = a if t < rho else -d
        if v_h <= 0.0 and acc_h <= 0.0:
            acc_h = 0.0
        acc_o = -b_o if v_o > 0.0 else 0.0
        x_h += max(v_h * dt + 0.5 * acc_h * dt * dt, 0.0) if acc_h < 0.0 else v_h * dt + 0.5 * acc_h * dt * dt
        x_o += max(v_o * dt + 0.5 * acc_o * dt * dt, 0.0)
        v_h = max(v_h + acc_h * dt, 0.0)
        v_o = max(v_o + acc_o * dt, 0.0)
        t += dt
        best = min(best, gap + x_o - x_h)
        if v_h == 0.0 and v_o == 0.0:
            break
    return best


@pytest.mark.parametrize("case", [
    (40.0, 25.0, 0.0, 20.0, 0.0, 0.8, 3.0),    # slower leader at constant speed
    (40.0, 25.0, 1.0, 25.0, 6.0, 0.8, 4.0),    # leader braking hard, host accelerating
    (15.0, 10.0, -1.0, 12.0, 2.0, 0.5, 0.0),   # host not braking after the response time
    (60.0, 30.0, 0.0, 5.0, 0.0, 1.2, 8.0),     # closing fast on a crawling vehicle
    (30.0, 20.0, 0.5, 30.0, 9.0, 0.0, 2.0),    # no response time
])
def test_min_future_gap_matches_time_stepping(case) -> None:
    assert min_future_gap_m(*case) == pytest.approx(_sampled_min_gap(*case), abs=0.05)


def test_only_the_worst_object_sets_the_need() -> None:
    # three objects in lane: the guard reports the largest need, as if each had been solved
    objects = [ahead(70.0, 20.0, id_=1), ahead(30.0, 18.0, id_=2), ahead(50.0, 10.0, id_=3)]
    decision = ForwardCollisionGuard(P).step(inputs(0.0, 25.0, objects))
    needs = {o.id: required_decel_mps2(o.gap_m, 25.0, 0.0, o.speed_mps, 0.0, P.response_time_s,
                                       P.standstill_m, P.max_decel_mps2) for o in objects}
    worst = max(needs, key=needs.get)
    assert decision.object_id == worst and decision.needed_decel_mps2 == needs[worst]


def test_rss_safe_distance_to_a_stationary_object() -> None:
    # v*rho + v^2 / (2 b) + standstill: 30 * 0.8 + 900 / 16 + 2
    assert safe_gap_m(30.0, 0.0, 0.0, 0.0, 0.8, 2.0, 8.0) == pytest.approx(82.25)


def test_rss_counts_the_acceleration_during_the_response_time() -> None:
    v1 = 20.0 + 2.0 * 0.8
    expected = 20.0 * 0.8 + 0.5 * 2.0 * 0.8**2 + v1**2 / (2 * 6.0) + 2.0
    assert safe_gap_m(20.0, 2.0, 0.0, 0.0, 0.8, 2.0, 6.0) == pytest.approx(expected)


def test_equal_speeds_and_equal_braking_need_only_the_response_distance() -> None:
    assert safe_gap_m(30.0, 0.0, 30.0, 8.0, 0.8, 2.0, 8.0) == pytest.approx(30.0 * 0.8 + 2.0)


def test_needed_deceleration_behind_a_slower_leader_is_the_relative_motion_one() -> None:
    # leader at constant 10 m/s: closing 20 m/s, 16 m lost in the response time
    assert required_decel_mps2(50.0, 30.0, 0.0, 10.0, 0.0, 0.8, 2.0, 8.0) == pytest.approx(400 / (2 * 32), rel=1e-6)


def test_no_braking_needed_behind_a_faster_or_equal_leader() -> None:
    assert required_decel_mps2(20.0, 25.0, 0.0, 25.0, 0.0, 0.8, 2.0, 8.0) == 0.0
    assert required_decel_mps2(20.0, 25.0, 0.0, 30.0, 0.0, 0.8, 2.0, 8.0) == 0.0


def test_unavoidable_is_infinite() -> None:
    assert required_decel_mps2(10.0, 30.0, 0.0, 0.0, 0.0, 0.8, 2.0, 8.0) == math.inf


def test_min_future_gap_with_both_stopping() -> None:
    # host 20 m/s, 0.5 s lag, brakes 5; object 10 m/s braking 5: stop positions 10+40 vs 10
    assert min_future_gap_m(30.0, 20.0, 0.0, 10.0, 5.0, 0.5, 5.0) == pytest.approx(30.0 + 10.0 - 50.0)


def test_needed_deceleration_grows_with_the_leader_braking() -> None:
    soft = required_decel_mps2(41.0, 30.0, 0.0, 30.0, 2.0, 0.8, 2.0, 8.0)
    hard = required_decel_mps2(41.0, 30.0, 0.0, 30.0, 8.0, 0.8, 2.0, 8.0)
    assert 0.0 < soft < 3.0 < hard < 8.0


# --------------------------------------------------------------------- the guard
def test_clear_road_passes_the_command_through() -> None:
    guard = ForwardCollisionGuard(P)
    decision = guard.step(inputs(0.0, 25.0))
    assert decision.level is InterventionLevel.NONE and decision.command == CRUISE and not decision.safety_override


def test_nothing_to_send_without_a_command_and_without_danger() -> None:
    assert ForwardCollisionGuard(P).step(inputs(0.0, 25.0, command=None)).command is None


def test_steady_following_at_the_acc_gap_is_not_an_intervention() -> None:
    guard = ForwardCollisionGuard(P)
    for k in range(20):
        decision = guard.step(inputs(0.1 * k, 29.0, [ahead(5.0 + 1.2 * 29.0, 29.0)]))
    assert decision.level is InterventionLevel.NONE


def test_closing_on_a_slower_vehicle_brakes_harder_than_comfort() -> None:
    decision = ForwardCollisionGuard(P).step(inputs(0.0, 30.0, [ahead(50.0, 10.0)]))
    assert decision.level is InterventionLevel.BRAKE and decision.safety_override
    assert decision.command.speed_mps < 30.0 and P.comfort_decel_mps2 < decision.command.decel_limit_mps2 <= 8.0
    assert decision.object_id == 1 and decision.gap_m == 50.0
    assert decision.safe_gap_m < 50.0  # full braking from here would still keep standstill_m


def test_mild_closing_is_limited_at_comfort() -> None:
    decision = ForwardCollisionGuard(P).step(inputs(0.0, 20.0, [ahead(20.0, 12.0)]))
    assert decision.level is InterventionLevel.LIMIT
    assert decision.command.decel_limit_mps2 <= P.comfort_decel_mps2


def test_an_unavoidable_conflict_is_an_emergency_stop_at_full_braking() -> None:
    decision = ForwardCollisionGuard(P).step(inputs(0.0, 30.0, [ahead(40.0, 0.0)]))
    assert decision.level is InterventionLevel.EMERGENCY_STOP
    assert decision.command.speed_mps == 0.0 and decision.command.decel_limit_mps2 == 8.0


def test_emergency_stop_holds_until_stopped_and_says_so() -> None:
    guard = ForwardCollisionGuard(P)
    guard.step(inputs(0.0, 30.0, [ahead(40.0, 0.0)]))
    held = guard.step(inputs(0.1, 29.0, [ahead(80.0, 30.0)]))  # the danger went away: still stopping
    assert held.level is InterventionLevel.EMERGENCY_STOP and not held.stopped
    done = guard.step(inputs(0.2, 0.0, [ahead(80.0, 30.0)]))
    assert done.level is InterventionLevel.EMERGENCY_STOP and done.stopped
    assert guard.step(inputs(0.3, 0.0, [ahead(80.0, 30.0)])).level is InterventionLevel.NONE


def test_contact_with_an_object_in_path_is_a_collision_and_latches() -> None:
    guard = ForwardCollisionGuard(P)
    decision = guard.step(inputs(0.0, 5.0, [ahead(0.0, 0.0)]))
    assert decision.level is InterventionLevel.COLLISION and decision.command.speed_mps == 0.0
    assert guard.step(inputs(0.1, 0.0, [])).level is InterventionLevel.COLLISION
    guard.reset()
    assert guard.step(inputs(0.2, 0.0, [])).level is InterventionLevel.NONE


def test_a_vehicle_beside_the_host_is_not_a_collision() -> None:
    beside = ahead(-2.0, 25.0, lane=2, crosstrack=3.7)
    assert ForwardCollisionGuard(P).step(inputs(0.0, 25.0, [beside])).level is InterventionLevel.NONE


def test_objects_in_other_lanes_are_ignored_unless_cutting_in() -> None:
    still = ahead(16.0, 17.0, lane=2, crosstrack=3.7)
    assert ForwardCollisionGuard(P).step(inputs(0.0, 25.0, [still])).level is InterventionLevel.NONE
    cutting = ahead(16.0, 17.0, lane=2, crosstrack=3.0, crosstrack_speed=-1.5)
    decision = ForwardCollisionGuard(P).step(inputs(0.0, 25.0, [cutting]))
    assert decision.level >= InterventionLevel.BRAKE and "cutting in" in decision.reason


def test_the_lane_being_entered_is_in_path() -> None:
    target = ahead(20.0, 5.0, lane=2, crosstrack=3.7)
    guard_input = GuardInput(0.0, 25.0, 0.0, 0.0, frozenset({1, 2}), (target,), CRUISE)
    assert ForwardCollisionGuard(P).step(guard_input).level >= InterventionLevel.BRAKE


def test_a_leader_braking_hard_is_noticed_from_its_speed_change() -> None:
    guard = ForwardCollisionGuard(P)
    gap, v_lead = 5.0 + 1.2 * 29.0, 29.0
    levels = []
    for k in range(15):  # the leader brakes at 8 m/s^2; the host has not reacted yet
        levels.append(guard.step(inputs(0.1 * k, 29.0, [ahead(gap, v_lead)])).level)
        v_lead -= 0.8
        gap -= (29.0 - v_lead) * 0.1
    assert levels[0] is InterventionLevel.NONE and max(levels) >= InterventionLevel.BRAKE


def test_hysteresis_holds_a_level_for_release_s() -> None:
    guard = ForwardCollisionGuard(GuardParams(release_s=1.0))
    assert guard.step(inputs(0.0, 30.0, [ahead(50.0, 10.0)])).level is InterventionLevel.BRAKE
    assert guard.step(inputs(0.5, 30.0, [])).level is InterventionLevel.BRAKE
    assert guard.step(inputs(1.1, 30.0, [])).level is InterventionLevel.NONE


def test_the_guard_only_lowers_a_command() -> None:
    slow = LongitudinalCommand(2.0, 2.0, max_decel_mps2=3.0)
    decision = ForwardCollisionGuard(P).step(inputs(0.0, 20.0, [ahead(40.0, 12.0)], command=slow))
    assert decision.command.speed_mps == 2.0 and decision.command.decel_limit_mps2 >= 3.0


def test_without_a_plan_command_the_guard_still_brakes() -> None:
    decision = ForwardCollisionGuard(P).step(inputs(0.0, 30.0, [ahead(50.0, 10.0)], command=None))
    assert decision.command is not None and decision.command.speed_mps < 30.0


@pytest.mark.parametrize("field, value", [("response_time_s", -1.0), ("max_decel_mps2", 0.0),
                                          ("comfort_decel_mps2", 9.0), ("limit_fraction", 0.0),
                                          ("brake_margin", 0.5)])
def test_bad_settings_are_refused(field, value) -> None:
    with pytest.raises(GuardError, match=field.split("_")[0]):
        GuardParams(**{field: value})


def test_braking_under_way_and_commanded_counts_through_the_actuator_lag() -> None:
    guard = ForwardCollisionGuard(GuardParams(response_time_s=0.8, actuator_lag_s=0.5))
    brake = LongitudinalCommand(20.0, 2.5, max_decel_mps2=2.5)  # at 25 m/s: a 2.5 m/s^2 demand
    a = guard.response_accel_mps2(inputs(0.0, 25.0, command=brake, accel=-1.0))
    expected = -2.5 + (-1.0 + 2.5) * (0.5 / 0.8) * (1.0 - math.exp(-0.8 / 0.5))
    assert a == pytest.approx(expected) and -2.5 < a < -1.0
    # not yet braking, or a command that releases the brake: no credit (the old rule)
    assert guard.response_accel_mps2(inputs(0.0, 25.0, command=brake, accel=0.3)) == pytest.approx(0.3)
    release = LongitudinalCommand(25.5, 2.5)
    assert guard.response_accel_mps2(inputs(0.0, 25.0, command=release, accel=-1.0)) == 0.0
    lighter = LongitudinalCommand(24.5, 2.5, max_decel_mps2=2.5)  # 0.5 m/s^2 demand, braking 1.0 now
    assert guard.response_accel_mps2(inputs(0.0, 25.0, command=lighter, accel=-1.0)) == -1.0
    assert guard.response_accel_mps2(inputs(0.0, 25.0, command=None, accel=-1.0)) == 0.0


def test_a_platoon_follower_braking_with_its_leader_needs_no_intervention() -> None:
    """0.6 s + 2 m at 25 m/s behind a leader braking at 2.3 m/s^2, the follower already braking
    at 2.0 and commanded 2.3: within the comfort envelope, where the old rule (no credit for
    braking under way) asked for more than the LIMIT threshold."""
    p = GuardParams(response_time_s=0.8, actuator_lag_s=0.5)
    brake = LongitudinalCommand(25.0 - 2.3, 2.5, max_decel_mps2=2.5)
    credited = ForwardCollisionGuard(p).response_accel_mps2(inputs(0.0, 25.0, command=brake, accel=-2.0))
    need_new = required_decel_mps2(17.0, 25.0, credited, 24.6, 2.3, 0.8, 2.0, 8.0)
    need_old = required_decel_mps2(17.0, 25.0, 0.0, 24.6, 2.3, 0.8, 2.0, 8.0)
    assert need_new < p.limit_fraction * p.comfort_decel_mps2 < need_old
