"""Exhaustive state-machine tests: every state x every event, for guidance, arbitrator and plug-in lifecycle.

Expected outcomes are written out here independently of the transition tables in the code.
"""

from __future__ import annotations

import pytest

from carma.guidance.arbitrator import ArbitratorEvent as AE
from carma.guidance.arbitrator import ArbitratorState as AS
from carma.guidance.arbitrator import ArbitratorStateMachine
from carma.guidance.errors import PluginLifecycleError
from carma.guidance.plugins.lifecycle import PluginEvent as PE
from carma.guidance.plugins.lifecycle import PluginLifecycle, next_plugin_state
from carma.guidance.plugins.lifecycle import PluginState as PS
from carma.guidance.state_machine import GuidanceAction as GA
from carma.guidance.state_machine import GuidanceEvent as GE
from carma.guidance.state_machine import GuidanceState as GS
from carma.guidance.state_machine import GuidanceStateMachine

# ----------------------------------------------------------------- guidance

_PATH_TO = {
    GS.STARTUP: [],
    GS.DRIVERS_READY: [GE.FOUND_DRIVERS],
    GS.ACTIVE: [GE.FOUND_DRIVERS, GE.ACTIVATE],
    GS.ENGAGED: [GE.FOUND_DRIVERS, GE.ACTIVATE, GE.START_ROUTE],
    GS.INACTIVE: [GE.FOUND_DRIVERS, GE.ACTIVATE, GE.START_ROUTE, GE.ROBOT_DISABLED],
    GS.SHUTDOWN: [GE.SHUTDOWN],
}


def _expected_guidance(state: GS, event: GE) -> tuple[GS, GA | None]:
    if state is GS.SHUTDOWN:
        return state, None
    if event is GE.PANIC:
        return GS.SHUTDOWN, GA.PANIC_SHUTDOWN
    if event is GE.SHUTDOWN:
        return GS.SHUTDOWN, GA.SHUTDOWN
    if state is GS.STARTUP and event is GE.FOUND_DRIVERS:
        return GS.DRIVERS_READY, GA.INITIALIZE
    if state is GS.DRIVERS_READY and event is GE.ACTIVATE:
        return GS.ACTIVE, GA.ACTIVATE
    if state in (GS.ACTIVE, GS.INACTIVE) and event is GE.START_ROUTE:
        return GS.ENGAGED, GA.ENGAGE
    if state is GS.ENGAGED and event is GE.ROBOT_DISABLED:
        return GS.INACTIVE, GA.DEACTIVATE
    if state in (GS.ACTIVE, GS.INACTIVE, GS.ENGAGED) and event in (GE.LEFT_ROUTE, GE.DISENGAGE, GE.FINISH_ROUTE):
        return GS.DRIVERS_READY, GA.RESTART
    return state, None


@pytest.mark.parametrize("event", list(GE), ids=lambda e: e.value)
@pytest.mark.parametrize("state", list(GS), ids=lambda s: s.value)
def test_guidance_state_event(state: GS, event: GE) -> None:
    machine = GuidanceStateMachine()
    for step in _PATH_TO[state]:
        machine.handle(step)
    assert machine.state is state
    heard = []
    machine.add_listener(heard.append)
    transition = machine.handle(event)
    expected_state, expected_action = _expected_guidance(state, event)
    assert (transition.state, transition.action) == (expected_state, expected_action)
    assert machine.state is expected_state
    assert len(heard) == (1 if expected_action is not None else 0)


@pytest.mark.parametrize("event", list(GE), ids=lambda e: e.value)
@pytest.mark.parametrize("state", list(GS), ids=lambda s: s.value)
def test_guidance_can_matches_handle(state: GS, event: GE) -> None:
    machine = GuidanceStateMachine()
    for step in _PATH_TO[state]:
        machine.handle(step)
    predicted = machine.can(event)
    assert predicted is (_expected_guidance(state, event)[1] is not None)


# ----------------------------------------------------------------- arbitrator

_ARB_PATH = {
    AS.INIT: [],
    AS.INITIAL_PLANNING: [AE.INITIALIZE],
    AS.AWAITING_REPLAN: [AE.INITIALIZE, AE.FINISHED_TRAJECTORY_PLANNING],
    AS.NORMAL_REPLANNING: [AE.INITIALIZE, AE.FINISHED_TRAJECTORY_PLANNING, AE.TRAJECTORY_COMPLETION_ALERT],
    AS.REPLAN_DUE_TO_FAILED_TRAJECTORY: [AE.INITIALIZE, AE.FINISHED_TRAJECTORY_PLANNING,
                                         AE.TRAJECTORY_FAILED_EXECUTION],
    AS.REPLAN_AFTER_COMPLEX_TRAJECTORY: [AE.INITIALIZE, AE.EXECUTING_COMPLEX_TRAJECTORY,
                                         AE.COMPLEX_TRAJECTORY_COMPLETION_ALERT],
}

_PLANNING = (AS.INITIAL_PLANNING, AS.NORMAL_REPLANNING, AS.REPLAN_DUE_TO_FAILED_TRAJECTORY,
             AS.REPLAN_AFTER_COMPLEX_TRAJECTORY)


