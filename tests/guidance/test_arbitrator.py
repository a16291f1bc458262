"""Arbitrator: horizon policy, plug-in order, requests, misbehaving plug-ins, retries."""

from __future__ import annotations

import pytest

import guidance_fakes as fakes
from carma.guidance.arbitrator import (
    Arbitrator,
    ArbitratorParams,
    HorizonParams,
    PlanningHorizon,
)
from carma.guidance.errors import GuidanceConfigError, PlanningError
from carma.guidance.plugins import PlanResponse, PluginServices, StrategicPlugin
from carma.guidance.plugins.manager import PluginManager
from carma.guidance.trajectory import IssueKind


def make(*plugin_classes, timer=None, params: ArbitratorParams | None = None, route=None):
    alerts: list[tuple[int, str]] = []
    route = route if route is not None else fakes.FlatRoute()
    manager = PluginManager(lambda name: PluginServices(name=name, route_provider=lambda: route),
                            alert=lambda level, text: alerts.append((int(level), text)))
    for cls in plugin_classes:
        manager.add(cls)
    manager.initialize_all()
    arbitrator = Arbitrator(manager, params or ArbitratorParams(), timer or fakes.FakeTimer())
    return arbitrator, manager, alerts


# ----------------------------------------------------------------- horizon


def test_horizon_starts_at_50m_and_grows_by_a_quarter() -> None:
    h = PlanningHorizon()
    assert h.length_m(0.0) == 50.0
    h.succeeded(0.0)
    assert h.length_m(0.0) == 50.0  # capped at max(30 s * v, initial) = 50 m when stopped
    h.succeeded(5.0)  # 50 -> 62.5 (upper bound 150 m at 5 m/s)
    assert h.length_m(5.0) == pytest.approx(62.5)


def test_horizon_halves_on_failure_within_bounds() -> None:
    h = PlanningHorizon(HorizonParams(min_m=10.0, min_time_s=1.0))
    h.failed(2.0)
    assert h.length_m(2.0) == pytest.approx(25.0)
    h.failed(2.0)
    h.failed(2.0)
    assert h.length_m(2.0) == pytest.approx(10.0)  # floor


@pytest.mark.parametrize("speed, lower, upper", [(0.0, 25.0, 50.0), (10.0, 100.0, 300.0), (30.0, 300.0, 900.0)],
                         ids=["stopped", "10mps", "30mps"])
def test_horizon_bounds_are_10_to_30_seconds_of_travel(speed: float, lower: float, upper: float) -> None:
    assert PlanningHorizon().bounds_m(speed) == (pytest.approx(lower), pytest.approx(upper))


@pytest.mark.parametrize("kwargs", [{"growth": 0.9}, {"shrink": 1.5}, {"initial_m": 10.0}, {"min_time_s": 40.0}],
                         ids=["growth", "shrink", "initial-below-min", "time-bounds"])
def test_horizon_params_validated(kwargs: dict) -> None:
    with pytest.raises(GuidanceConfigError):
        HorizonParams(**kwargs)


# ----------------------------------------------------------------- planning


def test_plan_fills_horizon_and_verifies() -> None:
    arbitrator, _, alerts = make(fakes.FillSpeedPlugin)
    result = arbitrator.plan(0.0, 0.0, now=0.0, route_length_m=5000.0)
    assert result.ok and result.attempts == 1
    assert result.trajectory.start_dist_m == 0.0 and result.trajectory.end_dist_m == pytest.approx(50.0)
    assert result.planners == ("FillSpeed",)
    assert alerts == []


def test_plan_stops_at_route_end() -> None:
    arbitrator, _, _ = make(fakes.FillSpeedPlugin)
    result = arbitrator.plan(4980.0, 20.0, now=0.0, route_length_m=5000.0)
    assert result.trajectory.end_dist_m == pytest.approx(5000.0)


def test_plan_refuses_when_route_is_done() -> None:
    arbitrator, _, _ = make(fakes.FillSpeedPlugin)
    with pytest.raises(PlanningError, match="no route left"):
        arbitrator.plan(5000.0, 0.0, now=0.0, route_length_m=5000.0)


@pytest.mark.parametrize("culprit, outcome", [(fakes.RaisingPlugin, "raised"), (fakes.SlowPlugin, "timeout"),
                                              (fakes.BadResponsePlugin, "bad_response")],
                         ids=["raises", "times-out", "bad-response"])
def test_misbehaving_plugin_is_marked_unavailable_and_others_fill(culprit, outcome: str) -> None:
    timer = fakes.FakeTimer()
    fakes.SlowPlugin.timer = timer
    arbitrator, manager, alerts = make(culprit, fakes.FillSpeedPlugin, timer=timer,
                                       params=ArbitratorParams(priority=(culprit.name, "FillSpeed")))
    result = arbitrator.plan(0.0, 10.0, now=0.0)
    assert result.ok
    assert all(m.planner != culprit.name for m in result.trajectory.maneuvers())
    assert [c.outcome for c in result.calls if c.plugin == culprit.name] == [outcome]
    handle = manager.handle(culprit.name)
    assert not handle.usable and handle.unavailable_reason
    assert not handle.info().available and handle.info().fault == handle.unavailable_reason
    assert any(culprit.name in text and "unavailable" in text for _, text in alerts)
    # the next plan no longer asks it
    again = arbitrator.plan(0.0, 10.0, now=1.0)
    assert culprit.name not in {c.plugin for c in again.calls}


