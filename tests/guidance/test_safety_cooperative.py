"""The forward-collision guard judging the plan: a plan that already brakes enough, and the
cooperative envelope of a platoon member's CACC (docs/SAFETY.md, "Plans that already brake").

The seed-1 case is the situation ``bench_platoon.py --seeds 1`` met at 62.2 s before the
change: the first follower at 15.4 m, 22.85 vs 21.29 m/s, braking at 1.88 m/s^2 on a CACC
command of -2.25 m/s^2, behind a leader the guard has seen decelerate at about 2.4 m/s^2.
"""

from __future__ import annotations

import math

import pytest

from carma.core.vehicle import VehicleCharacteristics
from carma.guidance.maneuvers import LongitudinalCommand
from carma.guidance.params import GuidanceParams
from carma.guidance.plugins.services import RoadwayObject, VehicleState
from carma.guidance.safety import (
    ForwardCollisionGuard,
    GuardInput,
    GuardObject,
    GuardParams,
    InterventionLevel,
)
from carma.guidance.supervisor import SafetySupervisor

# the car of data/vehicles (what guidance builds for it: rho = 0.5 s lag + 0.3 s)
P = GuardParams(response_time_s=0.8, actuator_lag_s=0.5, comfort_decel_mps2=3.0, max_decel_mps2=8.0,
                standstill_m=2.0)
LEAD = 7


def _command(host_speed: float, accel: float) -> LongitudinalCommand:
    """A speed command whose speed-loop demand (gain 1 /s) is ``accel`` (the CACC's form; its
    2.5 m/s^2 limit, or comfort for a plan asking more)."""
    return LongitudinalCommand(host_speed + accel, 2.5, max_decel_mps2=max(2.5, -accel))


def _seed1(cooperative: bool, plan_accel: float, *, final_gap: float = 15.4, host_accel: float = -1.88,
           others: tuple[GuardObject, ...] = ()) -> tuple:
    """The guard after 4 s of a leader braking at 2.4 m/s^2 ahead of a braking follower; the
    last step (4.0 s, with ``others`` added) is the seed-1 state.  Returns (guard, last decision)."""
    guard = ForwardCollisionGuard(P)
    decision = None
    steps = 40
    for k in range(steps + 1):
        t = k * 0.1
        back = (steps - k) * 0.1
        obj = GuardObject(LEAD, final_gap + 1.56 * back, 21.29 + 2.4 * back, 1, 0.0)
        host_speed = 22.85 + 1.88 * back
        ids = frozenset({LEAD}) if cooperative else frozenset()
        objects = (obj,) + (others if k == steps else ())
        decision = guard.step(GuardInput(t, host_speed, host_accel, 0.0, frozenset({1}), objects,
                                         _command(host_speed, plan_accel), ids))
    return guard, decision


def test_the_seed_1_need_is_in_the_limit_band_of_the_standard_envelope() -> None:
    _, decision = _seed1(False, -2.25)
    assert 0.8 * 3.0 < decision.needed_decel_mps2 <= 3.0
    assert decision.level is InterventionLevel.LIMIT  # a vehicle without CACC: as before
    assert decision.safety_override and decision.decel_mps2 > 2.4


def test_a_cacc_plan_that_brakes_enough_passes() -> None:
    _, decision = _seed1(True, -2.25)
    need = decision.needed_decel_mps2
    assert 2.4 < need <= 3.0
    # the plan is sure of 2.18 m/s^2 by the end of the response time: at least 80 % of the need
    assert decision.plan_decel_mps2 == pytest.approx(2.25 - 0.37 * math.exp(-0.8 / 0.5), abs=1e-9)
    assert decision.plan_decel_mps2 >= 0.8 * need
    assert decision.level is InterventionLevel.NONE and not decision.safety_override
    assert decision.cooperative


def test_a_cacc_plan_that_does_not_brake_enough_is_limited() -> None:
    _, decision = _seed1(True, -1.2)  # brakes less than now: sure of 1.2 m/s^2 only
    assert decision.plan_decel_mps2 == pytest.approx(1.2)
    assert decision.level is InterventionLevel.LIMIT and decision.safety_override
    assert decision.command.speed_mps < _command(22.85, -1.2).speed_mps