def _expected_arbitrator(state: AS, event: AE) -> AS:
    if event is AE.CLEAN_RESTART:
        return AS.INIT
    if state is AS.INIT:
        return AS.INITIAL_PLANNING if event is AE.INITIALIZE else state
    if state in _PLANNING:
        if event in (AE.FINISHED_TRAJECTORY_PLANNING, AE.EXECUTING_COMPLEX_TRAJECTORY):
            return AS.AWAITING_REPLAN
        return state
    # AWAITING_REPLAN
    return {
        AE.TRAJECTORY_COMPLETION_ALERT: AS.NORMAL_REPLANNING,
        AE.TRAJECTORY_FAILED_EXECUTION: AS.REPLAN_DUE_TO_FAILED_TRAJECTORY,
        AE.COMPLEX_TRAJECTORY_COMPLETION_ALERT: AS.REPLAN_AFTER_COMPLEX_TRAJECTORY,
    }.get(event, state)


@pytest.mark.parametrize("event", list(AE), ids=lambda e: e.value)
@pytest.mark.parametrize("state", list(AS), ids=lambda s: s.value)
def test_arbitrator_state_event(state: AS, event: AE) -> None:
    machine = ArbitratorStateMachine()
    for step in _ARB_PATH[state]:
        machine.handle(step)
    assert machine.state is state
    changed = machine.handle(event)
    expected = _expected_arbitrator(state, event)
    assert machine.state is expected
    assert changed is (expected is not state)
    assert machine.planning is (expected in _PLANNING)


# ----------------------------------------------------------------- plug-in lifecycle

_PLUGIN_EXPECTED = {
    (PS.UNINITIALIZED, PE.INITIALIZE): PS.INITIALIZING,
    (PS.UNINITIALIZED, PE.TERMINATE): PS.DESTROYED,
    (PS.INITIALIZING, PE.HOOK_DONE): PS.INITIALIZED,
    (PS.INITIALIZING, PE.HOOK_FAILED): PS.DESTROYING,
    (PS.INITIALIZED, PE.RESUME): PS.RESUMING,
    (PS.INITIALIZED, PE.TERMINATE): PS.DESTROYING,
    (PS.RESUMING, PE.HOOK_DONE): PS.RESUMED,
    (PS.RESUMING, PE.HOOK_FAILED): PS.DESTROYING,
    (PS.RESUMED, PE.LOOP): PS.LOOPING,
    (PS.RESUMED, PE.SUSPEND): PS.SUSPENDING,
    (PS.RESUMED, PE.TERMINATE): PS.DESTROYING,
    (PS.LOOPING, PE.LOOP): PS.LOOPING,
    (PS.LOOPING, PE.HOOK_FAILED): PS.DESTROYING,
    (PS.LOOPING, PE.SUSPEND): PS.SUSPENDING,
    (PS.LOOPING, PE.TERMINATE): PS.DESTROYING,
    (PS.SUSPENDING, PE.HOOK_DONE): PS.SUSPENDED,
    (PS.SUSPENDING, PE.HOOK_FAILED): PS.DESTROYING,
    (PS.SUSPENDED, PE.RESUME): PS.RESUMING,
    (PS.SUSPENDED, PE.TERMINATE): PS.DESTROYING,
    (PS.DESTROYING, PE.HOOK_DONE): PS.DESTROYED,
    (PS.DESTROYING, PE.HOOK_FAILED): PS.DESTROYED,
}

_PLUGIN_PATH = {
    PS.UNINITIALIZED: [],
    PS.INITIALIZING: [PE.INITIALIZE],
    PS.INITIALIZED: [PE.INITIALIZE, PE.HOOK_DONE],
    PS.RESUMING: [PE.INITIALIZE, PE.HOOK_DONE, PE.RESUME],
    PS.RESUMED: [PE.INITIALIZE, PE.HOOK_DONE, PE.RESUME, PE.HOOK_DONE],
    PS.LOOPING: [PE.INITIALIZE, PE.HOOK_DONE, PE.RESUME, PE.HOOK_DONE, PE.LOOP],
    PS.SUSPENDING: [PE.INITIALIZE, PE.HOOK_DONE, PE.RESUME, PE.HOOK_DONE, PE.SUSPEND],
    PS.SUSPENDED: [PE.INITIALIZE, PE.HOOK_DONE, PE.RESUME, PE.HOOK_DONE, PE.SUSPEND, PE.HOOK_DONE],
    PS.DESTROYING: [PE.INITIALIZE, PE.HOOK_DONE, PE.TERMINATE],
    PS.DESTROYED: [PE.TERMINATE],
}


@pytest.mark.parametrize("event", list(PE), ids=lambda e: e.value)
@pytest.mark.parametrize("state", list(PS), ids=lambda s: s.value)
def test_plugin_lifecycle_state_event(state: PS, event: PE) -> None:
    lifecycle = PluginLifecycle("probe")
    for step in _PLUGIN_PATH[state]:
        lifecycle.handle(step)
    assert lifecycle.state is state
    expected = _PLUGIN_EXPECTED.get((state, event))
    if expected is None:
        with pytest.raises(PluginLifecycleError, match=f"{event.value} is not allowed in state {state.value}"):
            lifecycle.handle(event)
        assert lifecycle.state is state
    else:
        assert lifecycle.handle(event) is expected
        assert next_plugin_state(state, event) is expected
