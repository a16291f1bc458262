"""Engagement without a Context: the engage service, robot status, route events and alerts
move the guidance state machine through its own guards; engage blockers in order."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from carma.guidance.engagement import (
    Engagement,
    capability_problem,
    engage_blocker,
    route_problem,
)
from carma.guidance.state_machine import (
    ENGAGE_REQUESTED_STATES,
    GuidanceEvent,
    GuidanceState,
    GuidanceStateMachine,
)
from carma.msgs import carma_msgs


class Rig:
    def __init__(self, blocker: str = "") -> None:
        self.sm = GuidanceStateMachine()
        self.notes: list[str] = []
        self.armed: list[bool] = []
        self.refused = 0
        self.blocker = blocker
        self.engagement = Engagement(self.sm, self.notes.append, self.armed.append, lambda: self.blocker,
                                     self._refused, own_source="/veh1/guidance/guidance")

    def _refused(self) -> None:
        self.refused += 1

    def to(self, state: GuidanceState) -> Rig:
        path = {GuidanceState.DRIVERS_READY: [GuidanceEvent.FOUND_DRIVERS],
                GuidanceState.ACTIVE: [GuidanceEvent.FOUND_DRIVERS, GuidanceEvent.ACTIVATE],
                GuidanceState.ENGAGED: [GuidanceEvent.FOUND_DRIVERS, GuidanceEvent.ACTIVATE, GuidanceEvent.START_ROUTE],
                GuidanceState.INACTIVE: [GuidanceEvent.FOUND_DRIVERS, GuidanceEvent.ACTIVATE,
                                         GuidanceEvent.START_ROUTE, GuidanceEvent.ROBOT_DISABLED]}[state]
        for event in path:
            self.sm.handle(event)
        assert self.sm.state is state
        return self


def test_engage_requested_states_come_from_the_transition_table() -> None:
    assert ENGAGE_REQUESTED_STATES == {GuidanceState.ACTIVE, GuidanceState.ENGAGED}
    for state in (GuidanceState.DRIVERS_READY, GuidanceState.ACTIVE, GuidanceState.ENGAGED, GuidanceState.INACTIVE):
        assert Rig().to(state).sm.can_engage()
    assert not GuidanceStateMachine().can_engage()  # STARTUP
    shut = Rig().to(GuidanceState.ENGAGED).sm
    shut.handle(GuidanceEvent.SHUTDOWN)
    assert not shut.can_engage() and not shut.engage_requested


def test_engage_from_drivers_ready_activates_and_arms_the_controller() -> None:
    rig = Rig().to(GuidanceState.DRIVERS_READY)
    reply = rig.engagement.request(True)
    assert reply.success and "waiting for robotic control" in reply.message
    assert rig.sm.state is GuidanceState.ACTIVE and rig.armed == [True]
    rig.engagement.robot_status(robot_enabled=True, driver_override=False)
    assert rig.sm.state is GuidanceState.ENGAGED


def test_engage_when_already_armed_goes_straight_to_engaged() -> None:
    rig = Rig().to(GuidanceState.DRIVERS_READY)
    rig.engagement.robot_status(robot_enabled=True, driver_override=False)  # START_ROUTE ignored here
    assert rig.sm.state is GuidanceState.DRIVERS_READY
    assert rig.engagement.request(True).success
    assert rig.sm.state is GuidanceState.ENGAGED


def test_a_second_engage_request_is_answered_without_acting() -> None:
    rig = Rig().to(GuidanceState.ACTIVE)
    reply = rig.engagement.request(True)
    assert reply.success and reply.message == "already ACTIVE" and rig.armed == []


def test_a_blocked_engage_request_is_refused_with_the_reason() -> None:
    rig = Rig(blocker="no active route: select and start a route first").to(GuidanceState.DRIVERS_READY)
    reply = rig.engagement.request(True)
    assert not reply.success and reply.message == "cannot engage: no active route: select and start a route first"
    assert rig.refused == 1 and rig.sm.state is GuidanceState.DRIVERS_READY and rig.armed == []


@pytest.mark.parametrize("state", [GuidanceState.ACTIVE, GuidanceState.ENGAGED, GuidanceState.INACTIVE])
def test_disengage_where_the_machine_allows_it(state: GuidanceState) -> None:
    rig = Rig().to(state)
    reply = rig.engagement.request(False)
    assert reply.success and reply.message == "disengaged"
    assert rig.sm.state is GuidanceState.DRIVERS_READY and rig.notes == ["operator disengaged"]


def test_disengage_when_not_engaged_changes_nothing() -> None:
    rig = Rig().to(GuidanceState.DRIVERS_READY)
    assert rig.engagement.request(False).message == "not engaged (DRIVERS_READY)"
    assert rig.notes == []


def test_driver_override_and_robot_release_take_guidance_out_of_engaged() -> None:
    rig = Rig().to(GuidanceState.ACTIVE)
    rig.engagement.robot_status(True, False)
    assert rig.sm.state is GuidanceState.ENGAGED
    rig.engagement.robot_status(True, True)
    assert rig.sm.state is GuidanceState.INACTIVE and rig.notes == ["driver override"]
    rig.engagement.robot_status(True, False)  # armed again: back to ENGAGED
    assert rig.sm.state is GuidanceState.ENGAGED
    rig.engagement.robot_status(False, False)
    assert rig.sm.state is GuidanceState.INACTIVE


def test_route_events_and_alerts_map_to_guidance_events() -> None:
    rig = Rig().to(GuidanceState.ENGAGED)
    rig.engagement.route_event(carma_msgs.RouteEvent.LEFT_ROUTE, "loop")
    assert rig.sm.state is GuidanceState.DRIVERS_READY and rig.notes[-1] == "route loop: left_route"
    rig.engagement.system_alert(carma_msgs.SystemAlert.FATAL, "/veh1/guidance/guidance", "own alert")
    assert rig.sm.state is GuidanceState.DRIVERS_READY  # guidance's own alerts are ignored
    rig.engagement.system_alert(carma_msgs.SystemAlert.WARNING, "/veh1/radar", "noisy")
    assert rig.sm.state is GuidanceState.DRIVERS_READY
    rig.engagement.system_alert(carma_msgs.SystemAlert.FATAL, "/veh1/im", "controller lost")
    assert rig.sm.state is GuidanceState.SHUTDOWN and rig.notes[-1] == "/veh1/im: controller lost"


def test_engage_blockers_in_order() -> None:
    sm = Rig().to(GuidanceState.DRIVERS_READY).sm
    following = SimpleNamespace(state=carma_msgs.RouteState.FOLLOWING_ROUTE, position_valid=True)
    assert engage_blocker(sm, "collision: x", "no radar", following, ["Cruising"]) == "collision: x"
    assert engage_blocker(sm, "", "no radar", following, ["Cruising"]) == "no radar"
    assert engage_blocker(GuidanceStateMachine(), "", "", following, ["Cruising"]) == "cannot engage in state STARTUP"
    assert engage_blocker(sm, "", "", None, ["Cruising"]) == route_problem(None)
    assert engage_blocker(sm, "", "", following, []) == "no guidance plug-in is active and available"
    assert engage_blocker(sm, "", "", following, ["Cruising"]) == ""
    lost = SimpleNamespace(state=carma_msgs.RouteState.FOLLOWING_ROUTE, position_valid=False)
    assert route_problem(lost) == "the host is not located on the route"


def test_capability_problem_names_what_is_missing() -> None:
    assert capability_problem(None, drivers_ready_at_start=True) == ""
    assert "no capability report" in capability_problem(None, drivers_ready_at_start=False)
    caps = SimpleNamespace(position=True, forward_sensing=False, lon_control=True,
                           reasons=["forward_sensing: radar silent", "lat_control: steering off"])
    assert capability_problem(caps, False) == "forward_sensing: radar silent"
    caps.reasons = []
    assert capability_problem(caps, False) == "forward_sensing unavailable"
