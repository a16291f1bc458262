"""The plug-in contract: what every guidance plug-in, built-in or third-party, must satisfy.

Use it by subclassing :class:`PluginContract` in a test module next to this one and
providing a ``case`` fixture returning a :class:`PluginCase` (see test_contract.py)::

    from .contract import PluginCase, PluginContract

    @pytest.fixture
    def case():
        return PluginCase(MyPlugin, fills=frozenset({Dimension.LONGITUDINAL}))

    class TestMyPlugin(PluginContract):
        pass

The contract checks: identity attributes; construction and every lifecycle hook with an
empty environment (no route, no objects, invalid vehicle state, no router); planning in
an empty environment raises nothing; planning in a busy environment (route with limit
changes and a required lane, neighbours, a conflict) adds maneuvers only in the
dimensions the plug-in says it fills, only inside the free spans and the asked window,
each tagged with the plug-in's name, without touching what was already planned;
a fully planned trajectory is left alone; planning is deterministic; tactical plug-ins
take a target lane; planning reads the route's spans rather than sampling it; declared
parameters are a dataclass whose every field has a default, validated into
``self.params`` (an unknown key is refused).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import pytest

from carma.guidance.mobility_router import MobilityRouterConfig
from carma.guidance.plugins import (
    Dimension,
    LaneKeeping,
    PlanResponse,
    Plugin,
    PluginError,
    PluginServices,
    RoadwayObject,
    SteadySpeed,
    StrategicPlugin,
    TacticalPlugin,
    Trajectory,
    VehicleState,
)

from .fakes import Alerts, Clock, FakeRoute, services


@dataclass(frozen=True)
class PluginCase:
    """A plug-in under contract: its class, the dimensions it fills and its parameters."""

    plugin_class: type[Plugin]
    fills: frozenset[Dimension]
    params: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class _Conflict:
    start_downtrack_m: float = 120.0
    end_downtrack_m: float = 160.0
    start_time_s: float = 5.0
    end_time_s: float = 9.0
    other_speed_mps: float = 10.0
    crosstrack_m: float = 0.0
    vehicle_ids: tuple[str, ...] = ("N-1",)


class _Detector:
    def __init__(self) -> None:
        self.handler = None

    def register_handler(self, handler) -> None:
        self.handler = handler


class _Router:
    """Accepts registrations and requests; never answers (like an empty road)."""

    def __init__(self) -> None:
        self.requests: list[tuple] = []
        self.operations: list[tuple] = []
        self.handlers: list[tuple] = []
        self.config = MobilityRouterConfig(host_static_id="contract-host")

    def new_plan_id(self) -> str:
        return f"00000000-0000-4000-8000-{len(self.requests) + len(self.operations):012d}"

    def operation(self, strategy, plan_id, params, now, recipient_id=None) -> None:
        self.operations.append((strategy, plan_id, params, now, recipient_id))

    def register_request_handler(self, strategy, handler) -> None:
        self.handlers.append((strategy, handler))

    def register_response_handler(self, strategy, handler) -> None:
        self.handlers.append((strategy, handler))

    def register_operation_handler(self, strategy, handler) -> None:
        self.handlers.append((strategy, handler))

    def register_path_handler(self, handler) -> None:
        self.handlers.append(("path", handler))

    def unregister(self, handler) -> None:
        self.handlers = [h for h in self.handlers if h[1] != handler]

    def request(self, strategy, plan_type, now, **kwargs) -> str:
        self.requests.append((strategy, plan_type, now, kwargs))
        return f"plan-{len(self.requests)}"

    def cancel_request(self, plan_id) -> bool:
        return True

    def is_broadcast_message(self, msg) -> bool:
        return True


class _CountingRoute:
    """Wraps a RouteView and counts its point look-ups."""

    def __init__(self, inner: Any) -> None:
        self._inner = inner
        self.point_lookups = 0

    @property
    def length_m(self) -> float:
        return self._inner.length_m

    def _count(self, name: str, *args: Any) -> Any:
        self.point_lookups += 1
        return getattr(self._inner, name)(*args)

    def speed_limit_at(self, downtrack_m, now=None):
        return self._count("speed_limit_at", downtrack_m, now)

    def lane_count_at(self, downtrack_m):
        return self._count("lane_count_at", downtrack_m)

    def required_lane_at(self, downtrack_m):
        return self._count("required_lane_at", downtrack_m)

    def lane_center_crosstrack_m(self, downtrack_m, lane):
        return self._count("lane_center_crosstrack_m", downtrack_m, lane)

    def is_algorithm_disabled_at(self, downtrack_m, algorithm):
        return self._count("is_algorithm_disabled_at", downtrack_m, algorithm)

    def speed_limit_spans(self, start_m, end_m, now=None):
        return self._inner.speed_limit_spans(start_m, end_m, now)

    def lane_spans(self, start_m, end_m):
        return self._inner.lane_spans(start_m, end_m)


def _busy_services(case: PluginCase, name: str) -> PluginServices:
    route = FakeRoute(limits=((0.0, 25.0), (150.0, 15.0), (400.0, 30.0)), lanes=3,
                      required=((250.0, 2000.0, 1),))
    state = VehicleState(now_s=0.0, downtrack_m=0.0, speed_mps=20.0, lane_index=0, valid=True)
    objects = (RoadwayObject(id=1, downtrack_m=60.0, crosstrack_m=0.0, speed_mps=15.0, lane_index=0),
               RoadwayObject(id=2, downtrack_m=10.0, crosstrack_m=3.7, speed_mps=20.0, lane_index=1))
    tactical: dict[str, Any] = {}
    svc = services(name, route=route, state=state, objects=objects, clock=Clock(0.0), alerts=Alerts(),
                   params=dict(case.params), mobility_router=_Router(), conflict_detector=_Detector(),
                   tactical_lookup=lambda n: tactical.get(n))
    return svc


def _fingerprint(trajectory: Trajectory) -> list[tuple]:
    return [(type(m).__name__, round(m.start_dist_m, 6), round(m.end_dist_m, 6), getattr(m, "planner", ""))
            for m in trajectory.maneuvers()]


def _run_hooks(plugin: Plugin) -> None:
    plugin.initialize()
    plugin.resume()
    plugin.loop()


def _plan(plugin: Plugin, trajectory: Trajectory, entry_speed: float, window: tuple[float, float]) -> Any:
    if isinstance(plugin, StrategicPlugin):
        return plugin.plan_trajectory(trajectory, entry_speed)
    return plugin.plan_subtrajectory(trajectory, *window)


class PluginContract:
    """Every test here must pass for every plug-in.  Needs a ``case`` fixture."""

    def test_identity(self, case: PluginCase) -> None:
        cls = case.plugin_class
        assert issubclass(cls, (StrategicPlugin, TacticalPlugin))
        assert isinstance(cls.plugin_name(), str) and cls.plugin_name()
        assert isinstance(cls.version, str) and cls.version
        assert case.fills and case.fills <= {Dimension.LONGITUDINAL, Dimension.LATERAL, Dimension.COMPLEX}

    def test_params_are_declared_and_validated(self, case: PluginCase) -> None:
        cls = case.plugin_class
        if cls.Params is None:
            pytest.skip(f"{cls.__name__} declares no Params")
        assert dataclasses.is_dataclass(cls.Params)
        for f in dataclasses.fields(cls.Params):
            assert f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING, \
                f"{cls.__name__}.Params.{f.name} has no default: the plug-in must load without configuration"
        plugin = cls(PluginServices(name=cls.plugin_name(), params=dict(case.params)))
        assert isinstance(plugin.params, cls.Params)
        with pytest.raises(PluginError, match="no_such_parameter_x"):
            cls(PluginServices(name=cls.plugin_name(), params={**case.params, "no_such_parameter_x": 1}))

    def test_lifecycle_hooks_in_empty_environment(self, case: PluginCase) -> None:
        plugin = case.plugin_class(PluginServices(name=case.plugin_class.plugin_name(), params=dict(case.params)))
        plugin.initialize()
        plugin.resume()
        plugin.loop()
        assert isinstance(plugin.available, bool)
        plugin.suspend()
        plugin.resume()
        plugin.loop()
        plugin.suspend()
        plugin.terminate()

    def test_lifecycle_hooks_in_busy_environment(self, case: PluginCase) -> None:
        plugin = case.plugin_class(_busy_services(case, case.plugin_class.plugin_name()))
        _run_hooks(plugin)
        plugin.suspend()
        plugin.resume()
        plugin.loop()
        plugin.terminate()

    @pytest.mark.parametrize("entry_speed", [0.0, 12.0], ids=["standing", "moving"])
    def test_planning_in_empty_environment_raises_nothing(self, case: PluginCase, entry_speed: float) -> None:
        plugin = case.plugin_class(PluginServices(name=case.plugin_class.plugin_name(), params=dict(case.params)))
        _run_hooks(plugin)
        trajectory = Trajectory(0.0, 100.0)
        result = _plan(plugin, trajectory, entry_speed, (0.0, 100.0))
        self._check_result(plugin, result)
        self._check_added(case, plugin, [], trajectory, (0.0, 100.0))

    def test_busy_environment_fills_only_what_it_says(self, case: PluginCase) -> None:
        plugin = case.plugin_class(_busy_services(case, case.plugin_class.plugin_name()))
        _run_hooks(plugin)
        detector = plugin.services.conflict_detector
        if detector.handler is not None:
            detector.handler([_Conflict()])
            plugin.loop()
        trajectory = Trajectory(0.0, 300.0)
        # Someone with higher priority already planned the middle of both dimensions.
        trajectory.add_maneuver(SteadySpeed(100.0, 140.0, start_speed_mps=15.0, planner="Other"))
        trajectory.add_maneuver(LaneKeeping(100.0, 140.0, lane_index=0, planner="Other"))
        before = _fingerprint(trajectory)
        window = (0.0, 300.0)
        result = _plan(plugin, trajectory, 20.0, window)
        self._check_result(plugin, result)
        self._check_added(case, plugin, before, trajectory, window)

    def test_fully_planned_trajectory_is_left_alone(self, case: PluginCase) -> None:
        plugin = case.plugin_class(_busy_services(case, case.plugin_class.plugin_name()))
        _run_hooks(plugin)
        trajectory = Trajectory(0.0, 200.0)
        trajectory.add_maneuver(SteadySpeed(0.0, 200.0, start_speed_mps=20.0, planner="Other"))
        trajectory.add_maneuver(LaneKeeping(0.0, 200.0, lane_index=0, planner="Other"))
        before = _fingerprint(trajectory)
        result = _plan(plugin, trajectory, 20.0, (0.0, 200.0))
        self._check_result(plugin, result)
        assert _fingerprint(trajectory) == before
        if isinstance(plugin, TacticalPlugin):
            assert result is False

    def test_planning_is_deterministic(self, case: PluginCase) -> None:
        prints = []
        for _ in range(2):
            plugin = case.plugin_class(_busy_services(case, case.plugin_class.plugin_name()))
            _run_hooks(plugin)
            trajectory = Trajectory(0.0, 300.0)
            _plan(plugin, trajectory, 20.0, (0.0, 300.0))
            prints.append(_fingerprint(trajectory))
        assert prints[0] == prints[1]

    def test_tactical_plugins_take_a_target_lane(self, case: PluginCase) -> None:
        plugin = case.plugin_class(_busy_services(case, case.plugin_class.plugin_name()))
        _run_hooks(plugin)
        if not isinstance(plugin, TacticalPlugin):
            assert not hasattr(plugin, "plan_subtrajectory")
            return
        trajectory = Trajectory(0.0, 300.0)
        result = plugin.plan_subtrajectory(trajectory, 0.0, 300.0, target_lane=1)
        self._check_result(plugin, result)
        self._check_added(case, plugin, [], trajectory, (0.0, 300.0))
        delay = plugin.pending_delay_ms()
        assert delay is None or (isinstance(delay, int) and delay >= 0)

    def test_plans_without_sampling_the_route(self, case: PluginCase) -> None:
        svc = _busy_services(case, case.plugin_class.plugin_name())
        route = _CountingRoute(svc.route)
        svc.route_provider = lambda: route
        plugin = case.plugin_class(svc)
        _run_hooks(plugin)
        route.point_lookups = 0
        _plan(plugin, Trajectory(0.0, 1000.0), 20.0, (0.0, 1000.0))
        assert route.point_lookups <= 20, f"{route.point_lookups} point look-ups for one 1 km plan: use the spans"

    # -- helpers --------------------------------------------------------------------
    @staticmethod
    def _check_result(plugin: Plugin, result: Any) -> None:
        if isinstance(plugin, StrategicPlugin):
            assert result is None or isinstance(result, PlanResponse)
        else:
            assert isinstance(result, bool)

    @staticmethod
    def _check_added(case: PluginCase, plugin: Plugin, before: list[tuple], trajectory: Trajectory,
                     window: tuple[float, float]) -> None:
        after = _fingerprint(trajectory)
        for item in before:
            assert item in after, f"{case.plugin_class.plugin_name()} removed or changed {item}"
        name = plugin.plugin_name()
        added = [m for m in trajectory.maneuvers() if getattr(m, "planner", "") != "Other"]
        for m in added:
            assert m.dimension in case.fills, f"{name} planned {m.kind} in {m.dimension}, outside {case.fills}"
            assert m.planner == name, f"{m.kind} is not tagged with planner {name!r}"
            assert window[0] - 1e-6 <= m.start_dist_m and m.end_dist_m <= window[1] + 1e-6
