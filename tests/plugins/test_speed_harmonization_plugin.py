"""The SpeedHarmonization plug-in against a scripted server: sessions, status, commands,
the stale-command path, SPEEDHARM-disabled stretches and the plan it builds."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import pytest

from carma.guidance.plugins import (
    Dimension,
    HostPosition,
    HttpResponse,
    HttpResult,
    PiecewiseRoute,
    PluginError,
    RoadwayObject,
    SlowDown,
    SteadySpeed,
    Trajectory,
    VehicleState,
)
from carma.plugins.speed_harmonization import SpeedHarmonizationPlugin

from .fakes import Clock, services


@dataclass
class ScriptedServer:
    """An HttpClient whose answers the test sends when it wants (``answer``)."""

    pending: list[tuple[str, str, Any, Callable[[HttpResult], None]]] = field(default_factory=list)
    closed: bool = False

    def request(self, method, path, body=None, *, on_response, timeout_s=2.0) -> None:
        self.pending.append((method, path, body, on_response))

    def close(self) -> None:
        self.closed = True

    def answer(self, status: int, body: Any = None, headers: tuple = ()) -> tuple[str, str, Any]:
        method, path, sent, callback = self.pending.pop(0)
        payload = b"" if body is None else json.dumps(body).encode()
        callback(HttpResult(HttpResponse(status, headers, payload), "", 0.08))
        return method, path, sent

    def fail(self, error: str = "no response within 5 s") -> None:
        self.pending.pop(0)[3](HttpResult(None, error, 5.0))


ROUTE = PiecewiseRoute(3000.0, ((0.0, 26.8), (2400.0, 17.9)), ((0.0, 2, None),), reference_lane=0,
                       disabled=((2900.0, 3000.0, "SPEEDHARM"),))


def _plugin(downtrack_m: float = 1500.0, speed_mps: float = 25.0, route=ROUTE, engaged: bool = True,
            objects=(), **params: Any) -> tuple[SpeedHarmonizationPlugin, ScriptedServer, Clock, dict]:
    server = ScriptedServer()
    clock = Clock(10.0)
    state = {"vehicle": VehicleState(now_s=10.0, downtrack_m=downtrack_m, speed_mps=speed_mps, valid=True)}
    asked: list[str] = []
    replans: list[str] = []
    svc = services("SpeedHarmonization", route=route, clock=clock, objects=objects,
                   params={"server_url": "cellular://sh_server", **params},
                   host_position_provider=lambda: HostPosition(38.98, -77.08, 45.0, clock.t),
                   http_client_factory=lambda url: asked.append(url) or server,
                   engaged_provider=lambda: engaged, replan_requester=replans.append)
    svc.vehicle_state_provider = lambda: state["vehicle"]
    plugin = SpeedHarmonizationPlugin(svc)
    plugin.initialize()
    assert asked == ["cellular://sh_server"]
    return plugin, server, clock, {"state": state, "replans": replans}


def _registered(plugin, server, clock) -> None:
    plugin.loop()
    method, path, body = server.answer(201, {"id": "7"}, (("Location", "/vehicles/7"),))
    assert (method, path, body) == ("POST", "/vehicles", {"name": "SpeedHarmonization"})
    assert plugin.session_id == "7"


def _command(plugin, server, speed: float, confidence: float = 1.0) -> None:
    assert server.pending[0][:2] == ("POST", "/status/7")
    server.answer(204)
    assert server.pending[0][:2] == ("GET", "/commands/7")
    server.answer(200, {"speedCommand": speed, "commandConfidence": confidence, "timestamp": 1234})


def test_registers_posts_status_and_follows_the_command():
    lead = RoadwayObject(id=3, downtrack_m=1540.0, crosstrack_m=0.0, speed_mps=23.0, lane_index=0, gap_m=35.5)
    plugin, server, clock, _ = _plugin(objects=(lead,))
    assert not plugin.available
    _registered(plugin, server, clock)
    plugin.loop()  # status and command requests go out together
    status = server.pending[0][2]
    assert status["speed"] == 25.0 and status["lat"] == 38.98 and status["heading"] == 45.0
    assert status["radarDistance"] == 35.5 and status["radarRelativeSpeed"] == -2.0
    assert status["automatedControlState"] == "ENGAGED_BUT_IGNORING"  # engaged, not yet following
    _command(plugin, server, 21.0)
    assert plugin.available and plugin.command.speed_mps == 21.0
    clock.t = 10.5
    plugin.loop()
    assert server.pending == []  # the next status is due one period after the last
    clock.t = 11.0
    plugin.loop()
    assert server.pending[0][2]["automatedControlState"] == "ENGAGED"
    assert server.pending[0][2]["latency"]["roundTripMs"] == 80.0


def test_stale_command_makes_the_plugin_unavailable_and_asks_for_a_replan():
    plugin, server, clock, ctx = _plugin()
    _registered(plugin, server, clock)
    plugin.loop()
    _command(plugin, server, 20.0)
    assert plugin.available
    # the server stops answering: the requests of the next periods time out
    for t in (11.0, 12.0, 12.9):
        clock.t = t
        plugin.loop()
        while server.pending:
            server.fail()
        assert plugin.available, t  # younger than 3 status periods
    clock.t = 13.0  # 3 periods after the command arrived at 10.0
    plugin.loop()
    assert not plugin.available
    assert "stale" in plugin.unavailable_reason
    assert ctx["replans"][-1].startswith("speed harmonization unavailable")
    traj = Trajectory(1500.0, 1700.0)
    assert plugin.plan_trajectory(traj, 25.0) is None
    assert traj.free_spans(Dimension.LONGITUDINAL) == [(1500.0, 1700.0)]  # Cruising plans it
    # a fresh command makes it available again
    while server.pending:
        server.fail()
    clock.t = 14.0
    plugin.loop()
    _command(plugin, server, 19.0)
    assert plugin.available


def test_low_confidence_and_disabled_route_stretch_are_not_followed():
    plugin, server, clock, ctx = _plugin(min_confidence=0.5)
    _registered(plugin, server, clock)
    plugin.loop()
    _command(plugin, server, 20.0, confidence=0.2)
    assert not plugin.available and "confidence 0.20" in plugin.unavailable_reason
    plugin, server, clock, ctx = _plugin(downtrack_m=2950.0)
    _registered(plugin, server, clock)
    plugin.loop()
    _command(plugin, server, 17.0)
    assert not plugin.available and "SPEEDHARM" in plugin.unavailable_reason


def test_plan_slows_to_the_command_and_ends_before_the_disabled_stretch():
    plugin, server, clock, _ = _plugin(downtrack_m=2500.0, speed_mps=17.9)
    _registered(plugin, server, clock)
    plugin.loop()
    _command(plugin, server, 15.0)
    traj = Trajectory(2500.0, 3000.0)
    plugin.plan_trajectory(traj, 17.9)
    maneuvers = [m for m in traj.longitudinal]
    assert isinstance(maneuvers[0], SlowDown) and maneuvers[0].end_speed_mps == pytest.approx(15.0)
    assert maneuvers[0].length_m == pytest.approx((17.9**2 - 15.0**2) / 2.0, rel=1e-6)  # decel_mps2 1.0
    assert isinstance(maneuvers[-1], SteadySpeed)
    assert maneuvers[-1].end_dist_m == pytest.approx(2900.0)  # SPEEDHARM is disabled from 2900 m
    assert traj.free_spans(Dimension.LONGITUDINAL) == [(pytest.approx(2900.0), 3000.0)]


def test_plan_never_exceeds_the_limit_and_leaves_room_to_slow_for_a_lower_one():
    plugin, server, clock, _ = _plugin(downtrack_m=1800.0, speed_mps=24.0)
    _registered(plugin, server, clock)
    plugin.loop()
    _command(plugin, server, 30.0)  # above the 26.8 m/s limit
    traj = Trajectory(1800.0, 2600.0)
    plugin.plan_trajectory(traj, 24.0)
    top = max(m.end_speed_mps for m in traj.longitudinal)
    assert top == pytest.approx(26.8)
    end = max(m.end_dist_m for m in traj.longitudinal)
    assert end == pytest.approx(2400.0 - (26.8**2 - 17.9**2) / 2.0)  # room to slow at decel_mps2 1.0


def test_lost_session_registers_again_and_terminate_deregisters():
    plugin, server, clock, _ = _plugin()
    _registered(plugin, server, clock)
    plugin.loop()
    server.answer(404, {"error": "POST /status/7: no vehicle session '7'"})
    assert plugin.session_id is None
    server.answer(404, {"error": "GET /commands/7: no vehicle session '7'"})
    clock.t = 10.1
    plugin.loop()
    method, path, _ = server.answer(201, {"id": "8"}, (("Location", "/vehicles/8"),))
    assert path == "/vehicles" and plugin.session_id == "8"
    plugin.terminate()
    assert server.pending[0][:2] == ("DELETE", "/vehicles/8") and server.closed
    assert plugin.counts["refused"] == 2 and plugin.counts["register"] == 2


def test_failed_registration_is_retried_after_retry_s():
    plugin, server, clock, _ = _plugin(retry_s=2.0)
    plugin.loop()
    server.fail()
    clock.t = 11.0
    plugin.loop()
    assert server.pending == []
    clock.t = 12.0
    plugin.loop()
    assert server.pending[0][:2] == ("POST", "/vehicles")


def test_bad_server_url_is_refused_and_no_link_means_unavailable():
    with pytest.raises(PluginError, match="server_url 'ftp://x'"):
        _plugin(server_url="ftp://x")
    plugin = SpeedHarmonizationPlugin(services("SpeedHarmonization", route=ROUTE))
    plugin.initialize()  # the default services have no HTTP link
    plugin.loop()
    assert not plugin.available and plugin.unavailable_reason == "no HTTP link"


def test_arbitrator_asks_speed_harmonization_before_cruising():
    """Where it is available its plan comes first; Cruising fills what it leaves."""
    from carma.guidance.arbitrator import DEFAULT_PRIORITY

    order = list(DEFAULT_PRIORITY)
    assert order.index("SpeedHarmonization") < order.index("RouteFollowing") < order.index("Cruising")
    plugin, server, clock, _ = _plugin(downtrack_m=1000.0, speed_mps=22.0)
    _registered(plugin, server, clock)
    plugin.loop()
    _command(plugin, server, 20.0)
    traj = Trajectory(1000.0, 1600.0)
    plugin.plan_trajectory(traj, 22.0)
    assert all(m.planner == "SpeedHarmonization" for m in traj.longitudinal)
    assert traj.free_spans(Dimension.LONGITUDINAL) == []  # nothing left for Cruising here
