"""Cruising: ramps before limit changes, never above the limit, within accel limits."""

from __future__ import annotations

import numpy as np
import pytest

from carma.guidance.plugins import Dimension, SteadySpeed, Trajectory, VehicleLimits, PluginError
from carma.guidance.trajectory import VerificationLimits, verify_trajectory
from carma.guidance.plugins import PiecewiseRoute
from carma.plugins.cruising import CruisingPlugin, SpeedLimitSpan, plan_speed_profile

from .fakes import FakeRoute, services

LIMITS = VehicleLimits(max_accel_mps2=2.0, max_decel_mps2=1.5)
VERIFY = VerificationLimits(max_accel_mps2=2.0, max_decel_mps2=1.5)


def plan(route: FakeRoute, start: float, end: float, entry: float) -> Trajectory:
    plugin = CruisingPlugin(services("Cruising", route=route, limits=LIMITS))
    trajectory = Trajectory(start, end)
    plugin.plan_trajectory(trajectory, entry)
    return trajectory


def sampled(trajectory: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    d = np.linspace(trajectory.start_dist_m, trajectory.end_dist_m - 1e-6, 4001)
    return d, np.array([trajectory.planned_speed_at(x) for x in d])


SITUATIONS = {
    "limit-drops": (FakeRoute(limits=((0.0, 25.0), (300.0, 15.0))), 0.0, 500.0, 25.0),
    "limit-rises": (FakeRoute(limits=((0.0, 15.0), (200.0, 30.0))), 0.0, 500.0, 15.0),
    "dip-and-back": (FakeRoute(limits=((0.0, 30.0), (250.0, 10.0), (300.0, 30.0))), 0.0, 600.0, 25.0),
    "start-from-rest": (FakeRoute(limits=((0.0, 20.0),)), 0.0, 300.0, 0.0),
    "drop-beyond-horizon": (FakeRoute(limits=((0.0, 30.0), (300.0, 15.0))), 0.0, 100.0, 30.0),
    "above-cap-limit": (FakeRoute(limits=((0.0, 50.0),)), 0.0, 200.0, 30.0),
}


@pytest.mark.parametrize("case", SITUATIONS, ids=list(SITUATIONS))
def test_never_exceeds_the_limit(case: str) -> None:
    route, start, end, entry = SITUATIONS[case]
    trajectory = plan(route, start, end, entry)
    d, v = sampled(trajectory)
    allowed = np.array([min(route.speed_limit_at(x, 0.0), LIMITS.speed_cap_mps) for x in d])
    assert np.all(v <= allowed + 1e-6), f"exceeds at {d[np.argmax(v - allowed)]:.1f} m"


@pytest.mark.parametrize("case", SITUATIONS, ids=list(SITUATIONS))
def test_verifies_full_and_within_accel_limits(case: str) -> None:
    route, start, end, entry = SITUATIONS[case]
    trajectory = plan(route, start, end, entry)
    issues = [i for i in verify_trajectory(trajectory, entry, VERIFY) if i.detail.find("lateral") < 0]
    assert issues == []
    assert all(-1.5 - 1e-9 <= m.accel_mps2 <= 2.0 + 1e-9 for m in trajectory.longitudinal)


def test_slows_down_before_the_lower_limit() -> None:
    trajectory = plan(SITUATIONS["limit-drops"][0], 0.0, 500.0, 25.0)
    slow = [m for m in trajectory.longitudinal if m.kind == "SlowDown"]
    assert len(slow) == 1
    assert slow[0].end_dist_m == pytest.approx(300.0, abs=0.01)
    # (25^2 - 15^2) / (2 * 1.5) = 133.3 m of braking at the limit
    assert slow[0].start_dist_m == pytest.approx(300.0 - 400.0 / 3.0, abs=0.01)


def test_speeds_up_only_after_the_higher_limit() -> None:
    trajectory = plan(SITUATIONS["limit-rises"][0], 0.0, 500.0, 15.0)
    up = [m for m in trajectory.longitudinal if m.kind == "SpeedUp"]
    assert len(up) == 1 and up[0].start_dist_m == pytest.approx(200.0, abs=0.01)
    assert up[0].end_speed_mps == pytest.approx(30.0)


def test_steady_elsewhere() -> None:
    trajectory = plan(FakeRoute(limits=((0.0, 20.0),)), 0.0, 300.0, 20.0)
    assert [m.kind for m in trajectory.longitudinal] == ["SteadySpeed"]


def test_ends_slow_enough_for_a_drop_past_the_horizon() -> None:
    trajectory = plan(SITUATIONS["drop-beyond-horizon"][0], 0.0, 100.0, 30.0)
    end_speed = trajectory.end_speed_mps()
    # Braking for 15 m/s at 300 m starts at 75 m, inside the horizon; at 100 m the
    # speed must allow reaching 15 m/s in the 200 m left.
    assert end_speed < 30.0
    assert end_speed**2 - 15.0**2 == pytest.approx(2 * 1.5 * 200.0, abs=0.05)


def test_fills_only_free_spans_and_meets_next_maneuver_speed() -> None:
    route = FakeRoute(limits=((0.0, 25.0),))
    plugin = CruisingPlugin(services("Cruising", route=route, limits=LIMITS))
    trajectory = Trajectory(0.0, 400.0)
    held = SteadySpeed(200.0, 250.0, start_speed_mps=10.0, planner="Other")
    trajectory.add_maneuver(held)
    plugin.plan_trajectory(trajectory, 25.0)
    assert held in trajectory.longitudinal
    assert trajectory.free_spans(Dimension.LONGITUDINAL) == []
    before = [m for m in trajectory.longitudinal if m.end_dist_m <= 200.0 + 1e-6]
    assert before[-1].end_speed_mps == pytest.approx(10.0)
    assert trajectory.lateral == ()  # cruising is longitudinal only


def test_above_limit_at_entry_brakes_at_max_decel() -> None:
    pieces = plan_speed_profile(0.0, 200.0, 20.0, [SpeedLimitSpan(0.0, 1000.0, 10.0)], 2.0, 1.5, 34.0)
    assert pieces[0].accel_mps2 == pytest.approx(-1.5)
    assert pieces[-1].end_speed_mps == pytest.approx(10.0)


class CountingRoute(PiecewiseRoute):
    """Counts look-ups: planning must use the span query, not sample point look-ups."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.point_lookups = 0
        self.span_queries = 0

    def speed_limit_at(self, downtrack_m, now=None):
        self.point_lookups += 1
        return super().speed_limit_at(downtrack_m, now)

    def speed_limit_spans(self, start_m, end_m, now=None):
        self.span_queries += 1
        saved, self.point_lookups = self.point_lookups, 0
        spans = super().speed_limit_spans(start_m, end_m, now)
        self.point_lookups = saved
        return spans


def test_plans_from_the_span_query_without_sampling() -> None:
    route = CountingRoute(speed_limits=((0.0, 25.0), (100.3, 15.0), (200.7, 25.0)))
    trajectory = plan(route, 0.0, 300.0, 15.0)
    assert route.span_queries == 1 and route.point_lookups == 0
    d, v = sampled(trajectory)
    allowed = np.array([route.speed_limit_at(x, 0.0) for x in d])
    assert np.all(v <= allowed + 1e-6)


def test_a_limit_override_is_respected() -> None:
    route = PiecewiseRoute(speed_limits=((0.0, 25.0),))
    route.limit_overrides.append((300.0, 400.0, 12.0))
    trajectory = plan(route, 0.0, 600.0, 25.0)
    assert trajectory.planned_speed_at(300.0) == pytest.approx(12.0, abs=1e-6)
    assert trajectory.planned_speed_at(399.0) <= 12.0 + 1e-6
    # (25^2 - 12^2) / (2 * 1.5) = 160.3 m of braking at the limit, ending at the override
    assert trajectory.planned_speed_at(300.0 - 481.0 / 3.0 - 0.5) == pytest.approx(25.0)


def test_margin_plans_below_the_limit() -> None:
    plugin = CruisingPlugin(services("Cruising", route=FakeRoute(limits=((0.0, 20.0),)), limits=LIMITS,
                                     params={"speed_limit_margin_mps": 1.0}))
    trajectory = Trajectory(0.0, 300.0)
    plugin.plan_trajectory(trajectory, 19.0)
    assert [(m.kind, m.start_speed_mps) for m in trajectory.longitudinal] == [("SteadySpeed", 19.0)]


def test_no_route_holds_entry_speed() -> None:
    plugin = CruisingPlugin(services("Cruising", route=None))
    trajectory = Trajectory(0.0, 100.0)
    plugin.plan_trajectory(trajectory, 12.0)
    assert [(m.kind, m.start_speed_mps) for m in trajectory.longitudinal] == [("SteadySpeed", 12.0)]


@pytest.mark.parametrize("params", [{"speed_limit_margin_mps": -1.0}, {"speed_limit_margin_mps": "x"},
                                    {"limit_sample_m": 1.0}, {"unknown": 1}],
                         ids=["negative-margin", "not-a-number", "sampling-is-gone", "unknown-key"])
def test_bad_params_are_rejected(params) -> None:
    with pytest.raises(PluginError):
        CruisingPlugin(services("Cruising", params=params))


def test_fills_a_sliver_left_by_another_plugin() -> None:
    route = FakeRoute(limits=((0.0, 25.0),))
    plugin = CruisingPlugin(services("Cruising", route=route, limits=LIMITS))
    trajectory = Trajectory(0.0, 100.0)
    trajectory.add_maneuver(SteadySpeed(0.0, 99.97, start_speed_mps=20.0, planner="Other"))
    plugin.plan_trajectory(trajectory, 20.0)
    assert trajectory.free_spans(Dimension.LONGITUDINAL) == []
    assert [i for i in verify_trajectory(trajectory, 20.0, VERIFY) if "lateral" not in i.detail] == []