def test_a_cacc_plan_that_cruises_is_limited() -> None:
    _, decision = _seed1(True, 0.5)
    assert decision.plan_decel_mps2 == 0.0 and decision.level is InterventionLevel.LIMIT


def test_above_comfort_the_cooperative_envelope_is_the_standard_one() -> None:
    # 3 m closer: the need exceeds comfort, which no plan can command; BRAKE for both
    _, coop = _seed1(True, -2.25, final_gap=5.0)
    _, plain = _seed1(False, -2.25, final_gap=5.0)
    assert coop.needed_decel_mps2 > 3.0
    assert coop.level is plain.level is InterventionLevel.BRAKE
    assert coop.command == plain.command


def test_a_plan_that_covers_the_need_passes_only_when_followed_cooperatively() -> None:
    # a plan asking for 3 m/s^2 (2.77 sure by the end of the response time) covers a need in
    # the LIMIT band: it passes for a CACC member, while without cooperation the standard
    # envelope is kept exactly (an ACC plan: LIMIT, as before)
    plan = LongitudinalCommand(22.85 - 3.0, 2.5, max_decel_mps2=3.0)
    _, decision = _seed1(True, -3.0, final_gap=13.0)
    assert decision.command == plan
    assert 2.4 < decision.needed_decel_mps2 <= decision.plan_decel_mps2
    assert decision.level is InterventionLevel.NONE and not decision.safety_override
    _, plain = _seed1(False, -3.0, final_gap=13.0)
    assert plain.needed_decel_mps2 == decision.needed_decel_mps2
    assert plain.level is InterventionLevel.LIMIT and plain.safety_override


def test_a_held_level_adds_no_braking_to_a_plan_that_covers_the_need() -> None:
    guard, first = _seed1(True, 0.5)  # a CACC command that did not brake: LIMIT
    assert first.level is InterventionLevel.LIMIT
    # 0.1 s later the plan brakes at 2.6 m/s^2, more than the need: the level is held for
    # release_s, the command is the plan's
    lead = GuardObject(LEAD, 15.4 - 0.156, 21.29 - 0.24, 1, 0.0)
    plan = _command(22.66, -2.6)
    held = guard.step(GuardInput(4.1, 22.66, -2.5, 0.0, frozenset({1}), (lead,), plan, frozenset({LEAD})))
    assert held.plan_decel_mps2 >= held.needed_decel_mps2 > 0.0
    assert held.level is InterventionLevel.LIMIT
    assert held.command.speed_mps == plan.speed_mps and held.decel_mps2 == 0.0
    # the same without cooperation: the standard held level brakes at 1.2 x the need
    guard, _ = _seed1(False, 0.5)
    plain = guard.step(GuardInput(4.1, 22.66, -2.5, 0.0, frozenset({1}), (lead,), plan))
    assert plain.level is InterventionLevel.LIMIT
    assert plain.decel_mps2 == pytest.approx(1.2 * plain.needed_decel_mps2)


def test_the_cooperative_envelope_does_not_cover_another_object() -> None:
    # the followed leader (need 2.49) passes; a slower car cutting in at 19 m, whose smaller
    # need (2.45) is still in the LIMIT band, decides
    cutter = GuardObject(9, 19.0, 14.0, 2, 1.2, crosstrack_speed_mps=-1.0)
    _, alone = _seed1(True, -2.25)
    _, decision = _seed1(True, -2.25, others=(cutter,))
    assert alone.level is InterventionLevel.NONE
    assert decision.object_id == 9 and not decision.cooperative
    assert 2.4 < decision.needed_decel_mps2 < alone.needed_decel_mps2
    assert decision.level is InterventionLevel.LIMIT


def test_a_leader_braking_at_8_is_caught_inside_the_cooperative_envelope() -> None:
    # platoon at 0.6 s + 2 m, 25 m/s; the leader brakes at 8 m/s^2, the CACC at its 2.5 limit
    guard = ForwardCollisionGuard(P)
    levels = []
    v_h, v_o, gap, a_h = 25.0, 25.0, 17.0, 0.0
    for k in range(30):
        t = k * 0.1
        obj = GuardObject(LEAD, gap, v_o, 1, 0.0)
        d = guard.step(GuardInput(t, v_h, a_h, 0.0, frozenset({1}), (obj,), _command(v_h, -2.5),
                                  frozenset({LEAD})))
        levels.append(d.level)
        v_o = max(v_o - 0.8, 0.0)
        a_h = max(a_h - 0.5, -2.5)
        gap += 0.1 * (v_o - v_h)
        v_h += 0.1 * a_h
    assert max(levels) >= InterventionLevel.EMERGENCY_STOP


