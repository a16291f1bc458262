"""Cruising under the operator's speed limit: capped from the trajectory start, ramps at the
command's rates (never beyond the vehicle's), and back to the route's limits once cleared."""

from __future__ import annotations

import numpy as np
import pytest

from carma.guidance.plugins import PluginError, SpeedLimitCommand, Trajectory, VehicleLimits
from carma.guidance.trajectory import VerificationLimits, verify_trajectory
from carma.plugins.cruising import CruisingPlugin, SpeedLimitSpan, plan_speed_profile

from .fakes import FakeRoute, services

LIMITS = VehicleLimits(max_accel_mps2=2.0, max_decel_mps2=1.5)
VERIFY = VerificationLimits(max_accel_mps2=2.0, max_decel_mps2=1.5)
ROUTE = FakeRoute(limits=((0.0, 25.0),))


class Operator:
    """The operator's limit as guidance would hand it over (None: no limit in force)."""

    def __init__(self, command: SpeedLimitCommand | None = None) -> None:
        self.command = command

    def __call__(self) -> SpeedLimitCommand | None:
        return self.command


def cruising(operator: Operator, route=ROUTE) -> CruisingPlugin:
    return CruisingPlugin(services("Cruising", route=route, limits=LIMITS, speed_limit_provider=operator))


def plan(plugin: CruisingPlugin, start: float, end: float, entry: float) -> Trajectory:
    trajectory = Trajectory(start, end)
    plugin.plan_trajectory(trajectory, entry)
    assert [i for i in verify_trajectory(trajectory, entry, VERIFY) if "lateral" not in i.detail] == []
    return trajectory


def accel_of(maneuver) -> float:
    return (maneuver.end_speed_mps**2 - maneuver.start_speed_mps**2) / (2.0 * (maneuver.end_dist_m -
                                                                               maneuver.start_dist_m))


