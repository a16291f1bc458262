"""Fake plug-ins for the guidance tests (importable as ``guidance_fakes``)."""

from __future__ import annotations


from carma.guidance.plugins import (
    ComplexManeuver,
    Dimension,
    LongitudinalCommand,
    ManeuverInputs,
    PiecewiseRoute,
    PlanResponse,
    StrategicPlugin,
    TacticalPlugin,
    Trajectory,
)


class FillSpeedPlugin(StrategicPlugin):
    """Fills every free longitudinal span: speed change to ``target_mps`` then steady; lateral: keep lane 0."""

    name = "FillSpeed"
    target_mps = 20.0

    def initialize(self) -> None:
        self.set_available(True)
        self.calls = 0

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        self.calls += 1
        planner = self.services.maneuver_planner
        route = self.services.route
        for start, end in trajectory.free_spans(Dimension.LONGITUDINAL):
            entry = trajectory.planned_speed_at(start) if start > trajectory.start_dist_m else None
            entry = expected_entry_speed_mps if entry is None else entry
            target = self.target_mps
            if route is not None:
                target = min(target, route.speed_limit_at(start, self.services.now()))
            cursor = start
            if abs(target - entry) > 1e-6:
                change = planner.speed_change_within(cursor, end, entry, target, planner=self.name)
                trajectory.add_maneuver(change)
                cursor, entry = change.end_dist_m, change.end_speed_mps
            if end - cursor > 0.01:
                trajectory.add_maneuver(planner.steady_speed(cursor, end, entry, planner=self.name))
        for start, end in trajectory.free_spans(Dimension.LATERAL):
            trajectory.add_maneuver(planner.lane_keeping(start, end, self.services.vehicle.lane_index,
                                                         planner=self.name))
        return PlanResponse()


class RaisingPlugin(StrategicPlugin):
    """Adds a maneuver, then raises: its partial contribution must be discarded."""

    name = "Raising"

    def initialize(self) -> None:
        self.set_available(True)

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        planner = self.services.maneuver_planner
        start = trajectory.start_dist_m
        trajectory.add_maneuver(planner.steady_speed(start, start + 5.0, expected_entry_speed_mps, planner=self.name))
        raise RuntimeError("boom")


class SlowPlugin(StrategicPlugin):
    """Advances the injected test timer past any budget, and adds a maneuver."""

    name = "Slow"
    timer = None  # set by the test: an object with advance(seconds)

    def initialize(self) -> None:
        self.set_available(True)

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        planner = self.services.maneuver_planner
        start = trajectory.start_dist_m
        trajectory.add_maneuver(planner.steady_speed(start, start + 5.0, expected_entry_speed_mps, planner=self.name))
        type(self).timer.advance(10.0)
        return PlanResponse()


class BadResponsePlugin(StrategicPlugin):
    """Returns something that is not a PlanResponse."""

    name = "BadResponse"

    def initialize(self) -> None:
        self.set_available(True)

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float):
        return "yes"


class RequestPlugin(StrategicPlugin):
    """Returns a configurable response without planning anything."""

    name = "Requester"
    response = PlanResponse()

    def initialize(self) -> None:
        self.set_available(True)
        self.seen_ends: list[float] = []

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        self.seen_ends.append(trajectory.end_dist_m)
        return type(self).response


class GapPlugin(StrategicPlugin):
    """Plans a longitudinal maneuver that leaves a gap; nobody else fills it (verification must fail)."""

    name = "Gappy"

    def initialize(self) -> None:
        self.set_available(True)

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        planner = self.services.maneuver_planner
        s, e = trajectory.start_dist_m, trajectory.end_dist_m
        trajectory.add_maneuver(planner.steady_speed(s, s + 0.5 * (e - s), expected_entry_speed_mps))
        trajectory.add_maneuver(planner.lane_keeping(s, e, 0))
        return None


class HoldComplex(ComplexManeuver):
    """A complex maneuver commanding a fixed speed."""

    def __init__(self, *args, command_mps: float = 15.0, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.command_mps = command_mps

    def compute_command(self, inputs: ManeuverInputs) -> LongitudinalCommand:
        return LongitudinalCommand(self.command_mps, 1.0)


class ComplexPlugin(StrategicPlugin):
    """Reserves the trajectory from its middle with a complex maneuver."""

    name = "Complex"

    def initialize(self) -> None:
        self.set_available(True)

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        s, e = trajectory.start_dist_m, trajectory.end_dist_m
        mid = s + 0.5 * (e - s)
        trajectory.set_complex_maneuver(HoldComplex(mid, e + 100.0, expected_entry_speed_mps, 0.0, 30.0, 0,
                                                    planner=self.name))
        return None


class LaneChangeTactical(TacticalPlugin):
    """A tactical plug-in planning a lane change to the left at the start of the span."""

    name = "FakeLaneChange"

    def initialize(self) -> None:
        self.set_available(True)

    def plan_subtrajectory(self, trajectory: Trajectory, start_dist_m: float, end_dist_m: float,
                           target_lane: int | None = None) -> bool:
        planner = self.services.maneuver_planner
        change = planner.lane_change(start_dist_m, 10.0, 0, 1 if target_lane is None else target_lane)
        if change.end_dist_m > end_dist_m:
            return False
        trajectory.add_maneuver(change)
        return True


class LifecycleProbe(StrategicPlugin):
    """Records its hook calls; ``fail_in`` names a hook that raises."""

    name = "Probe"
    fail_in = ""

    def __init__(self, services) -> None:
        super().__init__(services)
        self.calls: list[str] = []

    def _hook(self, name: str) -> None:
        self.calls.append(name)
        if type(self).fail_in == name:
            raise RuntimeError(f"{name} failed")

    def initialize(self) -> None:
        self._hook("initialize")
        self.set_available(True)

    def resume(self) -> None:
        self._hook("resume")

    def loop(self) -> None:
        self._hook("loop")

    def suspend(self) -> None:
        self._hook("suspend")

    def terminate(self) -> None:
        self._hook("terminate")

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        return None


class FakeTimer:
    """A monotonic timer the test advances by hand."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t

    def advance(self, seconds: float) -> None:
        self.t += seconds


class FlatRoute(PiecewiseRoute):
    """A straight route with one speed limit and lane count (a RouteView)."""

    def __init__(self, length_m: float = 5000.0, speed_limit_mps: float = 20.0, lanes: int = 2) -> None:
        super().__init__(length_m, ((0.0, speed_limit_mps),), ((0.0, lanes, None),))
        self.limit = speed_limit_mps
        self.lanes = lanes


FAKE_TABLE = {
    "FillSpeed": "guidance_fakes:FillSpeedPlugin",
    "Raising": "guidance_fakes:RaisingPlugin",
    "Probe": "guidance_fakes:LifecycleProbe",
}

__all__ = [name for name in dir() if not name.startswith("_") and name != "math"]


class KeepLanePlugin(StrategicPlugin):
    """Fills every free lateral span with lane keeping in the host's lane."""

    name = "KeepLane"

    def initialize(self) -> None:
        self.set_available(True)

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        planner = self.services.maneuver_planner
        lane = max(self.services.vehicle.lane_index, 0)
        for start, end in trajectory.free_spans(Dimension.LATERAL):
            trajectory.add_maneuver(planner.lane_keeping(start, end, lane, planner=self.name))
        return None


class ReplanAskerPlugin(StrategicPlugin):
    """Never plans; the test calls ``services.request_replan`` through it."""

    name = "ReplanAsker"

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        return None