# --------------------------------------------------------------------- the declaration
def _objects() -> list[RoadwayObject]:
    return [RoadwayObject(LEAD, 115.4, 0.0, 21.3, 1, bsm_id="0000abcd", gap_m=15.4),
            RoadwayObject(8, 200.0, 0.0, 25.0, 1, bsm_id="00001234", gap_m=100.0)]


class _Actions:
    def intervention(self, decision, host_speed_mps) -> None: ...
    def alert(self, level, text) -> None: ...
    def warn(self, text) -> None: ...
    def note(self, text) -> None: ...
    def takeover(self, text) -> None: ...
    def disengage(self) -> None: ...


def test_the_declaration_covers_the_followed_object_while_its_data_are_fresh() -> None:
    sup = SafetySupervisor(GuidanceParams(), VehicleCharacteristics(), _Actions())
    assert sup.cooperative_ids(10.0, _objects()) == frozenset()
    sup.declare_cooperative("0000ABCD", 9.85)
    assert sup.cooperative_ids(10.0, _objects()) == frozenset({LEAD})
    assert sup.cooperative_ids(10.15, _objects()) == frozenset({LEAD})  # 0.3 s old: still
    assert sup.cooperative_ids(10.2, _objects()) == frozenset()  # messages stopped: standard
    sup.declare_cooperative("0000abcd", 10.2)
    sup.declare_cooperative("", 0.0)
    assert sup.cooperative_ids(10.2, _objects()) == frozenset()


def test_the_cooperative_envelope_can_be_switched_off() -> None:
    params = GuidanceParams(guard_cooperative_max_age_s=0.0)
    sup = SafetySupervisor(params, VehicleCharacteristics(), _Actions())
    sup.declare_cooperative("0000abcd", 10.0)
    assert sup.cooperative_ids(10.0, _objects()) == frozenset()


def test_the_supervisor_hands_the_ids_to_the_guard() -> None:
    sup = SafetySupervisor(GuidanceParams(), VehicleCharacteristics(), _Actions())
    vehicle = VehicleState(downtrack_m=100.0, speed_mps=22.85, accel_mps2=-1.88, lane_index=1)
    sup.declare_cooperative("0000abcd", 0.0)
    seen = []
    original = sup.guard.step
    sup.guard.step = lambda inputs: seen.append(inputs.cooperative_ids) or original(inputs)
    sup.guarded(0.1, None, vehicle, _objects())
    sup.guarded(0.5, None, vehicle, _objects())
    assert seen == [frozenset({LEAD}), frozenset()]


def test_a_held_level_over_a_cooperative_plan_adds_no_braking_once_the_need_is_low() -> None:
    # LIMIT raised on a plan that did not brake; 0.1 s later the leader has eased (21.5 m/s)
    # and the need is below the threshold: the held level keeps its speed cap but adds no
    # braking to the CACC's (a standard held level brakes at 1.2 x the need)
    lead = GuardObject(LEAD, 15.4 - 0.135, 21.5, 1, 0.0)
    plan = _command(22.85, -0.5)
    guard, first = _seed1(True, 0.5)
    assert first.level is InterventionLevel.LIMIT
    held = guard.step(GuardInput(4.1, 22.85, 0.0, 0.0, frozenset({1}), (lead,), plan, frozenset({LEAD})))
    assert held.level is InterventionLevel.LIMIT and held.cooperative
    assert 0.0 < held.needed_decel_mps2 <= 2.4 and held.plan_decel_mps2 < 0.8 * held.needed_decel_mps2
    assert held.decel_mps2 == 0.0 and held.command.speed_mps == plan.speed_mps
    guard, _ = _seed1(False, 0.5)
    plain = guard.step(GuardInput(4.1, 22.85, 0.0, 0.0, frozenset({1}), (lead,), plan))
    assert plain.level is InterventionLevel.LIMIT
    assert plain.decel_mps2 == pytest.approx(1.2 * plain.needed_decel_mps2)