def sampled(trajectory: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    d = np.linspace(trajectory.start_dist_m, trajectory.end_dist_m - 1e-6, 2001)
    return d, np.array([trajectory.planned_speed_at(x) for x in d])


def test_the_services_hand_over_the_provider_s_limit() -> None:
    operator = Operator()
    plugin = cruising(operator)
    assert plugin.services.operator_speed_limit is None
    operator.command = SpeedLimitCommand(15.0, 1.0, 2.0)
    assert plugin.services.operator_speed_limit == SpeedLimitCommand(15.0, 1.0, 2.0)


def test_a_limit_below_the_speed_brakes_from_the_trajectory_start_at_the_command_s_decel() -> None:
    trajectory = plan(cruising(Operator(SpeedLimitCommand(15.0, 0.5, 1.0))), 100.0, 600.0, 25.0)
    first, second = trajectory.longitudinal[:2]
    assert first.kind == "SlowDown" and first.start_dist_m == pytest.approx(100.0)
    assert accel_of(first) == pytest.approx(-1.0)
    assert first.end_speed_mps == pytest.approx(15.0)
    assert second.kind == "SteadySpeed" and second.start_speed_mps == pytest.approx(15.0)
    assert trajectory.end_speed_mps() == pytest.approx(15.0)


@pytest.mark.parametrize("decel,expected", [(0.0, 1.5), (5.0, 1.5), (0.8, 0.8)],
                         ids=["zero-is-the-vehicle-s", "above-the-vehicle-s", "gentler"])
def test_the_command_s_decel_never_exceeds_the_vehicle_s(decel: float, expected: float) -> None:
    trajectory = plan(cruising(Operator(SpeedLimitCommand(15.0, 0.0, decel))), 0.0, 600.0, 25.0)
    assert accel_of(trajectory.longitudinal[0]) == pytest.approx(-expected)


@pytest.mark.parametrize("accel,expected", [(0.0, 2.0), (9.0, 2.0), (0.5, 0.5)],
                         ids=["zero-is-the-vehicle-s", "above-the-vehicle-s", "gentler"])
def test_speeding_up_to_a_higher_limit_uses_the_command_s_accel(accel: float, expected: float) -> None:
    trajectory = plan(cruising(Operator(SpeedLimitCommand(20.0, accel, 0.0))), 0.0, 800.0, 10.0)
    up = trajectory.longitudinal[0]
    assert up.kind == "SpeedUp" and accel_of(up) == pytest.approx(expected)
    assert up.end_speed_mps == pytest.approx(20.0)  # the operator's limit, below the route's 25


def test_the_plan_never_exceeds_the_lower_of_the_route_s_and_the_operator_s_limit() -> None:
    route = FakeRoute(limits=((0.0, 25.0), (400.0, 12.0), (600.0, 25.0)))
    trajectory = plan(cruising(Operator(SpeedLimitCommand(18.0, 1.0, 1.0)), route), 0.0, 1000.0, 18.0)
    d, v = sampled(trajectory)
    allowed = np.minimum([route.speed_limit_at(x, 0.0) for x in d], 18.0)
    assert np.all(v <= allowed + 1e-6)
    # the route's drop ahead is still met at the vehicle's decel, back up to 18 at the command's 1 m/s^2
    slow = [m for m in trajectory.longitudinal if m.kind == "SlowDown"]
    assert slow and slow[0].end_dist_m == pytest.approx(400.0, abs=0.01) and accel_of(slow[0]) == pytest.approx(-1.5)
    up = [m for m in trajectory.longitudinal if m.kind == "SpeedUp"]
    assert up and up[0].start_dist_m == pytest.approx(600.0, abs=0.01) and accel_of(up[0]) == pytest.approx(1.0)
    assert max(v) == pytest.approx(18.0)


def test_a_limit_above_the_route_s_changes_nothing() -> None:
    with_limit = plan(cruising(Operator(SpeedLimitCommand(30.0, 0.5, 0.5))), 0.0, 500.0, 25.0)
    assert [(m.kind, m.start_speed_mps, m.end_speed_mps) for m in with_limit.longitudinal] == [
        ("SteadySpeed", 25.0, 25.0)]


def test_clearing_returns_to_the_route_s_limit_at_the_limit_s_accel_then_the_vehicle_s() -> None:
    operator = Operator(SpeedLimitCommand(15.0, 0.5, 1.0))
    plugin = cruising(operator)
    plan(plugin, 0.0, 500.0, 15.0)
    operator.command = None  # cleared
    back = plan(plugin, 500.0, 1400.0, 15.0)
    up = back.longitudinal[0]
    assert up.kind == "SpeedUp" and accel_of(up) == pytest.approx(0.5) and up.end_speed_mps == pytest.approx(25.0)
    # still on the way back (a replan part-way): the same accel
    again = plan(plugin, 700.0, 1400.0, 18.0)
    assert accel_of(again.longitudinal[0]) == pytest.approx(0.5)
    # once back at the route's limit, speed-ups use the vehicle's accel again
    plan(plugin, 1400.0, 1900.0, 25.0)
    later = plan(plugin, 1900.0, 2600.0, 15.0)
    assert accel_of(later.longitudinal[0]) == pytest.approx(2.0)


def test_without_a_route_the_limit_still_caps_the_held_speed() -> None:
    plugin = CruisingPlugin(services("Cruising", route=None, limits=LIMITS,
                                     speed_limit_provider=Operator(SpeedLimitCommand(10.0, 0.0, 1.0))))
    trajectory = Trajectory(0.0, 300.0)
    plugin.plan_trajectory(trajectory, 20.0)
    assert trajectory.longitudinal[0].kind == "SlowDown" and accel_of(trajectory.longitudinal[0]) == pytest.approx(-1.0)
    assert trajectory.end_speed_mps() == pytest.approx(10.0)


def test_the_entry_decel_of_the_profile_is_checked() -> None:
    spans = [SpeedLimitSpan(0.0, 1000.0, 10.0)]
    pieces = plan_speed_profile(0.0, 300.0, 20.0, spans, 2.0, 1.5, 34.0, entry_decel_mps2=0.5)
    assert pieces[0].accel_mps2 == pytest.approx(-0.5) and pieces[-1].end_speed_mps == pytest.approx(10.0)
    for bad in (0.0, -1.0, 2.0, float("nan")):
        with pytest.raises(PluginError, match="entry_decel_mps2"):
            plan_speed_profile(0.0, 300.0, 20.0, spans, 2.0, 1.5, 34.0, entry_decel_mps2=bad)