def test_faulted_plugin_comes_back_when_operator_reactivates_it() -> None:
    arbitrator, manager, _ = make(fakes.RaisingPlugin, fakes.FillSpeedPlugin)
    arbitrator.plan(0.0, 10.0, now=0.0)
    assert manager.set_activation("Raising", True) == ""
    assert manager.handle("Raising").usable


def test_priority_order_with_fillers_last() -> None:
    class RouteFollowing(fakes.RequestPlugin):
        name = "RouteFollowing"

    class Cruising(fakes.FillSpeedPlugin):
        name = "Cruising"

    class Extra(fakes.RequestPlugin):
        name = "Extra"

    class Yield(fakes.RequestPlugin):
        name = "Yield"

    arbitrator, _, _ = make(Cruising, RouteFollowing, Extra, Yield)
    assert arbitrator.planning_order() == ["Yield", "Extra", "RouteFollowing", "Cruising"]
    result = arbitrator.plan(0.0, 10.0, now=0.0)
    assert [c.plugin for c in result.calls] == ["Yield", "Extra", "RouteFollowing", "Cruising"]


def test_higher_priority_request_moves_plugin_first() -> None:
    class Pushy(fakes.RequestPlugin):
        name = "Pushy"
        response = PlanResponse(higher_priority=True)

    arbitrator, _, _ = make(fakes.FillSpeedPlugin, Pushy,
                            params=ArbitratorParams(priority=("FillSpeed", "Pushy")))
    arbitrator.plan(0.0, 10.0, now=0.0)
    assert arbitrator.planning_order() == ["Pushy", "FillSpeed"]


def test_longer_trajectory_request_extends_the_plan() -> None:
    class Longer(fakes.RequestPlugin):
        name = "Longer"
        response = PlanResponse(longer_trajectory_to_m=200.0)

    arbitrator, manager, _ = make(Longer, fakes.FillSpeedPlugin, params=ArbitratorParams(priority=("Longer",)))
    result = arbitrator.plan(0.0, 10.0, now=0.0)
    assert result.ok and result.trajectory.end_dist_m == pytest.approx(200.0)
    assert result.attempts == 1  # the extension is not a failed attempt
    assert manager.handle("Longer").plugin.seen_ends == [pytest.approx(100.0), pytest.approx(200.0)]


def test_delayed_replan_request_is_reported() -> None:
    class Later(fakes.RequestPlugin):
        name = "Later"
        response = PlanResponse(delayed_replan_ms=1500)

    arbitrator, _, _ = make(Later, fakes.FillSpeedPlugin)
    result = arbitrator.plan(0.0, 10.0, now=3.0)
    assert result.replan_at_s == pytest.approx(4.5)


def test_failed_verification_retries_and_shrinks_horizon() -> None:
    arbitrator, manager, _ = make(fakes.GapPlugin, params=ArbitratorParams(max_planning_attempts=5))
    result = arbitrator.plan(0.0, 10.0, now=0.0)
    assert not result.ok and result.attempts == 5
    assert IssueKind.GAP in {i.kind for i in result.issues}
    assert arbitrator.horizon.length_m(10.0) == pytest.approx(100.0)  # shrunk to the lower bound at 10 m/s


def test_complex_maneuver_plan_verifies() -> None:
    class Hold(fakes.FillSpeedPlugin):
        target_mps = 10.0  # arrives at the complex maneuver with its start speed

    arbitrator, _, _ = make(fakes.ComplexPlugin, Hold, params=ArbitratorParams(priority=("Complex", "FillSpeed")))
    result = arbitrator.plan(0.0, 10.0, now=0.0)
    assert result.ok
    assert result.trajectory.complex_maneuver is not None
    assert result.trajectory.end_dist_m == result.trajectory.complex_maneuver.end_dist_m


def test_complex_maneuver_entered_too_fast_fails_verification() -> None:
    arbitrator, _, _ = make(fakes.ComplexPlugin, fakes.FillSpeedPlugin,
                            params=ArbitratorParams(priority=("Complex", "FillSpeed")))
    result = arbitrator.plan(0.0, 10.0, now=0.0)
    assert not result.ok
    assert IssueKind.SPEED_DISCONTINUITY in {i.kind for i in result.issues}


def test_unavailable_plugin_is_not_asked() -> None:
    class Shy(fakes.RequestPlugin):
        name = "Shy"

        def initialize(self) -> None:
            self.seen_ends = []
            self.set_available(False)

    arbitrator, _, _ = make(Shy, fakes.FillSpeedPlugin)
    result = arbitrator.plan(0.0, 10.0, now=0.0)
    assert "Shy" not in {c.plugin for c in result.calls}


def test_deactivated_plugin_is_suspended_and_not_asked() -> None:
    arbitrator, manager, _ = make(fakes.RequestPlugin, fakes.FillSpeedPlugin)
    assert manager.set_activation("Requester", False) == ""
    assert manager.handle("Requester").state.value == "SUSPENDED"
    assert "Requester" not in arbitrator.planning_order()


@pytest.mark.parametrize("kwargs", [{"max_planning_attempts": 0}, {"plugin_budget_s": 0.0},
                                    {"priority": ("A", "A")}], ids=["attempts", "budget", "duplicate"])
def test_arbitrator_params_validated(kwargs: dict) -> None:
    with pytest.raises(GuidanceConfigError):
        ArbitratorParams(**kwargs)


def test_strategic_plugin_must_implement_plan_trajectory() -> None:
    class Incomplete(StrategicPlugin):
        name = "Incomplete"

    with pytest.raises(TypeError):
        Incomplete(PluginServices())
