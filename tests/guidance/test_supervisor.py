"""The safety supervisor without a Context: capability loss while engaged (warning, take-over,
comfort braking, disengage), lateral loss, and the guard's take-over and disengage rules."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from carma.core.vehicle import VehicleCharacteristics
from carma.guidance.executor import ExecutorOutput
from carma.guidance.maneuvers import LongitudinalCommand
from carma.guidance.params import GuidanceParams
from carma.guidance.plugins.services import RoadwayObject, VehicleState
from carma.guidance.safety import InterventionLevel
from carma.guidance.supervisor import SafetyCallbacks, SafetySupervisor, guard_objects

CAR = VehicleCharacteristics()


class Recorder:
    def __init__(self) -> None:
        self.events: list[tuple[str, object]] = []

    def callbacks(self) -> SafetyCallbacks:
        def rec(kind: str):
            return lambda *args: self.events.append((kind, args[0] if len(args) == 1 else args))

        return SafetyCallbacks(intervention=rec("intervention"), alert=rec("alert"), warn=rec("warn"),
                               note=rec("note"), takeover=rec("takeover"), disengage=lambda: self.events.append(
                                   ("disengage", None)))

    def kinds(self) -> list[str]:
        return [kind for kind, _ in self.events]


def caps(forward: bool = True, lateral: bool = True) -> SimpleNamespace:
    reasons = [] if forward else ["forward_sensing: radar silent"]
    return SimpleNamespace(position=True, forward_sensing=forward, lon_control=True, lat_control=lateral,
                           reasons=reasons)


def make(**params) -> tuple[SafetySupervisor, Recorder]:
    rec = Recorder()
    supervisor = SafetySupervisor(GuidanceParams(**params).with_vehicle(CAR), CAR, rec.callbacks())
    return supervisor, rec


def host(speed_mps: float = 20.0, downtrack_m: float = 100.0) -> VehicleState:
    return VehicleState(downtrack_m=downtrack_m, speed_mps=speed_mps, valid=True)


def plan_command(speed_mps: float = 20.0) -> ExecutorOutput:
    return ExecutorOutput(LongitudinalCommand(speed_mps, 2.0, False, 2.0), None)


def test_losing_forward_sensing_while_engaged_warns_slows_and_then_disengages() -> None:
    supervisor, rec = make(capability_fault_disengage_s=3.0)
    supervisor.on_capabilities(caps(forward=False), now=10.0, engaged=True)
    assert rec.kinds() == ["note", "warn", "alert", "takeover"]
    assert supervisor.takeover_requested and supervisor.capability_problem() == "forward_sensing: radar silent"
    decision = supervisor.guarded(11.0, plan_command(), host(20.0), ())
    # comfort braking below the plan's speed, not the plan
    assert decision.command.speed_mps < 20.0 and decision.command.decel_limit_mps2 == CAR.comfort_decel_mps2
    assert ("disengage", None) not in rec.events
    supervisor.guarded(13.0, plan_command(), host(15.0), ())
    assert rec.events[-1] == ("disengage", None)
    assert ("note", "guidance disengaged: forward_sensing: radar silent") in rec.events


def test_a_capability_lost_while_not_engaged_only_blocks_engaging() -> None:
    supervisor, rec = make()
    supervisor.on_capabilities(caps(forward=False), now=1.0, engaged=False)
    assert rec.events == [] and supervisor.capability_problem()
    supervisor.on_capabilities(caps(), now=2.0, engaged=False)
    assert supervisor.capability_problem() == ""


def test_losing_lateral_control_asks_for_takeover_once() -> None:
    supervisor, rec = make()
    supervisor.on_capabilities(caps(lateral=False), now=1.0, engaged=True)
    supervisor.on_capabilities(caps(lateral=False), now=2.0, engaged=True)
    assert rec.kinds() == ["alert", "takeover"]
    supervisor.on_capabilities(caps(), now=3.0, engaged=True)
    supervisor.on_capabilities(caps(lateral=False), now=4.0, engaged=True)
    assert rec.kinds() == ["alert", "takeover", "alert", "takeover"]


def test_an_obstacle_ahead_brakes_warns_and_asks_for_takeover() -> None:
    supervisor, rec = make()
    stopped_car = RoadwayObject(id=7, downtrack_m=130.0, crosstrack_m=0.0, speed_mps=0.0, lane_index=0,
                                length_m=4.5, width_m=1.8)
    decision = supervisor.guarded(1.0, plan_command(), host(20.0), (stopped_car,))
    assert decision.level >= InterventionLevel.BRAKE and decision.safety_override
    assert supervisor.safety_interventions == 1
    assert rec.kinds()[:3] == ["intervention", "warn", "alert"] and "takeover" in rec.kinds()
    supervisor.engaged()  # engaging again starts with a fresh guard and no take-over pending
    assert not supervisor.takeover_requested and supervisor.last_decision is None


def test_the_guard_can_be_switched_off() -> None:
    supervisor, rec = make(guard_enabled=False)
    assert supervisor.guarded(1.0, plan_command(), host(), ()) is None and rec.events == []


@pytest.mark.parametrize("downtrack_m, watched", [(99.0, True), (97.0, False), (150.0, True)])
def test_the_guard_watches_objects_not_behind_the_host(downtrack_m: float, watched: bool) -> None:
    obj = RoadwayObject(id=1, downtrack_m=downtrack_m, crosstrack_m=0.0, speed_mps=10.0, lane_index=0,
                        length_m=4.5, width_m=1.8)
    assert bool(guard_objects(host(downtrack_m=100.0), (obj,))) is watched
