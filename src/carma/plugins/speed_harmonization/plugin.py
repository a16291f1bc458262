"""The SpeedHarmonization plug-in: follow the advisory speed of a speed harmonization server.

CARMA v2 (REFERENCE.md, "Speed harmonization in CARMA v2"): the vehicle talks HTTP/JSON to
an infrastructure server over cellular.  This plug-in

* registers a session (``POST /vehicles``; the id is in the Location header) when it is
  activated, re-registering after a lost session (404) and retrying after failures;
* posts its status every ``status_period_s`` (``POST /status/{id}``: speed, WGS-84 position,
  heading, acceleration, the nearest object ahead -- distance and relative speed --, the
  automation state and the link's latency) and asks for its command right after
  (``GET /commands/{id}``);
* is **available** only while the last command is fresh -- received less than
  ``stale_periods`` status periods ago --, confident enough (``min_confidence``), and the
  route does not disable ``SPEEDHARM`` where the vehicle is; it says why not otherwise;
* plans, ahead of Cruising (the arbitrator's priority puts SpeedHarmonization before
  RouteFollowing and Cruising), a speed-limited plan at the commanded speed: a speed change
  at the plug-in's rates, then steady speed, never above the route's limit, ending where the
  route disables SPEEDHARM or early enough to slow down for a lower limit downstream; the
  rest of the trajectory is Cruising's.  A command that changes the planned speed by more
  than ``replan_threshold_mps`` asks guidance to replan;
* ends its session (``DELETE /vehicles/{id}``) when suspended or terminated.

The link is ``services.http_client(server_url)``: ``cellular://<infra node id>`` in a
simulation (HTTP/1.1 frames through the radio model), ``http://127.0.0.1:PORT`` against a
real server (``carma infra speed-harmonization``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from carma.guidance.plugins import (
    Dimension,
    HttpClient,
    HttpResult,
    PlanResponse,
    PluginError,
    PluginServices,
    StrategicPlugin,
    Trajectory,
)

__all__ = ["SpeedHarmonizationPlugin", "SpeedHarmonizationParams", "Command"]

#: The route's name for this algorithm (``disabled_guidance_algorithms``).
ALGORITHM = "SPEEDHARM"
#: Sampling step when looking for where the route disables SPEEDHARM [m].
_DISABLED_STEP_M = 5.0
_EPS_MPS = 1e-3


@dataclass(frozen=True)
class SpeedHarmonizationParams:
    """SpeedHarmonization's parameters (``guidance.plugin_params.SpeedHarmonization``)."""

    #: The server: ``cellular://<infrastructure node id>`` or ``http://host:port``.
    server_url: str = field(default="cellular://sh_server", metadata={"help": "cellular://<node id> or http://host:port"})
    #: Period of status posts (and command requests) [s].
    status_period_s: float = field(default=1.0, metadata={"min": 0.1, "max": 10.0, "unit": "s"})
    #: A command older than this many status periods is stale: the plug-in is unavailable.
    stale_periods: float = field(default=3.0, metadata={"min": 1.0, "max": 20.0})
    #: Each request waits this long for its answer [s].
    #: (longer than a cellular connection set-up, which the first request waits for).
    request_timeout_s: float = field(default=5.0, metadata={"min": 0.1, "max": 30.0, "unit": "s"})
    #: Wait before registering again after a failure [s].
    retry_s: float = field(default=2.0, metadata={"min": 0.1, "unit": "s"})
    #: Commands with a lower ``commandConfidence`` are not followed.
    min_confidence: float = field(default=0.3, metadata={"min": 0.0, "max": 1.0})
    #: Acceleration towards a higher commanded speed [m/s^2] (at most the vehicle's limit).
    accel_mps2: float = field(default=0.8, metadata={"min": 0.05, "unit": "m/s^2"})
    #: Deceleration towards a lower commanded speed [m/s^2] (at most the vehicle's limit).
    decel_mps2: float = field(default=1.0, metadata={"min": 0.05, "unit": "m/s^2"})
    #: A new command this different from the planned speed asks for a replan [m/s].
    replan_threshold_mps: float = field(default=0.5, metadata={"min": 0.0, "unit": "m/s"})
    #: Shorter plans are left to Cruising [m].
    min_plan_length_m: float = field(default=20.0, metadata={"min": 1.0, "unit": "m"})


