"""The service locator a plug-in receives: everything it may use, with no transport code.

Guidance builds one :class:`PluginServices` per plug-in.  The route, roadway, vehicle
state, mobility router, conflict detector, UI and pub/sub are reached through the
small protocols below, so a test can hand a plug-in fakes and the guidance node can
hand it adapters over topics.
"""

from __future__ import annotations

import enum
import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from carma.environment.v2x.http_link import HttpClient
from carma.guidance.planner import ManeuverPlanner
from carma.guidance.plugins.route import RouteView

if TYPE_CHECKING:
    from carma.guidance.plugins.api import TacticalPlugin


@dataclass(frozen=True)
class VehicleState:
    """The host vehicle in route space, as last reported to guidance."""

    now_s: float = 0.0
    downtrack_m: float = 0.0
    crosstrack_m: float = 0.0
    speed_mps: float = 0.0
    accel_mps2: float = 0.0
    lane_index: int = 0
    segment_index: int = 0
    valid: bool = False
    #: The interface manager's capability model says a forward sensor works (radar).
    forward_sensing_ok: bool = True
    #: Lateral control (the fake steering driver in v2) works: lane changes can be executed.
    lateral_control_ok: bool = True


@dataclass(frozen=True)
class HostPosition:
    """The host's fused WGS-84 position and heading (``environment/host_state``), for plug-ins
    that report where the vehicle is to infrastructure (speed harmonization)."""

    latitude_deg: float
    longitude_deg: float
    heading_deg: float  # clockwise from north
    time_s: float = 0.0


@dataclass(frozen=True)
class RoadwayObject:
    """A tracked object in route space (from the roadway package).

    ``speed_mps`` is along the route; ``lane_index`` -1 when off the lanes;
    ``gap_m`` the bumper-to-bumper distance from the host along the route (None when
    unknown; negative when overlapping).
    """

    id: int
    downtrack_m: float
    crosstrack_m: float
    speed_mps: float
    lane_index: int
    length_m: float = 4.5
    width_m: float = 1.8
    static_id: str = ""
    bsm_id: str = ""
    gap_m: float | None = None
    #: velocity component across the route (positive: moving left) [m/s]
    crosstrack_speed_mps: float = 0.0


@dataclass(frozen=True)
class SpeedLimitCommand:
    """The operator's speed limit for the host (``carma_msgs/OperatorSpeedLimit``, active).

    ``speed_mps``: never plan above it, from the start of the next trajectory on.
    ``accel_mps2`` / ``decel_mps2``: the rates for speeding up / slowing down to it; 0 means
    the vehicle's own limit (a plug-in never goes beyond the vehicle's limits either way).
    Guidance hands plug-ins only finite, non-negative values.
    """

    speed_mps: float
    accel_mps2: float = 0.0
    decel_mps2: float = 0.0


class InstructionType(enum.IntEnum):
    """Operator instruction kinds (values of ``carma_msgs/UiInstruction``)."""

    INFO = 0
    ACK_REQUIRED = 1
    NO_ACK_REQUIRED = 2


class InstructionAction(enum.IntEnum):
    """What the operator is asked to do (values of ``carma_msgs/UiInstruction``)."""

    NONE = 0
    LANE_CHANGE_LEFT = 1
    LANE_CHANGE_RIGHT = 2
    TAKE_CONTROL = 3


class UiInstructions(Protocol):
    """Sends instructions to the operator UI."""

    def instruct(self, text: str, kind: InstructionType = InstructionType.INFO,
                 action: InstructionAction = InstructionAction.NONE) -> None:
        """Show ``text`` to the operator."""
        ...


class Publisher(Protocol):
    """A publisher handed out by :class:`PubSub`."""

    def publish(self, msg: Any) -> None:
        """Send ``msg``."""
        ...


class PubSub(Protocol):
    """Topics without transport code; names are resolved under the guidance namespace."""

    def publisher(self, msg_type: type, topic: str) -> Publisher:
        """A publisher of ``msg_type`` on ``topic``."""
        ...

    def vehicle_topic(self, relative: str) -> str:
        """The absolute name of a topic of the host vehicle's stack (``relative`` as in
        ``carma.msgs.topics``, e.g. ``environment/spat_inbound``)."""
        ...

    def subscribe(self, msg_type: type, topic: str, callback: Callable[[Any], None]) -> None:
        """Call ``callback(msg)`` for every ``msg_type`` message on ``topic``."""
        ...


class AlertLevel(enum.IntEnum):
    """Alert severities a plug-in may raise (values of ``carma_msgs/SystemAlert``)."""

    CAUTION = 1
    WARNING = 2


def _no_route() -> RouteView | None:
    return None


def _no_objects() -> Sequence[RoadwayObject]:
    return ()


def _no_state() -> VehicleState:
    return VehicleState()


def _zero_clock() -> float:
    return 0.0


def _no_command() -> Any:
    return None


def _no_tactical(name: str) -> TacticalPlugin | None:
    return None


def _drop_alert(level: AlertLevel, text: str) -> None:
    return None


def _no_replan(reason: str) -> None:
    return None


def _no_speed_limit() -> SpeedLimitCommand | None:
    return None


def _no_position() -> HostPosition | None:
    return None


def _drop_cooperative(bsm_id: str, data_stamp_s: float) -> None:
    return None


def _no_http(url: str) -> HttpClient:
    from carma.guidance.errors import PluginError

    raise PluginError(f"no HTTP link in these plug-in services (asked for {url!r})")


class _NullUi:
    def instruct(self, text: str, kind: InstructionType = InstructionType.INFO,
                 action: InstructionAction = InstructionAction.NONE) -> None:
        return None


@dataclass
class PluginServices:
    """What a plug-in may use.  Every field has a harmless default so tests stay small.

    Attributes:
        name: the plug-in's name (used for its logger and alerts).
        params: the plug-in's own parameters: its section of the guidance config
            (``plugin_params.<name>``) as given; once the plug-in is built, the validated
            ``Params`` instance it also reads as ``self.params``.
        clock: returns the current time [s] of the injected clock.
        route_provider: returns the active route, or None before one is active.
        vehicle_state_provider: returns the host vehicle state in route space.
        roadway_provider: returns the tracked objects in route space.
        maneuver_planner: builds maneuvers within the vehicle's limits.
        mobility_router: guidance's mobility router (register handlers per strategy).
        conflict_detector: guidance's conflict detector.
        ui: sends operator instructions.
        pubsub: topics without transport code (None when not wired).
        tactical_lookup: finds another plug-in's tactical interface by name.
        alert: raises a CAUTION/WARNING system alert.
        replan_requester: asks guidance for a new plan now (see :meth:`request_replan`).
        speed_limit_provider: returns the operator's speed limit in force, or None
            (see :attr:`operator_speed_limit`).
        log: the plug-in's logger.
        command_provider: returns the longitudinal command guidance last sent to the
            controller (after the forward-collision guard), None before the first.
        engaged_provider: returns whether guidance is ENGAGED (it commands the vehicle).
        host_position_provider: returns the host's WGS-84 position and heading, None before
            a valid fix.
        http_client_factory: builds an :class:`HttpClient` for a server URL (see
            :meth:`http_client`).
        cooperative_sink: tells the forward-collision guard which vehicle the host follows
            cooperatively (see :meth:`declare_cooperative_following`).
    """

    name: str = "plugin"
    params: Mapping[str, Any] | Any = field(default_factory=dict)
    clock: Callable[[], float] = _zero_clock
    route_provider: Callable[[], RouteView | None] = _no_route
    vehicle_state_provider: Callable[[], VehicleState] = _no_state
    roadway_provider: Callable[[], Sequence[RoadwayObject]] = _no_objects
    maneuver_planner: ManeuverPlanner = field(default_factory=ManeuverPlanner)
    mobility_router: Any = None
    conflict_detector: Any = None
    ui: UiInstructions = field(default_factory=_NullUi)
    pubsub: PubSub | None = None
    tactical_lookup: Callable[[str], TacticalPlugin | None] = _no_tactical
    alert: Callable[[AlertLevel, str], None] = _drop_alert
    replan_requester: Callable[[str], None] = _no_replan
    speed_limit_provider: Callable[[], SpeedLimitCommand | None] = _no_speed_limit
    log: logging.Logger | Any = None
    command_provider: Callable[[], Any] = _no_command
    engaged_provider: Callable[[], bool] = lambda: True
    host_position_provider: Callable[[], HostPosition | None] = _no_position
    http_client_factory: Callable[[str], HttpClient] = _no_http
    cooperative_sink: Callable[[str, float], None] = _drop_cooperative

    def __post_init__(self) -> None:
        if self.log is None:
            self.log = logging.getLogger(f"carma.guidance.plugins.{self.name}")

    def now(self) -> float:
        """Current time of the injected clock [s]."""
        return self.clock()

    @property
    def route(self) -> RouteView | None:
        """The active route, or None."""
        return self.route_provider()

    @property
    def vehicle(self) -> VehicleState:
        """The host vehicle's latest state in route space."""
        return self.vehicle_state_provider()

    @property
    def last_command(self) -> Any:
        """The ``LongitudinalCommand`` guidance last sent to the controller (after the
        forward-collision guard), or None before the first: what a platooning leader
        reports as its commanded speed and acceleration."""
        return self.command_provider()

    @property
    def guidance_engaged(self) -> bool:
        """Guidance is ENGAGED: its commands drive the vehicle.  Plug-ins loop in every state;
        one that acts on other vehicles (platooning) waits for this."""
        return bool(self.engaged_provider())

    @property
    def operator_speed_limit(self) -> SpeedLimitCommand | None:
        """The speed limit the operator set (``/<veh>/ui/speed_limit``), or None when none is
        in force.  Guidance asks for a replan whenever it changes, so a plug-in that honours
        it (Cruising does) applies it at the next executor period."""
        return self.speed_limit_provider()

    @property
    def host_position(self) -> HostPosition | None:
        """The host's WGS-84 position and heading from sensor fusion, or None before a valid fix."""
        return self.host_position_provider()

    def http_client(self, url: str) -> HttpClient:
        """An asynchronous HTTP/JSON client to the server at ``url``: ``cellular://<node id>``
        reaches an infrastructure node over the vehicle's cellular link (simulations: the
        requests are HTTP/1.1 frames through the radio model), ``http://host:port`` a real
        server.  Requests never block; answers come back through a callback on the executor.
        Call it once (in ``initialize``) and ``close()`` the client in ``terminate``."""
        return self.http_client_factory(url)

    def declare_cooperative_following(self, bsm_id: str, data_stamp_s: float) -> None:
        """Tell the forward-collision guard that this period's command follows the vehicle
        with BSM id ``bsm_id`` on its V2X data measured at ``data_stamp_s`` (a platoon
        member's CACC).  The guard then judges that vehicle with its cooperative envelope
        (docs/SAFETY.md) until the data are ``guard_cooperative_max_age_s`` old; declare
        every period, and ``""`` to withdraw.  Never a way around the guard: BRAKE and
        EMERGENCY_STOP are the same for every object."""
        self.cooperative_sink(bsm_id, data_stamp_s)

    def tracked_objects(self) -> Sequence[RoadwayObject]:
        """Objects around the host in route space."""
        return self.roadway_provider()

    def leader(self, lane_index: int | None = None) -> RoadwayObject | None:
        """The nearest object ahead of the host in ``lane_index`` (default: the host's lane)."""
        host = self.vehicle
        lane = host.lane_index if lane_index is None else lane_index
        ahead = [o for o in self.tracked_objects() if o.lane_index == lane and o.downtrack_m > host.downtrack_m]
        return min(ahead, key=lambda o: o.downtrack_m, default=None)

    def request_replan(self, reason: str) -> None:
        """Ask guidance to replan from the vehicle's position as soon as it can.

        For news that arrives between plans (a conflict, an accepted negotiation).
        While engaged, guidance replaces the executing trajectory at its next executor
        period; requests are rate-limited (``plugin_replan_min_interval_s``) and are
        ignored while guidance is not engaged.  ``reason`` goes to the log.
        """
        self.replan_requester(reason)

    def tactical_plugin(self, name: str) -> TacticalPlugin | None:
        """Another plug-in's tactical interface, when it is active and available."""
        return self.tactical_lookup(name)


__all__ = [
    "RouteView",
    "VehicleState",
    "RoadwayObject",
    "HostPosition",
    "HttpClient",
    "SpeedLimitCommand",
    "InstructionType",
    "InstructionAction",
    "UiInstructions",
    "Publisher",
    "PubSub",
    "AlertLevel",
    "PluginServices",
]