@dataclass(frozen=True)
class Command:
    """The last command from the server and when it arrived on the vehicle's clock."""

    speed_mps: float
    confidence: float
    server_timestamp_ms: int
    received_s: float


class SpeedHarmonizationPlugin(StrategicPlugin):
    """Follows the speed harmonization server's advisory (see the module docstring)."""

    name = "SpeedHarmonization"
    version = "1.0.0"
    description = "Follows speed commands of a speed harmonization server reached over cellular HTTP."
    loop_period_s = 0.1
    Params = SpeedHarmonizationParams
    #: Off until the operator turns it on (it talks to a server; scenarios list it in plugins_on).
    active_by_default = False

    def __init__(self, services: PluginServices) -> None:
        super().__init__(services)
        _check_params(self.params)
        self._client: HttpClient | None = None
        self.session_id: str | None = None
        self.command: Command | None = None
        self._registering = False
        self._next_register_s = -math.inf
        self._next_status_s = -math.inf
        self._planned_speed_mps: float | None = None
        self._last_round_trip_s: float | None = None
        self._was_available = False
        #: Requests by kind and what came back (for reports and tests).
        self.counts: dict[str, int] = {"register": 0, "status": 0, "commands": 0, "deregister": 0,
                                       "failed": 0, "refused": 0}

    # ---------------------------------------------------------------- lifecycle
    def initialize(self) -> None:
        try:
            self._client = self.services.http_client(self.params.server_url)
        except PluginError as exc:  # services without an HTTP link (tools, tests): never available
            self._client = None
            self.services.log.warning(f"no HTTP link: {exc}")

    def resume(self) -> None:
        self._next_register_s = -math.inf

    def suspend(self) -> None:
        self._deregister()
        self.set_available(False, "suspended")

    def terminate(self) -> None:
        self._deregister()
        if self._client is not None:
            self._client.close()
            self._client = None

    # ---------------------------------------------------------------- the link
    def _request(self, method: str, path: str, body: Any, on_result: Any, kind: str) -> None:
        assert self._client is not None
        self.counts[kind] += 1
        self._client.request(method, path, body, on_response=on_result, timeout_s=self.params.request_timeout_s)

    def _register(self, now: float) -> None:
        self._registering = True
        self._request("POST", "/vehicles", {"name": self.services.name}, self._on_registered, "register")

    def _on_registered(self, result: HttpResult) -> None:
        self._registering = False
        location = result.response.header("Location") if result.ok and result.response else None
        if not location or not location.rstrip("/").rsplit("/", 1)[-1]:
            self._failed(result, "register")
            self._next_register_s = self.services.now() + self.params.retry_s
            return
        self.session_id = location.rstrip("/").rsplit("/", 1)[-1]
        self._next_status_s = -math.inf
        self.services.log.info(f"speed harmonization session {self.session_id} at {self.params.server_url}")

    def _deregister(self) -> None:
        if self.session_id is not None and self._client is not None:
            self._request("DELETE", f"/vehicles/{self.session_id}", None, lambda _r: None, "deregister")
        self.session_id = None
        self.command = None

    def _failed(self, result: HttpResult, what: str) -> None:
        if result.response is None:
            self.counts["failed"] += 1
            self.services.log.debug(f"{what}: {result.error}")
            return
        self.counts["refused"] += 1
        try:
            body = result.response.json()
        except Exception:  # noqa: BLE001 - a malformed error body is still a refusal
            body = None
        text = body.get("error") if isinstance(body, dict) else ""
        self.services.log.warning(f"{what}: HTTP {result.response.status} {text}")
        if result.response.status == 404:  # the server forgot the session (expired, restarted)
            self.session_id = None
            self.command = None
            self._next_register_s = self.services.now()

    def status_body(self) -> dict[str, Any] | None:
        """The status the plug-in posts now, or None without a position fix."""
        services = self.services
        position = services.host_position
        vehicle = services.vehicle
        if position is None or not vehicle.valid:
            return None
        leader = services.leader()
        gap = None if leader is None or leader.gap_m is None else max(float(leader.gap_m), 0.0)
        command = self.command
        now = services.now()
        if not services.guidance_engaged:
            state = "DISENGAGED"
        else:
            state = "ENGAGED" if self.available else "ENGAGED_BUT_IGNORING"
        return {
            "speed": round(max(vehicle.speed_mps, 0.0), 3),
            "lat": position.latitude_deg,
            "lon": position.longitude_deg,
            "heading": round(position.heading_deg % 360.0, 3),
            "accel": round(min(max(vehicle.accel_mps2, -20.0), 20.0), 3),
            "radarDistance": None if gap is None else round(min(gap, 1000.0), 2),
            "radarRelativeSpeed": None if gap is None else round(leader.speed_mps - vehicle.speed_mps, 3),
            "automatedControlState": state,
            "latency": {
                "roundTripMs": None if self._last_round_trip_s is None else round(self._last_round_trip_s * 1e3, 1),
                "commandAgeMs": None if command is None else round((now - command.received_s) * 1e3, 1),
            },
        }

    def _post_status(self, now: float) -> None:
        body = self.status_body()
        if body is None or self.session_id is None:
            return
        sid = self.session_id
        self._request("POST", f"/status/{sid}", body, self._on_status, "status")
        self._request("GET", f"/commands/{sid}", None, self._on_command, "commands")

    def _on_status(self, result: HttpResult) -> None:
        if not result.ok:
            self._failed(result, "status")

    def _on_command(self, result: HttpResult) -> None:
        if not result.ok:
            self._failed(result, "commands")
            return
        self._last_round_trip_s = result.round_trip_s
        try:
            body = result.response.json()
            speed = float(body["speedCommand"])
            confidence = float(body["commandConfidence"])
            stamp = int(body["timestamp"])
        except (Exception,) as exc:  # noqa: BLE001 - a malformed command is a refused one
            self.counts["refused"] += 1
            self.services.log.warning(f"commands: unusable answer ({exc})")
            return
        if not (math.isfinite(speed) and speed >= 0.0 and 0.0 <= confidence <= 1.0):
            self.counts["refused"] += 1
            self.services.log.warning(f"commands: out-of-range command {body}")
            return
        self.command = Command(speed, confidence, stamp, self.services.now())
        self._judge(self.services.now())
        planned = self._planned_speed_mps
        if self.available and (planned is None or abs(self._target_speed(speed) - planned) > self.params.replan_threshold_mps):
            self.services.request_replan(f"speed command {speed:.2f} m/s")

    # ---------------------------------------------------------------- availability
    def command_fresh(self, now: float) -> bool:
        """The last command arrived less than ``stale_periods`` status periods ago."""
        c = self.command
        return c is not None and now - c.received_s < self.params.stale_periods * self.params.status_period_s

    def _judge(self, now: float) -> None:
        route = self.services.route
        c = self.command
        if route is None:
            self.set_available(False, "no active route")
        elif self.session_id is None:
            self.set_available(False, f"no session with {self.params.server_url}")
        elif c is None:
            self.set_available(False, "no speed command yet")
        elif not self.command_fresh(now):
            self.set_available(False, f"speed command stale ({now - c.received_s:.1f} s old)")
        elif c.confidence < self.params.min_confidence:
            self.set_available(False, f"command confidence {c.confidence:.2f} < {self.params.min_confidence:.2f}")
        elif route.is_algorithm_disabled_at(self.services.vehicle.downtrack_m, ALGORITHM):
            self.set_available(False, "the route disables SPEEDHARM here")
        else:
            self.set_available(True)
        if self._was_available and not self.available:
            self._planned_speed_mps = None
            self.services.request_replan(f"speed harmonization unavailable: {self.unavailable_reason}")
        self._was_available = self.available

    def loop(self) -> None:
        now = self.services.now()
        if self._client is None:
            self.set_available(False, "no HTTP link")
            return
        if self.session_id is None and not self._registering and now >= self._next_register_s:
            self._register(now)
        if self.session_id is not None and now >= self._next_status_s:
            self._next_status_s = now + self.params.status_period_s
            self._post_status(now)
        self._judge(now)

    # ---------------------------------------------------------------- planning
    def _target_speed(self, command_mps: float) -> float:
        return min(command_mps, self.services.maneuver_planner.limits.speed_cap_mps)

    def _disabled_from(self, start_m: float, end_m: float) -> float:
        route = self.services.route
        d = start_m
        while d < end_m:
            if route.is_algorithm_disabled_at(d, ALGORITHM):
                return d
            d += _DISABLED_STEP_M
        return end_m

    def plan_trajectory(self, trajectory: Trajectory, expected_entry_speed_mps: float) -> PlanResponse | None:
        now = self.services.now()
        self._judge(now)
        route, command = self.services.route, self.command
        if not self.available or route is None or command is None:
            return None
        planner = self.services.maneuver_planner
        limits = planner.limits
        spans = trajectory.free_spans(Dimension.LONGITUDINAL)
        if not spans:
            return None
        start, end = spans[0]
        entry = expected_entry_speed_mps
        if start > trajectory.start_dist_m:
            before = trajectory.planned_speed_at(start)
            entry = before if before is not None else entry
        end = self._disabled_from(start, end)
        target = min(self._target_speed(command.speed_mps), route.speed_limit_at(start, now))
        # Stop early enough to slow down at our rate for any lower limit ahead (Cruising takes over there).
        decel = min(self.params.decel_mps2, limits.max_decel_mps2)
        accel = min(self.params.accel_mps2, limits.max_accel_mps2)
        reach = target * target / (2.0 * decel)
        for span in route.speed_limit_spans(start, end + reach, now):
            if span.start_dist_m > start and span.speed_limit_mps < target - _EPS_MPS:
                slow = (target**2 - span.speed_limit_mps**2) / (2.0 * decel)
                end = min(end, span.start_dist_m - slow)
        if end - start < self.params.min_plan_length_m:
            return None
        at = start
        entry = max(entry, 0.0)
        if abs(entry - target) > _EPS_MPS:
            rate = accel if target > entry else decel
            length = abs(target**2 - entry**2) / (2.0 * rate)
            if at + length > end:  # cannot reach the target in the span: change as far as we get
                sign = 1.0 if target > entry else -1.0
                reached = math.sqrt(max(entry**2 + sign * 2.0 * rate * (end - at), 0.0))
                trajectory.add_maneuver(planner.speed_change_over(at, end, entry, reached, planner=self.name))
                self._planned_speed_mps = target
                return None
            trajectory.add_maneuver(planner.speed_change_over(at, at + length, entry, target, planner=self.name))
            at += length
        if end - at > 0.05:
            trajectory.add_maneuver(planner.steady_speed(at, end, target, planner=self.name))
        self._planned_speed_mps = target
        return None


def _check_params(params: SpeedHarmonizationParams) -> None:
    url = params.server_url
    if not (url.startswith("cellular://") and len(url) > len("cellular://")) and not url.startswith(("http://", "https://")):
        raise PluginError(f"SpeedHarmonization.server_url {url!r} must be cellular://<node id> or http://host:port")

